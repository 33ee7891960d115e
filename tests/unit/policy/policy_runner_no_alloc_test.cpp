// SPDX-License-Identifier: Apache-2.0
// The per-sample part of magcald's policy wiring (PolicyRunner::learnNext + onSample, with the
// sun input and the set switches of a comparison) allocates nothing: counting operator new
// (tests/support/counting_allocator.hpp), in its own executable.
#include <cstring>
#include <vector>

#include <gtest/gtest.h>

#include "app/dds_convert.hpp"
#include "app/file_system.hpp"
#include "app/policy_runner.hpp"
#include "counting_allocator.hpp"
#include "synthetic.hpp"

namespace {

namespace d = magcal::daemon;
using namespace policy_test;

TEST(PolicyRunnerNoAlloc, PerSamplePathAllocatesNothingAcrossActivationAndCompare) {
    const std::string dir = std::string(MAGCAL_BINARY_DIR) + "/test-tmp/policy_runner_no_alloc";
    std::filesystem::remove_all(dir);
    d::PosixFileSystem posix;
    d::StateStore store(posix, {.dir = dir});
    store.open();
    d::Logger log(d::LogLevel::ERROR);
    magcal::geo::FrameConfig fc;
    fc.time.allowLeapTableExtrapolation = true;
    auto frames = magcal::geo::FrameTransformer::create(fc);
    ASSERT_TRUE(frames.has_value());
    d::PolicyRunner::Options o;
    o.policy.holdoutEvery = 5;
    o.policy.minValidationSamples = 50;
    o.policy.requireObservability = false;
    o.spec.kind = calib::ModelKind::DIAG;
    d::PolicyRunner runner(o, wrongSet(), *frames, store, log, 1.8e9);
    runner.restore();
    d::OrbitBuffer orbit(64, 100.0, 1000.0);
    Generator gen(5);
    // Pre-generate so the generator's own work is outside the counted scope.
    std::vector<pol::SampleInput> samples;
    for (int i = 0; i < 2000; ++i) {
        samples.push_back(gen.next());
    }
    const CalibrationParams learned = truthSet();
    std::size_t allocations = 0;
    std::size_t compareB = 0;
    bool commanded = false;
    for (std::size_t i = 0; i < samples.size(); ++i) {
        const pol::SampleInput& s = samples[i];
        magcal_SunVector sun{};
        sun.time_unix_ns = static_cast<std::int64_t>(s.obs.t_unix_s * 1e9);
        sun.valid = true;
        std::memcpy(sun.sun_B, s.sun.sun_B.data(), sizeof sun.sun_B);
        d::OrbitState os;
        os.t_unix_s = s.obs.t_unix_s;
        os.pos_m = s.orbit.pos_m;
        d::SampleInput in;
        in.t_unix_s = s.obs.t_unix_s;
        in.field_S_nT = s.obs.field_S_nT;
        d::SampleOutput out;
        out.refMagnitude_nT = s.obs.refMagnitude_nT;
        out.refField_itrs_nT = {0.0, 0.0, s.obs.refMagnitude_nT};
        out.reason = calib::RejectReason::ACCEPTED;
        {
            magcal::test::AllocationScope scope;
            (void)orbit.push(os);
            runner.onSunVector(d::fromIdl(sun));  // as DdsAdapter::takeInputs
            in.learn = runner.learnNext();
            out.orbit = orbit.at(in.t_unix_s, out.orbitState);  // as SampleLoop::process
            const d::PolicyRunner::Step st = runner.onSample(in, out, learned);
            compareB += st.compareB ? 1 : 0;
            allocations += scope.allocations();
        }
        // Control path (may allocate): events, and a comparison once the learned set is active.
        runner.drainEvents({}, 0, 0.0);
        if (!commanded && runner.policy().active().version > 1) {
            magcal_Command c{};
            c.command_id = 1;
            c.kind = magcal_COMMAND_COMPARE;
            c.compare_orbits = 2;
            d::toIdl(wrongSet(), magcal_MODEL_DIAG, c.set_a);
            d::toIdl(truthSet(), magcal_MODEL_DIAG, c.set_b);
            EXPECT_TRUE(runner.onCommand(d::fromIdl(c), 0.0).accepted);
            commanded = true;
        }
    }
    EXPECT_TRUE(commanded) << "the learned set was activated";
    EXPECT_GT(compareB, 300U) << "phase B ran";
    EXPECT_EQ(runner.policy().compareResult().state, pol::CompareState::DONE);
    EXPECT_GT(runner.policy().compareResult().b.sunMag.n, 100U) << "sun input was used";
    EXPECT_EQ(allocations, 0U);
}

}  // namespace
