// SPDX-License-Identifier: Apache-2.0
// The shadow RLS in the sample loop (runs on the accepted samples, allocates nothing per
// sample) and the exact estimator checkpoint: checkpoint → encode → decode → restore into a
// fresh loop → continue gives the uninterrupted run's SGD and RLS state; bad blobs are refused
// naming the problem.
#include <cmath>
#include <optional>

#include <gtest/gtest.h>

#include "app/estimator_state.hpp"
#include "app/log.hpp"
#include "app/orbit_buffer.hpp"
#include "app/sample_loop.hpp"
#include "app/sim_source.hpp"
#include "counting_allocator.hpp"
#include "field/model_catalogue.hpp"

namespace {

using namespace magcal;
using namespace magcal::daemon;

SampleLoopConfig loopConfig() {
    SampleLoopConfig lc;
    lc.model.kind = calib::ModelKind::SYM;
    lc.sgd.preconditioned = true;
    lc.sgd.fullFisher = true;
    lc.sgd.biasLearningRate = 0.01;
    lc.sgd.batchSize = 25;
    lc.screening.maxPositionAge_s = 10.0;
    lc.shadowRls = true;
    return lc;
}

struct Rig {
    std::unique_ptr<SimSource> source;
    std::optional<field::ModelSet> models;
    OrbitBuffer orbit{64, 10.0, 120.0};
    std::optional<SampleLoop> loop;
    SampleInput in;
    sim::SimSample truth;

    Rig() {
        const auto dirs = field::modelSearchPath({}, "");
        SimSourceOptions so;
        so.scenario = "tumbling-leo";
        so.orbits = 0.5;
        so.modelDirs = dirs;
        auto s = SimSource::create(so);
        EXPECT_TRUE(s) << s.error().message;
        source = std::move(*s);
        auto m = field::ModelSet::load("auto", dirs);
        EXPECT_TRUE(m) << m.error().message;
        models.emplace(std::move(*m));
        loop.emplace(*models, geo::FrameTransformer{}, orbit, loopConfig(),
                     calib::CalibrationParams{}, calib::CalibrationParams{});
    }
    /// Process n samples (orbit fed); returns the number accepted.
    int run(int n) {
        int accepted = 0;
        for (int i = 0; i < n; ++i) {
            if (source->next(in, truth) != SimSource::Next::SAMPLE) {
                ADD_FAILURE() << "scenario ended at " << i;
                break;
            }
            OrbitState s;
            s.t_unix_s = truth.t_unix_s;
            s.frame = OrbitFrame::GCRS;
            for (int k = 0; k < 3; ++k) {
                s.pos_m[static_cast<std::size_t>(k)] = truth.orbit.pos_gcrs_m[k];
                s.vel_m_s[static_cast<std::size_t>(k)] = truth.orbit.vel_gcrs_m_s[k];
            }
            (void)orbit.push(s);
            accepted += loop->process(in).reason == calib::RejectReason::ACCEPTED ? 1 : 0;
        }
        return accepted;
    }
};

double maxAbsDiff(const calib::CalibrationParams& a, const calib::CalibrationParams& b) {
    return std::max((a.matrix - b.matrix).cwiseAbs().maxCoeff() * 5e4,  // gain → nT at 50 µT
                    (a.offset_nT - b.offset_nT).cwiseAbs().maxCoeff());
}

TEST(ShadowRls, RunsOnAcceptedSamplesWithoutAllocating) {
    Rig rig;
    (void)rig.run(60);  // warm-up: first frame refresh, first SGD steps
    std::size_t allocations = 0;
    int accepted = 0;
    const std::uint64_t before = rig.loop->shadowRls().samples();
    {
        magcal::test::AllocationScope scope;
        accepted = rig.run(300);
        allocations = scope.allocations();
    }
    EXPECT_EQ(allocations, 0U) << "sample loop with SGD + shadow RLS, per sample";
    EXPECT_GT(accepted, 250);
    EXPECT_EQ(rig.loop->shadowRls().samples() - before, static_cast<std::uint64_t>(accepted))
        << "RLS sees exactly the accepted samples";
    calib::CalibrationParams rls;
    ASSERT_TRUE(rig.loop->shadowRls().estimate(rls));
    // RLS is a batch-equivalent estimator: on the emulated truth it must beat identity by far.
    calib::CalibrationParams truth;
    truth.matrix = rig.source->simulator().truth().matrix;
    truth.offset_nT = rig.source->simulator().truth().offset_nT;
    EXPECT_LT(maxAbsDiff(rls, truth), 0.2 * maxAbsDiff(calib::CalibrationParams{}, truth));
}

TEST(ShadowRls, DisabledDoesNothing) {
    SampleLoopConfig lc = loopConfig();
    lc.shadowRls = false;
    ShadowRls off(lc.model, false);
    calib::Observation o{.field_S_nT = {2e4, 1e4, 3e4},
                         .refMagnitude_nT = 4e4,
                         .refSigma_nT = 100,
                         .sensorSigma_nT = 15};
    off.update(o);
    EXPECT_EQ(off.samples(), 0U);
    calib::CalibrationParams p;
    EXPECT_FALSE(off.estimate(p));
}

TEST(EstimatorState, CheckpointRestoreContinueEqualsAnUninterruptedRun) {
    constexpr int FIRST = 437;  // not a multiple of the batch: an open batch is checkpointed
    constexpr int SECOND = 600;
    Rig straight;
    (void)straight.run(FIRST + SECOND);

    Rig resumed;
    (void)resumed.run(FIRST);
    ASSERT_NE(resumed.loop->sgd().state().inBatch, 0U) << "the test must cover an open batch";
    constexpr std::uint64_t VERSION = 7;
    const auto blobs =
        estimatorBlobs(*resumed.loop, loopConfig().model, VERSION);  // what the store persists
    ASSERT_EQ(blobs.size(), 2U);
    // The restart: a new loop from the persisted learned set, then the blobs.
    const calib::CalibrationParams persisted = resumed.loop->learned();
    resumed.loop.emplace(*resumed.models, geo::FrameTransformer{}, resumed.orbit, loopConfig(),
                         calib::CalibrationParams{}, persisted);
    Logger log(LogLevel::ERROR);
    EXPECT_EQ(restoreEstimators(*resumed.loop, blobs, loopConfig().model, VERSION, log), 2);
    (void)resumed.run(SECOND);

    const auto a = straight.loop->sgd().state();
    const auto b = resumed.loop->sgd().state();
    EXPECT_EQ(a.samples, b.samples);
    EXPECT_EQ(a.steps, b.steps);
    EXPECT_EQ(a.inBatch, b.inBatch);
    // 1e-6 nT, not 0: the restarted loop has a new FrameTransformer whose cached
    // precession-nutation matrix is refreshed at other sample times, which moves |B_ref| by
    // ~1e-8 nT (measured 4.7e-8 nT here). The control below differs by > 1e-2 nT.
    constexpr double TOL_NT = 1e-6;
    EXPECT_LT(maxAbsDiff(straight.loop->learned(), resumed.loop->learned()), TOL_NT)
        << "learned set after resume";
    EXPECT_LT((a.fisher - b.fisher).cwiseAbs().maxCoeff(), 1e-9 * a.fisher.cwiseAbs().maxCoeff());
    calib::CalibrationParams ra, rb;
    ASSERT_TRUE(straight.loop->shadowRls().estimate(ra));
    ASSERT_TRUE(resumed.loop->shadowRls().estimate(rb));
    EXPECT_EQ(straight.loop->shadowRls().samples(), resumed.loop->shadowRls().samples());
    EXPECT_LT(maxAbsDiff(ra, rb), TOL_NT) << "shadow RLS set after resume";
}

TEST(EstimatorState, WithoutTheBlobsTheResumeDiffers) {
    // The control for the test above: restarting from the set alone (fresh Fisher, empty RLS,
    // the schema-1 behaviour) does not reproduce the uninterrupted run, so that test can fail.
    constexpr int FIRST = 437;
    constexpr int SECOND = 600;
    Rig straight;
    (void)straight.run(FIRST + SECOND);
    Rig fresh;
    (void)fresh.run(FIRST);
    const calib::CalibrationParams persisted = fresh.loop->learned();
    fresh.loop.emplace(*fresh.models, geo::FrameTransformer{}, fresh.orbit, loopConfig(),
                       calib::CalibrationParams{}, persisted);
    (void)fresh.run(SECOND);
    EXPECT_GT(maxAbsDiff(straight.loop->learned(), fresh.loop->learned()), 1e-2);
    EXPECT_LT(fresh.loop->shadowRls().samples(), straight.loop->shadowRls().samples());
}

TEST(EstimatorState, BadBlobsAreRefusedNamingTheProblem) {
    Rig rig;
    (void)rig.run(100);
    const calib::ModelSpec sym = loopConfig().model;
    const auto blobs = estimatorBlobs(*rig.loop, sym, 3);
    const EstimatorBlob* sgd = findBlob(blobs, "sgd");
    const EstimatorBlob* rls = findBlob(blobs, "rls");
    ASSERT_NE(sgd, nullptr);
    ASSERT_NE(rls, nullptr);
    ASSERT_TRUE(decodeSgdBlob(*sgd, sym));
    EXPECT_EQ(decodeSgdBlob(*sgd, sym)->learnedVersion, 3U);
    ASSERT_TRUE(decodeRlsBlob(*rls, calib::ModelKind::SYM));

    EstimatorBlob old = *sgd;
    old.schemaVersion = 1;  // the counters-only blob of earlier builds
    auto e = decodeSgdBlob(old, sym);
    ASSERT_FALSE(e);
    EXPECT_NE(e.error().message.find("schema 1"), std::string::npos) << e.error().message;

    EstimatorBlob cut = *sgd;
    cut.data.resize(cut.data.size() - 5);
    e = decodeSgdBlob(cut, sym);
    ASSERT_FALSE(e);
    EXPECT_EQ(e.error().code, ErrorCode::CORRUPT);

    calib::ModelSpec diag{calib::ModelKind::DIAG, 0};
    e = decodeSgdBlob(*sgd, diag);
    ASSERT_FALSE(e);
    EXPECT_NE(e.error().message.find("sym"), std::string::npos) << e.error().message;
    EXPECT_FALSE(decodeRlsBlob(*rls, calib::ModelKind::DIAG));

    EstimatorBlob longer = *rls;
    longer.data.push_back(0);
    EXPECT_FALSE(decodeRlsBlob(longer, calib::ModelKind::SYM));

    // A blob written with another learned set is not restored (SGD would continue a
    // different set); RLS still is.
    SampleLoop fresh(*rig.models, geo::FrameTransformer{}, rig.orbit, loopConfig(),
                     calib::CalibrationParams{}, calib::CalibrationParams{});
    Logger log(LogLevel::ERROR);
    EXPECT_EQ(restoreEstimators(fresh, blobs, sym, 4, log), 1);
    EXPECT_EQ(fresh.sgd().samples(), 0U);
    EXPECT_EQ(fresh.shadowRls().samples(), rig.loop->shadowRls().samples());
}

}  // namespace
