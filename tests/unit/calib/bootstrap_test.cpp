// The start-free cold start (bootstrap.hpp): the decision "does the start set explain the
// data?", the bootstrap's first set and final fit on a sensor whose offsets are comparable to
// the field, each branch of the degenerate-data handling, and the daemon's bounded window.
#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "calib/calib.hpp"
#include "synthetic.hpp"

namespace magcal::calib {
namespace {

/// A boom-mounted sensor never calibrated in flight configuration: offsets of 20–40 µT
/// (comparable to the 24–48 µT field), gains 0.8–1.2, small soft iron.
CalibrationParams coldTruth() {
    CalibrationParams p;
    p.matrix << 0.86, 0.011, -0.007, 0.011, 1.14, 0.009, -0.007, 0.009, 0.93;
    p.offset_nT = Eigen::Vector3d(28500.0, -35200.0, 21800.0);
    return p;
}

/// Synthetic rows from `truth` with a fraction of 20 µT spikes on one axis (what the robust
/// iteration must trim) and a time stamp per row.
std::vector<Observation> coldRows(const CalibrationParams& truth, std::size_t n,
                                  double spikeFraction, std::uint64_t seed,
                                  std::vector<bool>* spikes = nullptr) {
    std::mt19937_64 rng(seed);
    test::SynthConfig cfg;
    cfg.n = n;
    std::vector<Observation> rows = test::synthesize(truth, cfg, rng);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    if (spikes != nullptr) {
        spikes->assign(n, false);
    }
    for (std::size_t i = 0; i < n; ++i) {
        if (u(rng) < spikeFraction) {
            const auto axis = static_cast<std::size_t>(u(rng) * 3.0) % 3;
            rows[i].field_S_nT[axis] += u(rng) < 0.5 ? -20000.0 : 20000.0;
            if (spikes != nullptr) {
                (*spikes)[i] = true;
            }
        }
    }
    return rows;
}

/// Rows the truth set accepts: within 25 % of |B_ref| and within 5 robust σ.
std::vector<bool> truthAccepts(std::span<const Observation> rows, const CalibrationParams& truth) {
    std::vector<bool> ok(rows.size());
    const std::vector<bool> out = robustOutliers(rows, truth, 5.0);
    for (std::size_t i = 0; i < rows.size(); ++i) {
        const double r = apply(truth, rows[i]).norm() - rows[i].refMagnitude_nT;
        ok[i] = std::abs(r) <= 0.25 * rows[i].refMagnitude_nT && !out[i];
    }
    return ok;
}

TEST(ColdStart, IdentityStartSetDoesNotExplainLargeOffsetsAndTheTruthDoes) {
    const std::vector<Observation> rows = coldRows(coldTruth(), 2000, 0.0, 11);
    const StartSetCheck identity = checkStartSet(rows, CalibrationParams{});
    EXPECT_EQ(identity.rows, rows.size());
    EXPECT_GT(identity.beyond, rows.size() / 2) << "the identity explains an uncalibrated boom";
    EXPECT_FALSE(identity.explains);
    const StartSetCheck truth = checkStartSet(rows, coldTruth());
    EXPECT_EQ(truth.beyond, 0u);
    EXPECT_TRUE(truth.explains);
    // The threshold is the fraction of rows: at exactly the limit the set still explains.
    BootstrapConfig strict;
    strict.maxMismatchFraction = static_cast<double>(identity.beyond) / 2000.0;
    EXPECT_TRUE(checkStartSet(rows, CalibrationParams{}, strict).explains);
    strict.maxMismatchFraction = static_cast<double>(identity.beyond - 1) / 2000.0;
    EXPECT_FALSE(checkStartSet(rows, CalibrationParams{}, strict).explains);
    EXPECT_FALSE(checkStartSet({}, CalibrationParams{}).explains) << "no rows explain nothing";
}

TEST(ColdStart, BootstrapRecoversTheSetWithoutAStartAndKeepsTheData) {
    const CalibrationParams truth = coldTruth();
    std::vector<bool> spikes;
    const std::vector<Observation> rows = coldRows(truth, 3000, 0.01, 12, &spikes);
    const ModelSpec spec{ModelKind::SYM, 0};
    auto res = calibrateFromRows(rows, spec);
    ASSERT_TRUE(res) << res.error().message;
    EXPECT_EQ(res->path, StartPath::BOOTSTRAP);
    EXPECT_FALSE(res->hadStartSet);
    EXPECT_EQ(res->rows, rows.size());
    // The report's count: rows the 25 % rule against the identity would have rejected.
    EXPECT_EQ(res->rejectedByStartSet, checkStartSet(rows, CalibrationParams{}).beyond);
    EXPECT_GT(res->rejectedByStartSet, rows.size() / 2);
    // The closed form alone is pulled by the spikes; the robust iteration trims them.
    EXPECT_GE(res->first.robustIterations, 1);
    const double cfErr = (res->first.closedForm.offset_nT - truth.offset_nT).norm();
    const double firstErr = (res->first.params.offset_nT - truth.offset_nT).norm();
    std::printf(
        "closed form |Δo| %.1f nT, first set |Δo| %.1f nT, robust σ %.1f nT, %d "
        "iterations\n",
        cfErr, firstErr, res->first.robustSigma_nT, res->first.robustIterations);
    EXPECT_LT(firstErr, cfErr);
    EXPECT_LT(firstErr, 50.0);
    EXPECT_LT(res->first.robustSigma_nT, 30.0);  // σ_r = 15 nT·|Mᵀŷ|
    // ≥ 95 % of what the truth accepts is kept; no spike is kept.
    const std::vector<bool> ok = truthAccepts(rows, truth);
    std::size_t truthOk = 0, both = 0, spikesKept = 0;
    for (std::size_t i = 0; i < rows.size(); ++i) {
        truthOk += ok[i] ? 1U : 0U;
        both += (ok[i] && res->kept[i]) ? 1U : 0U;
        // A spike that flips the sign of a component keeps |B|: magnitude data cannot see it,
        // and the truth accepts it too. Every spike the truth rejects must be rejected.
        spikesKept += (spikes[i] && !ok[i] && res->kept[i]) ? 1U : 0U;
    }
    EXPECT_GE(static_cast<double>(both), 0.95 * static_cast<double>(truthOk));
    EXPECT_EQ(spikesKept, 0u);
    EXPECT_EQ(res->keptFinal,
              static_cast<std::size_t>(std::count(res->kept.begin(), res->kept.end(), true)));
    EXPECT_GE(res->keptByFirstSet, res->keptFinal);
    // The final fit: within 4σ of the truth, σ inflated by √τ (≥ 1), nothing undetermined.
    const ParamVec t = pack(truth, spec);
    for (int i = 0; i < paramCount(spec); ++i) {
        EXPECT_LT(std::abs(res->fit.values(i) - t(i)), 4.0 * res->fit.sigma(i))
            << res->fit.names[static_cast<std::size_t>(i)];
    }
    EXPECT_GE(res->fit.sigmaInflation, 1.0);
    EXPECT_FALSE(res->fit.anyUndetermined());
    EXPECT_TRUE(res->warnings.empty()) << res->warnings.front();
}

TEST(ColdStart, AStartSetThatExplainsTheDataIsUsedAndOneThatDoesNotIsReplaced) {
    const CalibrationParams truth = coldTruth();
    const std::vector<Observation> rows = coldRows(truth, 2000, 0.0, 13);
    const ModelSpec spec{ModelKind::SYM, 0};
    CalibrationParams near = truth;
    near.offset_nT += Eigen::Vector3d(300.0, -200.0, 150.0);
    auto good = calibrateFromRows(rows, spec, &near);
    ASSERT_TRUE(good) << good.error().message;
    EXPECT_EQ(good->path, StartPath::START_SET);
    EXPECT_TRUE(good->hadStartSet);
    EXPECT_EQ(good->rejectedByStartSet, 0u);
    EXPECT_EQ(good->first.robustIterations, 0) << "no bootstrap ran";
    const CalibrationParams identity;
    auto bad = calibrateFromRows(rows, spec, &identity);
    ASSERT_TRUE(bad) << bad.error().message;
    EXPECT_EQ(bad->path, StartPath::BOOTSTRAP);
    EXPECT_EQ(bad->rejectedByStartSet, checkStartSet(rows, identity).beyond);
    // Both reach the same set (the data decide, not the path).
    EXPECT_LT((good->fit.params.offset_nT - bad->fit.params.offset_nT).norm(), 1.0);
    EXPECT_LT((good->fit.params.matrix - bad->fit.params.matrix).norm(), 1e-4);
}

TEST(ColdStartDegenerate, NoRowsIsAnErrorThatSaysWhy) {
    auto r = calibrateFromRows({}, ModelSpec{ModelKind::DIAG, 0});
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().code, ErrorCode::DEGENERATE);
    EXPECT_NE(r.error().message.find("no rows passed the physical checks"), std::string::npos)
        << r.error().message;
}

TEST(ColdStartDegenerate, TooFewRowsIsAnErrorNamingBothCounts) {
    const std::vector<Observation> rows = coldRows(coldTruth(), 40, 0.0, 14);
    auto r = bootstrapFirstSet(rows, ModelSpec{ModelKind::SYM, 0});
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().code, ErrorCode::DEGENERATE);
    EXPECT_NE(r.error().message.find("40 rows"), std::string::npos) << r.error().message;
    EXPECT_NE(r.error().message.find("at least 90"), std::string::npos) << r.error().message;
    // The same rows are enough for the 3-parameter model (30).
    EXPECT_TRUE(bootstrapFirstSet(rows, ModelSpec{ModelKind::BIAS, 0}));
}

TEST(ColdStartDegenerate, NoAttitudeVariationIsAnErrorNamingTheSpreads) {
    std::mt19937_64 rng(15);
    test::SynthConfig cfg;
    cfg.n = 2000;
    cfg.degenerateSpread = 0.005;  // the field stays within ~0.3° of the sensor x axis
    const std::vector<Observation> rows = test::synthesize(coldTruth(), cfg, rng);
    auto r = calibrateFromRows(rows, ModelSpec{ModelKind::DIAG, 0});
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().code, ErrorCode::DEGENERATE);
    EXPECT_NE(r.error().message.find("no attitude variation"), std::string::npos)
        << r.error().message;
    EXPECT_NE(r.error().message.find("principal spreads"), std::string::npos);
}

TEST(ColdStartDegenerate, InvalidRowsAreRejectedByIndex) {
    std::vector<Observation> rows = coldRows(coldTruth(), 500, 0.0, 16);
    rows[123].refMagnitude_nT = -1.0;
    auto r = calibrateFromRows(rows, ModelSpec{ModelKind::DIAG, 0});
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().code, ErrorCode::INVALID_ARGUMENT);
    EXPECT_NE(r.error().message.find("observation 123"), std::string::npos) << r.error().message;
}

TEST(ColdStartDegenerate, AnImplausibleFirstSetIsAnErrorNamingTheBound) {
    // The data are explained by gains of ~2.6: beyond the absolute bound of a first set.
    CalibrationParams truth = coldTruth();
    truth.matrix *= 3.0;
    const std::vector<Observation> rows = coldRows(truth, 2000, 0.0, 17);
    auto r = bootstrapFirstSet(rows, ModelSpec{ModelKind::SYM, 0});
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().code, ErrorCode::DEGENERATE);
    EXPECT_NE(r.error().message.find("not plausible"), std::string::npos) << r.error().message;
    EXPECT_NE(r.error().message.find("[0.5, 2]"), std::string::npos) << r.error().message;
    // With the bound widened the same data give a set (the bound is the only reason).
    BootstrapConfig wide;
    wide.maxGain = 4.0;
    EXPECT_TRUE(bootstrapFirstSet(rows, ModelSpec{ModelKind::SYM, 0}, wide));
}

TEST(ColdStartDegenerate, AWeaklyExcitedAxisIsAWarningNamingTheDirection) {
    // The field direction stays near the x–y plane: z is barely excited. Enough spread for a
    // fit, but M33 is undetermined: a warning names it and the fit flags it.
    std::mt19937_64 rng(18);
    std::normal_distribution<double> n01(0.0, 1.0);
    const CalibrationParams truth = coldTruth();
    const Eigen::Matrix3d minv = truth.matrix.inverse();
    std::vector<Observation> rows;
    for (int i = 0; i < 3000; ++i) {
        const Eigen::Vector3d d = Eigen::Vector3d(n01(rng), n01(rng), 1e-3 * n01(rng)).normalized();
        const Eigen::Vector3d b = (24000.0 + 12000.0 * std::abs(n01(rng))) * d;
        const Eigen::Vector3d raw = minv * b + truth.offset_nT;
        Observation o;
        for (int a = 0; a < 3; ++a) {
            o.field_S_nT[static_cast<std::size_t>(a)] = raw(a) + 15.0 * n01(rng);
        }
        o.refMagnitude_nT = b.norm();
        o.sensorSigma_nT = 15.0;
        o.t_unix_s = 1.7e9 + i;
        rows.push_back(o);
    }
    auto r = calibrateFromRows(rows, ModelSpec{ModelKind::DIAG, 0});
    ASSERT_TRUE(r) << r.error().message;
    EXPECT_TRUE(r->fit.anyUndetermined()) << r->fit.reason;
    EXPECT_TRUE(r->fit.isUndetermined(2)) << "M33";
    for (const std::string& w : r->warnings) {
        std::printf("warning: %s\n", w.c_str());
    }
    bool named = false;
    for (const std::string& w : r->warnings) {
        named = named ||
                (w.find("undetermined") != std::string::npos && w.find("M33") != std::string::npos);
    }
    EXPECT_TRUE(named) << "no warning names M33";
    // The well-excited parameters are not flagged, and are right.
    EXPECT_FALSE(r->fit.isUndetermined(0)) << "M11";
    EXPECT_FALSE(r->fit.isUndetermined(3)) << "o_x";
    EXPECT_NEAR(r->fit.params.matrix(0, 0), truth.matrix(0, 0), 4.0 * r->fit.sigma(0));
    EXPECT_NEAR(r->fit.params.offset_nT(0), truth.offset_nT(0), 4.0 * r->fit.sigma(3));
    // The undetermined gain is held at the factory value, not left at noise.
    EXPECT_DOUBLE_EQ(r->fit.params.matrix(2, 2), 1.0);
}

TEST(BootstrapWindow, BoundedAndAllocatedAtConstruction) {
    const ModelSpec spec{ModelKind::SYM, 0};
    BootstrapWindow w(1500, spec);
    EXPECT_EQ(w.capacity(), 1500u);
    EXPECT_EQ(w.minimumRows(), 90u);
    const std::vector<Observation> rows = coldRows(coldTruth(), 1600, 0.0, 19);
    std::size_t added = 0;
    for (const Observation& o : rows) {
        added += w.add(o) ? 1U : 0U;
    }
    EXPECT_EQ(added, 1500u) << "the window refuses samples when full";
    EXPECT_TRUE(w.full());
    Observation bad = rows[0];
    bad.field_S_nT[1] = std::nan("");
    w.clear();
    EXPECT_FALSE(w.add(bad));
    EXPECT_EQ(w.size(), 0u);
    for (std::size_t i = 0; i < 1500; ++i) {
        w.add(rows[i]);
    }
    auto res = w.run();
    ASSERT_TRUE(res) << res.error().message;
    EXPECT_EQ(res->path, StartPath::BOOTSTRAP);
    EXPECT_EQ(res->rows, 1500u);
    auto direct = calibrateFromRows(std::span(rows).first(1500), spec);
    ASSERT_TRUE(direct);
    EXPECT_EQ(res->fit.values, direct->fit.values) << "the window runs the same chain";
}

}  // namespace
}  // namespace magcal::calib
