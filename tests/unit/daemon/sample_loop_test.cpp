// SPDX-License-Identifier: Apache-2.0
// The sample loop and the emulator+simulator source: no allocation per sample, reason codes
// (position stale, non-finite, time backwards), sensor faults (dead bus, stuck DRDY, bit
// flips) counted with re-initialisation while the loop keeps running.
#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "app/orbit_buffer.hpp"
#include "app/sample_loop.hpp"
#include "app/sim_source.hpp"
#include "counting_allocator.hpp"
#include "field/model_catalogue.hpp"

namespace {

using namespace magcal;
using namespace magcal::daemon;

struct Rig {
    std::unique_ptr<SimSource> source;
    std::optional<field::ModelSet> models;
    OrbitBuffer orbit{64, 10.0, 120.0};
    std::optional<SampleLoop> loop;
    calib::CalibrationParams active;  ///< the set in use (the policy's, in the daemon)
    SampleInput in;
    sim::SimSample truth;

    explicit Rig(double orbits = 0.2) {
        const auto dirs = field::modelSearchPath({}, "");
        SimSourceOptions so;
        so.scenario = "tumbling-leo";
        so.orbits = orbits;
        so.modelDirs = dirs;
        auto s = SimSource::create(so);
        EXPECT_TRUE(s) << s.error().message;
        source = std::move(*s);
        auto m = field::ModelSet::load("auto", dirs);
        EXPECT_TRUE(m) << m.error().message;
        models.emplace(std::move(*m));
        SampleLoopConfig lc;
        lc.model.kind = calib::ModelKind::SYM;
        lc.sgd.preconditioned = true;
        lc.sgd.fullFisher = true;
        lc.sgd.biasLearningRate = 0.01;
        lc.sgd.batchSize = 25;
        lc.screening.maxPositionAge_s = 10.0;
        loop.emplace(*models, geo::FrameTransformer{}, orbit, lc, calib::CalibrationParams{});
    }
    /// Next sensor sample; with `feedOrbit` the simulator's orbit state is pushed first.
    SimSource::Next step(bool feedOrbit) {
        const auto nx = source->next(in, truth);
        if (nx == SimSource::Next::SAMPLE && feedOrbit) {
            OrbitState s;
            s.t_unix_s = truth.t_unix_s;
            s.frame = OrbitFrame::GCRS;
            for (int i = 0; i < 3; ++i) {
                s.pos_m[static_cast<std::size_t>(i)] = truth.orbit.pos_gcrs_m[i];
                s.vel_m_s[static_cast<std::size_t>(i)] = truth.orbit.vel_gcrs_m_s[i];
            }
            (void)orbit.push(s);
        }
        return nx;
    }
};

TEST(SampleLoop, NothingIsAllocatedPerSample) {
    Rig rig;
    for (int i = 0; i < 50; ++i) {  // warm-up: first frame refresh, first SGD step
        ASSERT_EQ(rig.step(true), SimSource::Next::SAMPLE);
        (void)rig.loop->process(rig.in, rig.active);
    }
    std::size_t allocations = 0;
    std::uint64_t accepted = 0;
    {
        magcal::test::AllocationScope scope;
        for (int i = 0; i < 300; ++i) {
            if (rig.step(true) != SimSource::Next::SAMPLE) {
                break;
            }
            const SampleOutput out = rig.loop->process(rig.in, rig.active);
            accepted += out.reason == calib::RejectReason::ACCEPTED ? 1 : 0;
        }
        allocations = scope.allocations();
    }
    EXPECT_EQ(allocations, 0U) << "simulator + emulator + driver + sample loop, per sample";
    EXPECT_GT(accepted, 250U);
    EXPECT_GT(rig.loop->counters().sgdSteps, 5U);
}

// The daemon publishes between evaluate() and learn() (publish before bookkeeping), calibrating
// in between with the set in use; that split must compute exactly what process() does: same
// outputs, same learned set, bit for bit.
TEST(SampleLoop, EvaluateThenLearnIsProcess) {
    Rig a, b;
    int accepted = 0, steps = 0, n = 0;
    while (a.step(true) == SimSource::Next::SAMPLE) {
        ASSERT_EQ(b.step(true), SimSource::Next::SAMPLE);
        const SampleOutput pa = a.loop->process(a.in, a.active);
        SampleOutput pb = b.loop->evaluate(b.in, b.active);
        SampleLoop::calibrate(b.in, b.active, pb);
        b.loop->learn(pb);
        ++n;
        ASSERT_EQ(pa.reason, pb.reason) << "sample " << n;
        ASSERT_EQ(pa.flags, pb.flags) << "sample " << n;
        ASSERT_EQ(pa.learnedChanged, pb.learnedChanged) << "sample " << n;
        for (std::size_t k = 0; k < 3; ++k) {
            ASSERT_EQ(pa.calibrated_S_nT[k], pb.calibrated_S_nT[k]) << "sample " << n;
            ASSERT_EQ(pa.learned_S_nT[k], pb.learned_S_nT[k]) << "sample " << n;
        }
        ASSERT_EQ(pa.refMagnitude_nT, pb.refMagnitude_nT) << "sample " << n;
        accepted += pa.reason == calib::RejectReason::ACCEPTED ? 1 : 0;
        steps += pa.learnedChanged ? 1 : 0;
    }
    EXPECT_GT(accepted, 100);
    EXPECT_GT(steps, 4);  // the SGD did learn during the run
    EXPECT_TRUE(a.loop->learned().matrix == b.loop->learned().matrix);
    EXPECT_TRUE(a.loop->learned().offset_nT == b.loop->learned().offset_nT);
    EXPECT_FALSE(a.loop->learned().matrix == calib::CalibrationParams{}.matrix);
}

TEST(SampleLoop, StaleOrbitIsRejectedAndCalibratedWithTheActiveSet) {
    Rig rig;
    for (int i = 0; i < 20; ++i) {
        ASSERT_EQ(rig.step(true), SimSource::Next::SAMPLE);
        EXPECT_EQ(rig.loop->process(rig.in, rig.active).reason, calib::RejectReason::ACCEPTED);
    }
    // The orbit input stops: 2 s samples, 10 s limit.
    int stale = 0;
    for (int i = 0; i < 20; ++i) {
        ASSERT_EQ(rig.step(false), SimSource::Next::SAMPLE);
        const SampleOutput out = rig.loop->process(rig.in, rig.active);
        if (out.reason == calib::RejectReason::POSITION_STALE) {
            ++stale;
            EXPECT_EQ(out.orbit, OrbitStatus::STALE);
            EXPECT_TRUE(out.flags & out_flag::REJECTED);
            const Eigen::Vector3d raw(rig.in.field_S_nT[0], rig.in.field_S_nT[1],
                                      rig.in.field_S_nT[2]);
            const Eigen::Vector3d want = calib::apply(rig.active, raw);
            EXPECT_DOUBLE_EQ(out.calibrated_S_nT[0], want.x());
            EXPECT_DOUBLE_EQ(out.calibrated_S_nT[2], want.z());
        }
    }
    EXPECT_GE(stale, 14);
    EXPECT_EQ(
        rig.loop->counters().rejects[static_cast<std::size_t>(calib::RejectReason::POSITION_STALE)],
        static_cast<std::uint64_t>(stale));
}

TEST(SampleLoop, NanInputAndTimeGoingBackwardsAreRejectedNotLearned) {
    Rig rig;
    for (int i = 0; i < 30; ++i) {
        ASSERT_EQ(rig.step(true), SimSource::Next::SAMPLE);
        (void)rig.loop->process(rig.in, rig.active);
    }
    const auto acceptedBefore = rig.loop->counters().accepted;
    SampleInput nan = rig.in;
    nan.field_S_nT[1] = std::nan("");
    EXPECT_EQ(rig.loop->process(nan, rig.active).reason, calib::RejectReason::NON_FINITE);
    SampleInput nanTime = rig.in;
    nanTime.t_unix_s = std::nan("");
    EXPECT_NE(rig.loop->process(nanTime, rig.active).reason, calib::RejectReason::ACCEPTED);
    SampleInput back = rig.in;
    back.t_unix_s -= 100.0;
    const SampleOutput b = rig.loop->process(back, rig.active);
    EXPECT_TRUE(b.flags & out_flag::TIME_BACKWARDS);
    EXPECT_NE(b.reason, calib::RejectReason::ACCEPTED);
    EXPECT_EQ(rig.loop->counters().accepted, acceptedBefore);
    EXPECT_EQ(rig.loop->counters().timeBackwards, 1U);
    // And the loop goes on.
    ASSERT_EQ(rig.step(true), SimSource::Next::SAMPLE);
    EXPECT_EQ(rig.loop->process(rig.in, rig.active).reason, calib::RejectReason::ACCEPTED);
}

TEST(SimSource, DeadBusIsCountedAndTheSensorIsReinitialised) {
    Rig rig;
    ASSERT_EQ(rig.step(true), SimSource::Next::SAMPLE);
    rm3100::EmulatorFaults f;
    f.bus = rm3100::EmulatorFaults::Bus::DEAD_ZEROS;
    rig.source->emulator().setFaults(f);
    int faults = 0;
    for (int i = 0; i < 30; ++i) {
        faults += rig.step(true) == SimSource::Next::SENSOR_FAULT ? 1 : 0;
    }
    EXPECT_EQ(faults, 30);
    EXPECT_GT(rig.source->device().health().readFailures, 0U);
    rig.source->emulator().setFaults({});
    int samples = 0;
    for (int i = 0; i < 30; ++i) {
        samples += rig.step(true) == SimSource::Next::SAMPLE ? 1 : 0;
    }
    EXPECT_GE(samples, 25) << "samples flow again after the bus recovers";
    EXPECT_GE(rig.source->device().health().reinits, 1U);
}

TEST(SimSource, StuckDrdyFallsBackToStatusPollingAndSamplesContinue) {
    Rig rig;
    ASSERT_EQ(rig.step(true), SimSource::Next::SAMPLE);
    rm3100::EmulatorFaults f;
    f.drdy = rm3100::EmulatorFaults::Drdy::STUCK_LOW;
    rig.source->emulator().setFaults(f);
    int samples = 0;
    for (int i = 0; i < 40; ++i) {
        if (rig.step(true) == SimSource::Next::SAMPLE) {
            ++samples;
            (void)rig.loop->process(rig.in, rig.active);
        }
    }
    EXPECT_GE(samples, 30);
    EXPECT_GT(rig.source->device().health().drdyTimeouts, 0U);
    EXPECT_GT(rig.source->device().health().statusPollSamples, 0U);
}

TEST(SimSource, BitFlipsAreCountedOrScreenedAndTheLoopKeepsRunning) {
    Rig rig;
    rm3100::EmulatorFaults f;
    f.misoBitFlipProbability = 2e-3;
    rig.source->emulator().setFaults(f);
    int samples = 0;
    int faults = 0;
    for (int i = 0; i < 300; ++i) {
        const auto nx = rig.step(true);
        if (nx == SimSource::Next::SAMPLE) {
            ++samples;
            (void)rig.loop->process(rig.in, rig.active);
        } else if (nx == SimSource::Next::SENSOR_FAULT) {
            ++faults;
        } else {
            break;
        }
    }
    EXPECT_GT(rig.source->emulator().stats().bitFlips, 0U);
    EXPECT_GT(samples, 100);
    const auto& h = rig.source->device().health();
    const auto& c = rig.loop->counters();
    const std::uint64_t screened = c.samples - c.accepted;
    EXPECT_GT(static_cast<std::uint64_t>(faults) + h.registerUpsets + h.readFailures + screened, 0U)
        << "the corruption is seen somewhere: driver faults, upsets or screening";
}

}  // namespace
