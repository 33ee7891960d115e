// SPDX-License-Identifier: Apache-2.0
// The shadow RLS in the sample loop (runs on the accepted samples, allocates nothing per
// sample) and the exact estimator checkpoint: checkpoint → encode → decode → restore into a
// fresh loop → continue gives the uninterrupted run's SGD and RLS state; bad blobs are refused
// naming the problem.
#include <cmath>
#include <cstring>
#include <optional>
#include <random>

#include <gtest/gtest.h>

#include "app/bytes.hpp"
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
    lc.shadowEkf = true;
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
                     calib::CalibrationParams{});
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
            accepted += loop->process(in, calib::CalibrationParams{}).reason ==
                                calib::RejectReason::ACCEPTED
                            ? 1
                            : 0;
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
    ASSERT_EQ(blobs.size(), 3U);
    // The restart: a new loop from the persisted learned set, then the blobs.
    const calib::CalibrationParams persisted = resumed.loop->learned();
    resumed.loop.emplace(*resumed.models, geo::FrameTransformer{}, resumed.orbit, loopConfig(),
                         persisted);
    Logger log(LogLevel::ERROR);
    EXPECT_EQ(restoreEstimators(*resumed.loop, blobs, loopConfig().model, VERSION, log), 3);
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
    // The EKF: its set and its covariance P continue as if never interrupted.
    const calib::EkfEstimator& ea = straight.loop->shadowEkf().filter();
    const calib::EkfEstimator& eb = resumed.loop->shadowEkf().filter();
    EXPECT_EQ(ea.count(), eb.count());
    EXPECT_GT(ea.count(), static_cast<std::uint64_t>(FIRST) / 2) << "the EKF learned";
    EXPECT_LT(maxAbsDiff(ea.params(), eb.params()), TOL_NT) << "shadow EKF set after resume";
    EXPECT_LT((ea.covariance() - eb.covariance()).cwiseAbs().maxCoeff(),
              1e-9 * ea.covariance().cwiseAbs().maxCoeff());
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
                       persisted);
    (void)fresh.run(SECOND);
    EXPECT_GT(maxAbsDiff(straight.loop->learned(), fresh.loop->learned()), 1e-2);
    EXPECT_LT(fresh.loop->shadowRls().samples(), straight.loop->shadowRls().samples());
    EXPECT_LT(fresh.loop->shadowEkf().samples(), straight.loop->shadowEkf().samples());
    EXPECT_GT(maxAbsDiff(straight.loop->shadowEkf().params(), fresh.loop->shadowEkf().params()),
              1e-2);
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
                     calib::CalibrationParams{});
    Logger log(LogLevel::ERROR);
    EXPECT_EQ(restoreEstimators(fresh, blobs, sym, 4, log), 2);
    EXPECT_EQ(fresh.sgd().samples(), 0U);
    EXPECT_EQ(fresh.shadowRls().samples(), rig.loop->shadowRls().samples());
    EXPECT_EQ(fresh.shadowEkf().samples(), rig.loop->shadowEkf().samples());
}

TEST(EstimatorState, BadEkfBlobsAreRefusedNamingTheProblem) {
    Rig rig;
    (void)rig.run(100);
    const calib::ModelSpec sym = loopConfig().model;
    const auto blobs = estimatorBlobs(*rig.loop, sym, 3);
    const EstimatorBlob* ekf = findBlob(blobs, "ekf");
    ASSERT_NE(ekf, nullptr);
    auto ok = decodeEkfBlob(*ekf, sym);
    ASSERT_TRUE(ok) << ok.error().message;
    EXPECT_EQ(ok->state.count, rig.loop->shadowEkf().samples());
    // decode → encode gives the same bytes.
    EXPECT_EQ(encodeEkfBlob(*ok).data, ekf->data);

    const auto refused = [&](const EstimatorBlob& b, calib::ModelSpec spec, const char* what) {
        auto e = decodeEkfBlob(b, spec);
        EXPECT_FALSE(e) << what;
        if (!e) {
            EXPECT_NE(e.error().message.find("'ekf'"), std::string::npos) << e.error().message;
            EXPECT_NE(e.error().message.find(what), std::string::npos) << e.error().message;
        }
    };
    EstimatorBlob other = *ekf;
    other.schemaVersion = 2;
    refused(other, sym, "schema 2");
    refused(*ekf, calib::ModelSpec{calib::ModelKind::DIAG, 0}, "configured diag");
    EstimatorBlob cut = *ekf;
    cut.data.resize(cut.data.size() - 3);
    refused(cut, sym, "does not match");
    // A NaN in θ, and a covariance that is not positive definite (P₀₀ negated).
    const std::size_t thetaAt = 1 + 1 + 4;
    const std::size_t n = static_cast<std::size_t>(calib::paramCount(sym));
    EstimatorBlob nan = *ekf;
    const double qnan = std::nan("");
    std::memcpy(nan.data.data() + thetaAt, &qnan, sizeof qnan);
    refused(nan, sym, "non-finite");
    EstimatorBlob indefinite = *ekf;
    double p00 = 0.0;
    std::memcpy(&p00, indefinite.data.data() + thetaAt + 8 * n, sizeof p00);
    p00 = -p00;
    std::memcpy(indefinite.data.data() + thetaAt + 8 * n, &p00, sizeof p00);
    refused(indefinite, sym, "positive definite");
    // A refused EKF blob leaves the filter at its start, and the others are still restored.
    std::vector<EstimatorBlob> withBad = blobs;
    for (auto& b : withBad) {
        if (b.name == "ekf") {
            b = indefinite;
        }
    }
    SampleLoop fresh(*rig.models, geo::FrameTransformer{}, rig.orbit, loopConfig(),
                     calib::CalibrationParams{});
    Logger log(LogLevel::ERROR);
    EXPECT_EQ(restoreEstimators(fresh, withBad, sym, 3, log), 2);
    EXPECT_EQ(fresh.shadowEkf().samples(), 0U);
    EXPECT_EQ(fresh.shadowRls().samples(), rig.loop->shadowRls().samples());
}

/// The "rls" blob as schema 1 wrote it (before RLS had hk terms): u8 kind | u32 d | u64 count |
/// f64 sumW | f64 mean[d] | f64 meanZ | f64 scatter[d×d] | f64 crossZ[d] | f64 scatterZ.
EstimatorBlob schema1RlsBlob(calib::ModelKind kind, const calib::RlsStatistics& st) {
    ByteWriter w;
    w.u8(static_cast<std::uint8_t>(kind));
    w.u32(static_cast<std::uint32_t>(st.mean.size()));
    w.u64(st.count);
    w.f64(st.sumW);
    for (Eigen::Index i = 0; i < st.mean.size(); ++i) {
        w.f64(st.mean(i));
    }
    w.f64(st.meanZ);
    for (Eigen::Index i = 0; i < st.scatter.size(); ++i) {
        w.f64(st.scatter.data()[i]);
    }
    for (Eigen::Index i = 0; i < st.crossZ.size(); ++i) {
        w.f64(st.crossZ(i));
    }
    w.f64(st.scatterZ);
    return EstimatorBlob{"rls", RLS_BLOB_SCHEMA_NO_HK, w.take()};
}

TEST(EstimatorState, RlsSchema1BlobIsStillReadWithoutHkTerms) {
    Rig rig;
    (void)rig.run(300);
    const calib::ModelSpec sym = loopConfig().model;
    const EstimatorBlob v1 = schema1RlsBlob(calib::ModelKind::SYM, rig.loop->shadowRls().state());
    auto c = decodeRlsBlob(v1, sym);
    ASSERT_TRUE(c) << c.error().message;
    EXPECT_EQ(c->model.hkCount, 0);
    // Restored into a fresh loop, the RLS set is the running loop's, bit for bit.
    SampleLoop fresh(*rig.models, geo::FrameTransformer{}, rig.orbit, loopConfig(),
                     calib::CalibrationParams{});
    Logger log(LogLevel::ERROR);
    EXPECT_EQ(restoreEstimators(fresh, {v1}, sym, 0, log), 1);
    calib::CalibrationParams a;
    calib::CalibrationParams b;
    ASSERT_TRUE(rig.loop->shadowRls().estimate(a));
    ASSERT_TRUE(fresh.shadowRls().estimate(b));
    EXPECT_EQ(calib::pack(a, sym), calib::pack(b, sym));
    EXPECT_EQ(fresh.shadowRls().samples(), rig.loop->shadowRls().samples());
    // The current writer is schema 2, and reads back the same statistics.
    const auto blobs = estimatorBlobs(*rig.loop, sym, 1);
    const EstimatorBlob* v2 = findBlob(blobs, "rls");
    ASSERT_NE(v2, nullptr);
    EXPECT_EQ(v2->schemaVersion, RLS_BLOB_SCHEMA);
    EXPECT_EQ(v2->data.size(), v1.data.size() + 1) << "one byte more: the hk count";
    // A model with hk terms cannot use schema 1's statistics: refused, naming the reason.
    auto e = decodeRlsBlob(v1, calib::ModelSpec{calib::ModelKind::SYM, 1});
    ASSERT_FALSE(e);
    EXPECT_NE(e.error().message.find("schema 1"), std::string::npos) << e.error().message;
}

TEST(EstimatorState, RlsBlobKeepsTheHkStatisticsAndTheirChannels) {
    const calib::ModelSpec spec{calib::ModelKind::SYM, 2};
    calib::RlsEstimator rls(spec, Eigen::Matrix3d::Identity(), calib::RlsHk::ESTIMATE);
    std::mt19937_64 rng(4);
    std::normal_distribution<double> n01(0.0, 1.0);
    for (int i = 0; i < 200; ++i) {  // random directions, an offset and two hk biases
        const Eigen::Vector3d dir = Eigen::Vector3d(n01(rng), n01(rng), n01(rng)).normalized();
        const double h0 = 0.1 * (i % 7);
        const double h1 = 20.0 + 0.3 * (i % 50);
        const Eigen::Vector3d raw = 30000.0 * dir + Eigen::Vector3d(1000.0, -500.0, 300.0) +
                                    h0 * Eigen::Vector3d(200.0, -100.0, 50.0) +
                                    h1 * Eigen::Vector3d(5.0, 3.0, -2.0);
        calib::Observation o;
        o.field_S_nT = {raw.x() + 15.0 * n01(rng), raw.y() + 15.0 * n01(rng),
                        raw.z() + 15.0 * n01(rng)};
        o.refMagnitude_nT = 30000.0;
        o.sensorSigma_nT = 15.0;
        o.hkCount = 2;
        o.hk = {h0, h1};
        ASSERT_EQ(rls.update(o), calib::UpdateCode::ACCEPTED);
    }
    const std::vector<std::uint32_t> channels = {1, 6};  // payload current, sensor temperature
    const EstimatorBlob blob = encodeRlsBlob(RlsCheckpoint{spec, rls.state(), channels});
    auto c = decodeRlsBlob(blob, spec, channels);
    ASSERT_TRUE(c) << c.error().message;
    EXPECT_EQ(c->hkChannels, channels);
    EXPECT_EQ(c->state.mean.size(), calib::rlsRegressorCount(spec));
    EXPECT_EQ(c->state.count, 200U);
    EXPECT_EQ(c->state.scatter, rls.state().scatter);
    EXPECT_EQ(c->state.crossZ, rls.state().crossZ);
    calib::RlsEstimator back(spec, Eigen::Matrix3d::Identity(), calib::RlsHk::ESTIMATE);
    ASSERT_TRUE(back.restore(c->state));
    calib::CalibrationParams a;
    calib::CalibrationParams b;
    ASSERT_TRUE(rls.estimate(a));
    ASSERT_TRUE(back.estimate(b));
    EXPECT_EQ(calib::pack(a, spec), calib::pack(b, spec));
    // Other channels, another hk count, or a truncated payload: refused, naming the problem.
    const std::vector<std::uint32_t> other = {1, 2};
    auto e = decodeRlsBlob(blob, spec, other);
    ASSERT_FALSE(e);
    EXPECT_NE(e.error().message.find("sensor_temperature_C"), std::string::npos)
        << e.error().message;
    e = decodeRlsBlob(blob, calib::ModelSpec{calib::ModelKind::SYM, 1}, channels);
    ASSERT_FALSE(e);
    EXPECT_NE(e.error().message.find("sym+2"), std::string::npos) << e.error().message;
    EstimatorBlob cut = blob;
    cut.data.resize(cut.data.size() - 3);
    e = decodeRlsBlob(cut, spec, channels);
    ASSERT_FALSE(e);
    EXPECT_EQ(e.error().code, ErrorCode::CORRUPT);
}

}  // namespace
