// Housekeeping models, Huber loss, streaming estimators against their batch counterparts, and
// large (BRMM-like) offsets without a start set.
#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "calib/calib.hpp"
#include "synthetic.hpp"

namespace magcal::calib {
namespace {

void expectWithin3Sigma(const FitReport& rep, const CalibrationParams& truth, ModelSpec spec) {
    const ParamVec t = pack(truth, spec);
    for (int i = 0; i < paramCount(spec); ++i) {
        EXPECT_LT(std::abs(rep.values(i) - t(i)), 3.0 * rep.sigma(i))
            << rep.method << " " << rep.names[static_cast<std::size_t>(i)] << " est "
            << rep.values(i) << " truth " << t(i) << " sigma " << rep.sigma(i);
    }
}

TEST(Housekeeping, NllsAndSgdPreRecoverCurrentDrivenBias) {
    for (ModelSpec spec : {ModelSpec{ModelKind::DIAG, 1}, ModelSpec{ModelKind::SYM, 2}}) {
        std::mt19937_64 rng(31);
        test::SynthConfig cfg;
        cfg.n = 3000;
        cfg.hkCount = spec.hkCount;
        const CalibrationParams truth = test::standardTruth(spec);
        const auto data = test::synthesize(truth, cfg, rng);
        const std::span<const Observation> all(data);
        const DataSplit split{all.subspan(0, 2500), all.subspan(2500), {}};
        auto nl = fitNlls(split, spec);
        ASSERT_TRUE(nl) << nl.error().message;
        EXPECT_TRUE(nl->converged) << nl->reason;
        EXPECT_EQ(nl->names.size(), static_cast<std::size_t>(paramCount(spec)));
        expectWithin3Sigma(*nl, truth, spec);
        std::mt19937_64 r2(5);
        auto sp = fitSgd(split, spec, sgdPresetPre(), r2);
        ASSERT_TRUE(sp) << sp.error().message;
        expectWithin3Sigma(*sp, truth, spec);
        // Ignoring the channel (the paper's model on all samples) is clearly worse.
        auto plain = fitNlls(split, ModelSpec{spec.kind, 0});
        ASSERT_TRUE(plain);
        EXPECT_GT(plain->val.rms_nT, 2.0 * nl->val.rms_nT);
    }
}

TEST(Huber, RobustLossResistsOutliers) {
    std::mt19937_64 rng(41);
    const ModelSpec spec{ModelKind::DIAG, 0};
    test::SynthConfig cfg;
    cfg.n = 2000;
    const CalibrationParams truth = test::standardTruth(spec);
    auto data = test::synthesize(truth, cfg, rng);
    for (std::size_t i = 0; i < data.size(); i += 25) {
        data[i].refMagnitude_nT += 2000.0;  // 4% of samples with a one-sided 2 µT error
    }
    NllsConfig huber;
    huber.huberK = 2.0;
    auto plain = fitNlls(DataSplit{data, {}, {}}, spec);
    auto robust = fitNlls(DataSplit{data, {}, {}}, spec, huber);
    ASSERT_TRUE(plain && robust);
    const ParamVec t = pack(truth, spec);
    const double ePlain = (plain->values - Eigen::VectorXd(t)).cwiseQuotient(robust->sigma).norm();
    const double eRobust =
        (robust->values - Eigen::VectorXd(t)).cwiseQuotient(robust->sigma).norm();
    EXPECT_LT(eRobust, 0.2 * ePlain) << "plain " << ePlain << " robust " << eRobust;
}

TEST(Streaming, RlsMatchesBatchTwoStepAndHasASymmetricCovariance) {
    std::mt19937_64 rng(51);
    const ModelSpec spec{ModelKind::SYM, 0};
    test::SynthConfig cfg;
    cfg.n = 4000;
    const auto data = test::synthesize(test::standardTruth(spec), cfg, rng);
    RlsEstimator rls(spec);
    for (const Observation& o : data) {
        ASSERT_EQ(rls.update(o), UpdateCode::ACCEPTED);
    }
    CalibrationParams p;
    ASSERT_TRUE(rls.estimate(p));
    auto ts = fitTwoStep(DataSplit{data, {}, {}}, spec);
    ASSERT_TRUE(ts);
    const ParamVec a = pack(p, spec);
    for (int i = 0; i < paramCount(spec); ++i) {
        EXPECT_LT(std::abs(a(i) - ts->values(i)), 0.1 * ts->sigma(i)) << ts->names[i];
    }
    const Eigen::MatrixXd cov = rls.covariance();
    ASSERT_EQ(cov.rows(), paramCount(spec));
    EXPECT_TRUE(cov.allFinite());
    EXPECT_LT((cov - cov.transpose()).norm(), 1e-12 * cov.norm());
    // The streaming covariance agrees with the batch report's within 10% per parameter.
    for (int i = 0; i < paramCount(spec); ++i) {
        EXPECT_NEAR(std::sqrt(cov(i, i)) / ts->sigma(i), 1.0, 0.1) << ts->names[i];
    }
    const Observability ob = rls.observabilityNow(36000.0);
    EXPECT_TRUE(ob.weak.empty());
}

TEST(Streaming, OnePassPreconditionedSgdConverges) {
    std::mt19937_64 rng(61);
    const ModelSpec spec{ModelKind::DIAG, 0};
    test::SynthConfig cfg;
    cfg.n = 30000;
    const CalibrationParams truth = test::standardTruth(spec);
    const auto data = test::synthesize(truth, cfg, rng);
    SgdStreamConfig c;
    c.preconditioned = true;
    c.biasLearningRate = 0.02;
    c.batchSize = 10;
    SgdStream s(spec, c);
    for (const Observation& o : data) {
        s.update(o);
    }
    const CalibrationParams p = s.params();
    EXPECT_LT((p.offset_nT - truth.offset_nT).norm(), 10.0);
    EXPECT_LT((p.matrix - truth.matrix).cwiseAbs().maxCoeff(), 1e-3);
    EXPECT_EQ(s.steps(), 3000U);
}

TEST(LargeOffsets, EstimatorsConvergeFromNoStartOnTheBrmmCase) {
    std::mt19937_64 rng(71);
    const ModelSpec spec{ModelKind::DIAG, 0};
    test::SynthConfig cfg;
    cfg.n = 1000;
    const CalibrationParams truth = test::brmmTruth();
    const auto data = test::synthesize(truth, cfg, rng);
    for (auto rep :
         {fitNlls(DataSplit{data, {}, {}}, spec), fitTwoStep(DataSplit{data, {}, {}}, spec),
          fitRls(DataSplit{data, {}, {}}, spec)}) {
        ASSERT_TRUE(rep) << rep.error().message;
        expectWithin3Sigma(*rep, truth, spec);
        auto pf = toPaper(rep->params);
        ASSERT_TRUE(pf);
        EXPECT_NEAR(pf->b_nT(0), 34616.5, 20.0) << rep->method;
    }
}

}  // namespace
}  // namespace magcal::calib
