// rls with housekeeping (+hk) terms (RlsHk::ESTIMATE, HkCentredAccumulator): synthetic data
// with known hk truth (synthetic.hpp) — estimates within 3σ, NEES over seeds consistent with
// its dimension, agreement with nlls, the fit without hk terms biased, exact checkpoints, and
// the model without hk terms unchanged.
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "calib/calib.hpp"
#include "calib/rls_hk.hpp"
#include "synthetic.hpp"

namespace magcal::calib {
namespace {

using test::SynthConfig;

std::vector<Observation> makeData(ModelSpec spec, std::size_t n, std::uint64_t seed) {
    std::mt19937_64 rng(seed);
    SynthConfig cfg;
    cfg.n = n;
    cfg.hkCount = spec.hkCount;
    return test::synthesize(test::standardTruth(spec), cfg, rng);
}

/// Normalised estimation error (θ̂ − θ)ᵀ P⁻¹ (θ̂ − θ) with P the estimator's own covariance.
double nees(const RlsEstimator& rls, ModelSpec spec, const CalibrationParams& est) {
    const Eigen::MatrixXd cov = rls.covariance();
    const Eigen::VectorXd e =
        Eigen::VectorXd(pack(est, spec) - pack(test::standardTruth(spec), spec));
    return e.dot(cov.ldlt().solve(e));
}

struct HkCase {
    ModelKind kind;
    std::uint8_t k;
};

class RlsHkTruth : public ::testing::TestWithParam<HkCase> {};

TEST_P(RlsHkTruth, EstimateWithinThreeSigmaOfTruthAndAgreesWithNlls) {
    const ModelSpec spec{GetParam().kind, GetParam().k};
    const auto data = makeData(spec, 4000, 20261214);
    RlsEstimator rls(spec, Eigen::Matrix3d::Identity(), RlsHk::ESTIMATE);
    ASSERT_EQ(rls.spec().hkCount, spec.hkCount);
    for (const Observation& o : data) {
        ASSERT_EQ(rls.update(o), UpdateCode::ACCEPTED);
    }
    CalibrationParams est;
    ASSERT_TRUE(rls.estimate(est));
    ASSERT_EQ(est.hkCount, spec.hkCount);
    const Eigen::MatrixXd cov = rls.covariance();
    ASSERT_EQ(cov.rows(), paramCount(spec));
    const ParamVec t = pack(test::standardTruth(spec), spec);
    const ParamVec v = pack(est, spec);
    const auto names = paramNames(spec);
    // The batch optimum of the magnitude likelihood, with its own covariance.
    auto nl = fitNlls(DataSplit{data, {}, {}}, spec);
    ASSERT_TRUE(nl) << nl.error().message;
    for (int i = 0; i < paramCount(spec); ++i) {
        const double sigma = std::sqrt(cov(i, i));
        EXPECT_LT(std::abs(v(i) - t(i)), 3.0 * sigma)
            << names[static_cast<std::size_t>(i)] << ": rls " << v(i) << " truth " << t(i)
            << " sigma " << sigma;
        // Same information: rls's σ is nlls's within 15 %, its estimate within 0.3 σ of nlls's.
        EXPECT_NEAR(sigma / nl->sigma(i), 1.0, 0.15) << names[static_cast<std::size_t>(i)];
        EXPECT_LT(std::abs(v(i) - nl->values(i)), 0.3 * sigma)
            << names[static_cast<std::size_t>(i)] << ": rls " << v(i) << " nlls " << nl->values(i);
    }
}

INSTANTIATE_TEST_SUITE_P(Models, RlsHkTruth,
                         ::testing::Values(HkCase{ModelKind::BIAS, 1}, HkCase{ModelKind::DIAG, 2},
                                           HkCase{ModelKind::SYM, 2}, HkCase{ModelKind::SYM, 3}));

TEST(RlsHk, MeanNeesOverSeedsIsItsDimension) {
    // 40 seeds of sym+2 (15 parameters): mean NEES ~ 15 ± sqrt(2·15/40) = ± 0.87 if the
    // covariance is honest; an over-confident one (σ too small by 20 %) would read ≈ 23.
    const ModelSpec spec{ModelKind::SYM, 2};
    constexpr int SEEDS = 40;
    double sum = 0.0;
    int within = 0;  // per seed: NEES below the chi²(15) 99 % point, 30.6
    for (int s = 0; s < SEEDS; ++s) {
        const auto data = makeData(spec, 2000, 1000U + static_cast<std::uint64_t>(s));
        RlsEstimator rls(spec, Eigen::Matrix3d::Identity(), RlsHk::ESTIMATE);
        for (const Observation& o : data) {
            rls.update(o);
        }
        CalibrationParams est;
        ASSERT_TRUE(rls.estimate(est));
        const double n = nees(rls, spec, est);
        sum += n;
        within += n < 30.6 ? 1 : 0;
    }
    const double mean = sum / SEEDS;
    std::printf("rls sym+2: mean NEES %.2f over %d seeds (dimension 15), %d below 30.6\n", mean,
                SEEDS, within);
    EXPECT_NEAR(mean, 15.0, 3.5);
    EXPECT_GE(within, SEEDS - 2);
}

TEST(RlsHk, WithoutTheHkTermsTheFitIsBiased) {
    const ModelSpec spec{ModelKind::SYM, 2};
    const auto data = makeData(spec, 4000, 77);
    RlsEstimator with(spec, Eigen::Matrix3d::Identity(), RlsHk::ESTIMATE);
    RlsEstimator without(spec);  // RlsHk::IGNORE: the core model only
    ASSERT_EQ(without.spec().hkCount, 0);
    for (const Observation& o : data) {
        with.update(o);
        without.update(o);
    }
    CalibrationParams a;
    CalibrationParams b;
    ASSERT_TRUE(with.estimate(a));
    ASSERT_TRUE(without.estimate(b));
    const CalibrationParams truth = test::standardTruth(spec);
    const Eigen::MatrixXd covB = without.covariance();
    // The hk biases (~150-190 nT × h, h ∈ {0} ∪ U(0, 2)) leak into the offsets: far outside
    // the no-hk fit's own 3σ, while the +hk fit is at the truth.
    double worst = 0.0;
    for (int i = 0; i < 3; ++i) {
        const double sigma = std::sqrt(covB(6 + i, 6 + i));
        worst = std::max(worst, std::abs(b.offset_nT(i) - truth.offset_nT(i)) / sigma);
    }
    EXPECT_GT(worst, 10.0) << "offset error of the fit without hk terms, in its own σ";
    EXPECT_LT((a.offset_nT - truth.offset_nT).norm(), 5.0);
    const double rmsWith = residualStats(data, a).rms_nT;
    const double rmsWithout = residualStats(data, b).rms_nT;
    std::printf("rls sym+2 rms: with hk %.1f nT, without %.1f nT; without-hk offset error %.0f σ\n",
                rmsWith, rmsWithout, worst);
    EXPECT_LT(rmsWith, 16.5);  // the 15 nT floor
    EXPECT_GT(rmsWithout, 3.0 * rmsWith);
}

TEST(RlsHk, CheckpointRestoresExactly) {
    const ModelSpec spec{ModelKind::SYM, 3};
    const auto data = makeData(spec, 1500, 5);
    RlsEstimator whole(spec, Eigen::Matrix3d::Identity(), RlsHk::ESTIMATE);
    RlsEstimator first(spec, Eigen::Matrix3d::Identity(), RlsHk::ESTIMATE);
    for (std::size_t i = 0; i < data.size(); ++i) {
        whole.update(data[i]);
        if (i < 700) {
            first.update(data[i]);
        }
    }
    const RlsStatistics st = first.state();
    EXPECT_EQ(st.mean.size(), rlsRegressorCount(spec));
    EXPECT_EQ(rlsRegressorCount(spec), 9 + 9 + 3 + 6);
    RlsEstimator resumed(spec, Eigen::Matrix3d::Identity(), RlsHk::ESTIMATE);
    ASSERT_TRUE(resumed.restore(st));
    EXPECT_EQ(resumed.count(), 700U);
    for (std::size_t i = 700; i < data.size(); ++i) {
        resumed.update(data[i]);
    }
    CalibrationParams a;
    CalibrationParams b;
    ASSERT_TRUE(whole.estimate(a));
    ASSERT_TRUE(resumed.estimate(b));
    EXPECT_EQ(pack(a, spec), pack(b, spec));
    // Another model's statistics are refused, leaving the estimator unchanged.
    RlsEstimator other(ModelSpec{ModelKind::SYM, 2}, Eigen::Matrix3d::Identity(), RlsHk::ESTIMATE);
    EXPECT_FALSE(other.restore(st));
    EXPECT_EQ(other.count(), 0U);
    RlsEstimator core(ModelSpec{ModelKind::SYM, 0});
    EXPECT_FALSE(core.restore(st));
    RlsStatistics bad = st;
    bad.scatter(3, 2) = std::numeric_limits<double>::quiet_NaN();
    EXPECT_FALSE(resumed.restore(bad));
}

TEST(RlsHk, WithoutHkTermsTheStatisticsAreTheCentredAccumulatorsBitForBit) {
    const ModelSpec spec{ModelKind::SYM, 0};
    const auto data = makeData(ModelSpec{ModelKind::SYM, 2}, 1000, 9);
    RlsEstimator rls(ModelSpec{ModelKind::SYM, 2});  // IGNORE: hk terms dropped
    RlsEstimator rlsZero(spec, Eigen::Matrix3d::Identity(), RlsHk::ESTIMATE);  // K = 0
    CentredAccumulator acc(ModelKind::SYM);
    for (const Observation& o : data) {
        rls.update(o);
        rlsZero.update(o);
        acc.add(o);
    }
    CalibrationParams a;
    CalibrationParams b;
    CalibrationParams c;
    ASSERT_TRUE(rls.estimate(a));
    ASSERT_TRUE(rlsZero.estimate(b));
    ASSERT_TRUE(acc.estimate(c, 5));
    EXPECT_EQ(pack(a, spec), pack(c, spec));
    EXPECT_EQ(pack(b, spec), pack(c, spec));
    EXPECT_EQ(a.hkCount, 0);
    // A checkpoint of the core model round-trips through RlsStatistics exactly.
    RlsEstimator resumed(spec);
    ASSERT_TRUE(resumed.restore(rls.state()));
    CalibrationParams d;
    ASSERT_TRUE(resumed.estimate(d));
    EXPECT_EQ(pack(d, spec), pack(c, spec));
}

TEST(RlsHk, ZeroChannelGeneralPathAgreesWithCentredAccumulator) {
    // HkCentredAccumulator with K = 0 is the same estimator by another route (Jacobi-scaled
    // solve, Gauss–Newton with step halving): the same set to ~1e-9.
    for (ModelKind kind : {ModelKind::BIAS, ModelKind::DIAG, ModelKind::SYM}) {
        const ModelSpec spec{kind, 0};
        const auto data = makeData(spec, 1500, 31);
        HkCentredAccumulator hk(spec);
        CentredAccumulator acc(kind);
        for (const Observation& o : data) {
            hk.add(o);
            acc.add(o);
        }
        CalibrationParams a;
        CalibrationParams b;
        ASSERT_TRUE(hk.estimate(a));
        ASSERT_TRUE(acc.estimate(b, 5));
        EXPECT_LT((a.offset_nT - b.offset_nT).norm(), 1e-6) << toString(kind);
        EXPECT_LT((a.matrix - b.matrix).norm(), 1e-10) << toString(kind);
        const Eigen::MatrixXd fa = hk.standardFisher(a);
        const Eigen::MatrixXd fb = acc.standardFisher(a, spec);
        EXPECT_LT((fa - fb).norm(), 1e-5 * fb.norm()) << toString(kind);
    }
}

TEST(RlsHk, AnAlwaysZeroChannelGetsNoTermAndNoNaN) {
    const ModelSpec spec{ModelKind::DIAG, 2};
    auto data = makeData(ModelSpec{ModelKind::DIAG, 1}, 3000, 13);
    for (Observation& o : data) {
        o.hkCount = 2;
        o.hk[1] = 0.0;  // channel 1 never on
    }
    RlsEstimator rls(spec, Eigen::Matrix3d::Identity(), RlsHk::ESTIMATE);
    for (const Observation& o : data) {
        rls.update(o);
    }
    CalibrationParams est;
    ASSERT_TRUE(rls.estimate(est));
    EXPECT_TRUE(pack(est, spec).allFinite());
    EXPECT_EQ(est.hk_nT_per_unit.col(1), Eigen::Vector3d::Zero());
    const CalibrationParams truth = test::standardTruth(ModelSpec{ModelKind::DIAG, 1});
    EXPECT_LT((est.hk_nT_per_unit.col(0) - truth.hk_nT_per_unit.col(0)).norm(), 5.0);
    EXPECT_LT((est.offset_nT - truth.offset_nT).norm(), 5.0);
    // The unobservable channel shows as weak; the covariance stays finite.
    const Observability ob = rls.observabilityNow(36000.0);
    bool weakC1 = false;
    for (const auto& n : ob.weakParameters) {
        weakC1 = weakC1 || n.rfind("c1_", 0) == 0;
    }
    EXPECT_TRUE(weakC1);
    EXPECT_TRUE(rls.covariance().allFinite());
}

TEST(RlsHk, BadSamplesAreIgnoredWithACode) {
    const ModelSpec spec{ModelKind::SYM, 2};
    const auto data = makeData(spec, 10, 3);
    RlsEstimator rls(spec, Eigen::Matrix3d::Identity(), RlsHk::ESTIMATE);
    Observation bad = data[0];
    bad.hk[1] = std::numeric_limits<double>::quiet_NaN();
    EXPECT_EQ(rls.update(bad), UpdateCode::NON_FINITE);
    bad = data[0];
    bad.refMagnitude_nT = 0.0;
    EXPECT_EQ(rls.update(bad), UpdateCode::BAD_REFERENCE);
    EXPECT_EQ(rls.count(), 0U);
    CalibrationParams est;
    EXPECT_FALSE(rls.estimate(est));  // too few samples: out unchanged
    EXPECT_EQ(est.hkCount, 0);
}

TEST(RlsHk, FitRlsReportsTheHkTerms) {
    const ModelSpec spec{ModelKind::DIAG, 2};
    const auto data = makeData(spec, 3000, 21);
    auto rep = fitRls(
        DataSplit{std::span(data).subspan(0, 2500), std::span(data).subspan(2500), {}}, spec);
    ASSERT_TRUE(rep) << rep.error().message;
    EXPECT_TRUE(rep->converged) << rep->reason;
    ASSERT_EQ(rep->values.size(), paramCount(spec));
    ASSERT_EQ(rep->names.back(), "c1_z");
    const ParamVec t = pack(test::standardTruth(spec), spec);
    for (int i = 0; i < paramCount(spec); ++i) {
        EXPECT_LT(std::abs(rep->values(i) - t(i)), 3.0 * rep->sigma(i))
            << rep->names[static_cast<std::size_t>(i)];
    }
    EXPECT_LT(rep->val.rms_nT, 16.5);
}

}  // namespace
}  // namespace magcal::calib
