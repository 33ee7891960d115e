// `ekf`: with Q = 0 a sequential ML estimator on the standard synthetic case (RMS error within
// 1.3× the Cramér–Rao bound, filter covariance consistent: mean NEES within [0.7, 1.5] × p),
// + hk terms, exact checkpoint/restore, process noise and covariance inflation.
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "calib/calib.hpp"
#include "calib/ekf.hpp"
#include "synthetic.hpp"

namespace magcal::calib {
namespace {

constexpr int SEEDS = 50;

class EkfEfficiency : public ::testing::TestWithParam<ModelKind> {};

TEST_P(EkfEfficiency, WithinOnePointThreeOfCramerRaoAndConsistent) {
    // The accuracy table's case: N = 2000, σ_s = 15 nT, σ_ref = 0, standard truth.
    const ModelSpec spec{GetParam(), 0};
    const CalibrationParams truth = test::standardTruth(spec);
    test::SynthConfig cfg;
    cfg.n = 2000;
    const int p = paramCount(spec);
    const ParamVec t = pack(truth, spec);
    Eigen::VectorXd sumSq = Eigen::VectorXd::Zero(p);
    Eigen::VectorXd crlbSum = Eigen::VectorXd::Zero(p);
    double neesSum = 0.0;
    std::mt19937_64 rng(1234);
    for (int run = 0; run < SEEDS; ++run) {
        const std::vector<Observation> data = test::synthesize(truth, cfg, rng);
        EkfEstimator ekf(spec, EkfConfig::constantParameters());
        for (const Observation& o : data) {
            ASSERT_EQ(ekf.update(o), UpdateCode::ACCEPTED);
        }
        auto crlb = cramerRaoBound(data, spec, truth, cfg.sensorSigma_nT, cfg.refSigma_nT);
        ASSERT_TRUE(crlb) << crlb.error().message;
        const Eigen::VectorXd e = ekf.values() - t;
        for (int i = 0; i < p; ++i) {
            sumSq(i) += e(i) * e(i);
            crlbSum(i) += (*crlb)(i, i);
        }
        const Eigen::MatrixXd pm = ekf.covariance();
        neesSum += e.dot(pm.ldlt().solve(e));
    }
    const std::vector<std::string> names = paramNames(spec);
    double worst = 0.0;
    for (int i = 0; i < p; ++i) {
        const double ratio = std::sqrt(sumSq(i) / crlbSum(i));
        worst = std::max(worst, ratio);
        EXPECT_LE(ratio, 1.3) << toString(spec.kind) << " " << names[static_cast<std::size_t>(i)]
                              << " RMS/CRLB " << ratio;
        EXPECT_GE(ratio, 0.7) << names[static_cast<std::size_t>(i)]
                              << " beats the bound: " << ratio;
    }
    const double nees = neesSum / SEEDS;
    RecordProperty("max_ratio", std::to_string(worst));
    RecordProperty("mean_nees", std::to_string(nees));
    EXPECT_GE(nees, 0.7 * p) << "mean NEES " << nees << " for " << p << " parameters";
    EXPECT_LE(nees, 1.5 * p) << "mean NEES " << nees << " for " << p << " parameters";
}

INSTANTIATE_TEST_SUITE_P(Models, EkfEfficiency,
                         ::testing::Values(ModelKind::BIAS, ModelKind::DIAG, ModelKind::SYM),
                         [](const ::testing::TestParamInfo<ModelKind>& i) {
                             return std::string(toString(i.param));
                         });

TEST(Ekf, FitEkfAgreesWithNllsAndReports) {
    const ModelSpec spec{ModelKind::SYM, 0};
    const CalibrationParams truth = test::standardTruth(spec);
    std::mt19937_64 rng(5);
    test::SynthConfig cfg;
    cfg.n = 3000;
    const auto data = test::synthesize(truth, cfg, rng);
    const std::span<const Observation> all(data);
    const DataSplit split{all.subspan(0, 2500), all.subspan(2500), {}};
    auto ekf = fitEkf(split, spec, EkfConfig::constantParameters());
    auto nlls = fitNlls(split, spec);
    ASSERT_TRUE(ekf) << ekf.error().message;
    ASSERT_TRUE(nlls) << nlls.error().message;
    EXPECT_EQ(ekf->method, "ekf");
    EXPECT_TRUE(ekf->converged) << ekf->reason;
    EXPECT_NE(ekf->reason.find("Q = 0"), std::string::npos) << ekf->reason;
    for (int i = 0; i < paramCount(spec); ++i) {
        // Both efficient on the same data: they agree to a fraction of their σ.
        EXPECT_NEAR(ekf->values(i), nlls->values(i), 0.3 * nlls->sigma(i)) << ekf->names[i];
    }
    EXPECT_NEAR(ekf->val.rms_nT, nlls->val.rms_nT, 0.01 * nlls->val.rms_nT);
    // Invalid data is an error naming the sample.
    std::vector<Observation> bad(data.begin(), data.begin() + 50);
    bad[7].refMagnitude_nT = -1.0;
    auto r = fitEkf(DataSplit{bad, {}, {}}, spec);
    ASSERT_FALSE(r);
    EXPECT_NE(r.error().message.find("7"), std::string::npos) << r.error().message;
}

TEST(Ekf, HousekeepingTermsWithinFourSigmaOfTruth) {
    const ModelSpec spec{ModelKind::SYM, 2};
    const CalibrationParams truth = test::standardTruth(spec);
    std::mt19937_64 rng(11);
    test::SynthConfig cfg;
    cfg.n = 3000;
    cfg.hkCount = 2;
    const auto data = test::synthesize(truth, cfg, rng);
    EkfEstimator ekf(spec, EkfConfig::constantParameters());
    for (const Observation& o : data) {
        ASSERT_EQ(ekf.update(o), UpdateCode::ACCEPTED);
    }
    const ParamVec t = pack(truth, spec);
    const std::vector<std::string> names = paramNames(spec);
    ASSERT_EQ(ekf.values().size(), 15);
    for (int i = 0; i < 15; ++i) {
        const double sigma = std::sqrt(ekf.covariance()(i, i));
        EXPECT_LT(std::abs(ekf.values()(i) - t(i)), 4.0 * sigma)
            << names[static_cast<std::size_t>(i)] << " " << ekf.values()(i) << " vs " << t(i);
    }
    EXPECT_EQ(ekf.params().hkCount, 2);
}

TEST(Ekf, CheckpointRestoreIsExact) {
    const ModelSpec spec{ModelKind::DIAG, 1};
    std::mt19937_64 rng(3);
    test::SynthConfig cfg;
    cfg.n = 800;
    cfg.hkCount = 1;
    const auto data = test::synthesize(test::standardTruth(spec), cfg, rng);
    EkfEstimator a(spec);
    for (std::size_t i = 0; i < 400; ++i) {
        a.update(data[i]);
    }
    EkfEstimator b(spec);
    ASSERT_TRUE(b.restore(a.state()));
    for (std::size_t i = 400; i < data.size(); ++i) {
        a.update(data[i]);
        b.update(data[i]);
    }
    EXPECT_EQ(a.count(), b.count());
    EXPECT_TRUE(a.values() == b.values()) << "state differs after restore";
    EXPECT_TRUE(a.covariance() == b.covariance());
    // A state of another model or a non-finite one is refused and changes nothing.
    EkfEstimator other(ModelSpec{ModelKind::SYM, 0});
    const ParamVec before = other.values();
    EXPECT_FALSE(other.restore(a.state()));
    EXPECT_TRUE(other.values() == before);
    EkfState broken = a.state();
    broken.covariance(0, 0) = std::nan("");
    EXPECT_FALSE(b.restore(broken));
}

TEST(Ekf, ProcessNoiseGrowsTheCovarianceWithElapsedTime) {
    // Two samples 100 s apart: the second sees P + q²·100 s on each offset (before its update).
    EkfConfig cfg;
    cfg.q.offset_nT_per_sqrt_s = 2.0;
    cfg.q.gain_per_sqrt_s = 0.0;
    cfg.maxStep_s = 1e9;
    cfg.initialOffsetSigma_nT = 10.0;
    const ModelSpec spec{ModelKind::BIAS, 0};
    Observation o{.field_S_nT = {30000.0, 0.0, 0.0},
                  .refMagnitude_nT = 30000.0,
                  .refSigma_nT = 0.0,
                  .sensorSigma_nT = 15.0,
                  .t_unix_s = 1000.0};
    EkfEstimator ekf(spec, cfg);
    ASSERT_EQ(ekf.update(o), UpdateCode::ACCEPTED);
    const double pyy = ekf.covariance()(1, 1);  // y is orthogonal to the measured direction
    o.t_unix_s = 1100.0;
    ASSERT_EQ(ekf.update(o), UpdateCode::ACCEPTED);
    EXPECT_DOUBLE_EQ(pyy, 100.0);
    EXPECT_NEAR(ekf.covariance()(1, 1), pyy + 4.0 * 100.0, 1e-9);
    // With Q = 0 nothing is added; a time going backwards adds nothing either.
    EkfEstimator still(spec, EkfConfig::constantParameters());
    still.update(o);
    const double p0 = still.covariance()(1, 1);
    o.t_unix_s = 5000.0;
    still.update(o);
    EXPECT_DOUBLE_EQ(still.covariance()(1, 1), p0);
    EkfEstimator back(spec, cfg);
    back.update(o);
    const double pb = back.covariance()(1, 1);
    o.t_unix_s = 10.0;
    back.update(o);
    EXPECT_DOUBLE_EQ(back.covariance()(1, 1), pb);
}

TEST(Ekf, InflateLetsTheFilterRelearnAStep) {
    // Converged on one offset, then the offset steps by +1500 nT on x. Without inflation the
    // Q = 0 filter is stuck near the old value; after inflate() it re-learns within 4σ.
    const ModelSpec spec{ModelKind::DIAG, 0};
    CalibrationParams truth = test::standardTruth(spec);
    std::mt19937_64 rng(8);
    test::SynthConfig cfg;
    cfg.n = 2000;
    const auto before = test::synthesize(truth, cfg, rng);
    truth.offset_nT.x() += 1500.0;
    const auto after = test::synthesize(truth, cfg, rng);
    EkfEstimator stuck(spec, EkfConfig::constantParameters());
    EkfEstimator relearn(spec, EkfConfig::constantParameters());
    for (const Observation& o : before) {
        stuck.update(o);
        relearn.update(o);
    }
    relearn.inflate(1.0, EKF_OFFSETS | EKF_GAINS);
    for (const Observation& o : after) {
        stuck.update(o);
        relearn.update(o);
    }
    const int ox = 3;
    const double sigma = std::sqrt(relearn.covariance()(ox, ox));
    EXPECT_LT(std::abs(relearn.values()(ox) - truth.offset_nT.x()), 4.0 * sigma)
        << relearn.values()(ox);
    EXPECT_GT(std::abs(stuck.values()(ox) - truth.offset_nT.x()), 100.0) << stuck.values()(ox);
}

TEST(Ekf, RejectsBadSamplesWithoutChangingTheState) {
    const ModelSpec spec{ModelKind::SYM, 0};
    EkfEstimator ekf(spec);
    Observation o{.field_S_nT = {20000.0, 10000.0, 5000.0},
                  .refMagnitude_nT = 23000.0,
                  .refSigma_nT = 10.0,
                  .sensorSigma_nT = 15.0,
                  .t_unix_s = 1.0};
    o.field_S_nT[1] = std::nan("");
    EXPECT_EQ(ekf.update(o), UpdateCode::NON_FINITE);
    o.field_S_nT[1] = 10000.0;
    o.refMagnitude_nT = 0.0;
    EXPECT_EQ(ekf.update(o), UpdateCode::BAD_REFERENCE);
    o.refMagnitude_nT = 23000.0;
    o.refSigma_nT = 0.0;
    o.sensorSigma_nT = 0.0;
    EXPECT_EQ(ekf.update(o), UpdateCode::BAD_REFERENCE);
    EXPECT_EQ(ekf.count(), 0U);
    o.field_S_nT = {0.0, 0.0, 0.0};
    o.sensorSigma_nT = 15.0;
    EXPECT_EQ(ekf.update(o), UpdateCode::DEGENERATE);
    EXPECT_EQ(ekf.count(), 0U);
    EXPECT_TRUE(ekf.values() == pack(project(CalibrationParams{}, spec), spec));
}

}  // namespace
}  // namespace magcal::calib
