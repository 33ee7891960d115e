// Uncertainty on every estimator's result: σ, condition number, weakest direction, statistics
// and steps for sgd and sgd-pre; undetermined directions flagged, not printed as numbers; the
// correlation time; the covariance of one calibrated vector (J Σθ Jᵀ + M Σ_s Mᵀ).
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "calib/calib.hpp"
#include "synthetic.hpp"

namespace magcal::calib {
namespace {

TEST(SgdSigma, EverySgdResultCarriesSigmaConditionWeakestDirectionStatisticsAndSteps) {
    const ModelSpec spec{ModelKind::DIAG, 0};
    std::mt19937_64 rng(21);
    test::SynthConfig cfg;
    cfg.n = 3000;
    const std::vector<Observation> data = test::synthesize(test::standardTruth(spec), cfg, rng);
    const DataSplit split{std::span(data).first(2000), std::span(data).subspan(2000, 500),
                          std::span(data).subspan(2500)};
    auto nlls = fitNlls(split, spec);
    ASSERT_TRUE(nlls) << nlls.error().message;
    for (const SgdConfig& c : {sgdPresetPre(), sgdPresetB25S0()}) {
        std::mt19937_64 r2(5);
        auto rep = fitSgd(split, spec, c, r2);
        ASSERT_TRUE(rep) << rep.error().message;
        const std::string what = c.name;
        ASSERT_EQ(rep->sigma.size(), paramCount(spec)) << what;
        EXPECT_TRUE(rep->sigma.allFinite()) << what;
        EXPECT_GT(rep->sigma.minCoeff(), 0.0) << what;
        EXPECT_TRUE(std::isfinite(rep->observability.conditionNumber)) << what;
        EXPECT_GT(rep->observability.conditionNumber, 1.0) << what;
        ASSERT_EQ(rep->observability.weakestDirection.size(), 6u) << what;
        double norm = 0.0;
        for (double v : rep->observability.weakestDirection) {
            norm += v * v;
        }
        EXPECT_NEAR(norm, 1.0, 1e-9) << what << ": the weakest direction is a unit vector";
        EXPECT_GT(rep->observability.weakestSigma_nT, 0.0) << what;
        EXPECT_EQ(rep->train.n, 2000u) << what;
        EXPECT_EQ(rep->val.n, 500u) << what;
        EXPECT_EQ(rep->test.n, 500u) << what;
        EXPECT_EQ(rep->iterations, static_cast<int>(c.epochs)) << what;
        // Steps: ceil(2000 / batch) per epoch.
        const std::uint64_t perEpoch = (2000 + c.stream.batchSize - 1) / c.stream.batchSize;
        EXPECT_EQ(rep->steps, perEpoch * c.epochs) << what;
        EXPECT_FALSE(rep->anyUndetermined()) << what;
    }
    // sgd-pre reaches the NLLS optimum closely, so its σ (the Fisher at its final point) is the
    // batch fit's to a few per cent.
    std::mt19937_64 r3(5);
    auto pre = fitSgd(split, spec, sgdPresetPre(), r3);
    ASSERT_TRUE(pre);
    for (int i = 0; i < 6; ++i) {
        EXPECT_NEAR(pre->sigma(i) / nlls->sigma(i), 1.0, 0.05) << nlls->names[i];
    }
    EXPECT_EQ(nlls->steps, static_cast<std::uint64_t>(nlls->iterations));
}

TEST(SgdSigma, ReportAtAStreamsSetGivesTheBatchFigures) {
    // The daemon's SgdStream keeps no data: reportAt() judges its set on a window.
    const ModelSpec spec{ModelKind::DIAG, 0};
    std::mt19937_64 rng(22);
    test::SynthConfig cfg;
    cfg.n = 2000;
    const std::vector<Observation> data = test::synthesize(test::standardTruth(spec), cfg, rng);
    SgdStreamConfig sc = sgdPresetPre().stream;
    SgdStream stream(spec, sc);
    for (int epoch = 0; epoch < 30; ++epoch) {
        for (const Observation& o : data) {
            stream.update(o);
        }
    }
    const DataSplit split{data, {}, {}};
    const FitReport white =
        reportAt(split, spec, stream.params(), "sgd-pre", 30, stream.steps(), SigmaMode::WHITE);
    FitReport ref;
    finishReport(split, spec, stream.params(), ref);
    EXPECT_EQ(white.method, "sgd-pre");
    EXPECT_EQ(white.steps, stream.steps());
    EXPECT_EQ(white.sigma, ref.sigma);
    EXPECT_EQ(white.sigmaInflation, 1.0);
    EXPECT_EQ(white.train.n, 2000u);
    // White synthetic residuals: τ is about 1, so the correlated figure is close to the white.
    const FitReport corr = reportAt(split, spec, stream.params(), "sgd-pre", 30, stream.steps());
    EXPECT_GE(corr.sigmaInflation, 1.0);
    EXPECT_LT(corr.sigmaInflation, 1.2);
    EXPECT_NEAR(corr.sigma(0) / white.sigma(0), corr.sigmaInflation, 1e-12);
}

TEST(CorrelationTime, AnAr1ResidualHasItsIntegratedTime) {
    // Residuals r_k = AR(1) with φ = 0.9: τ = 1 + 2Σφ^k over the lags with φ^k ≥ 0.05 (28) = 18.1.
    std::mt19937_64 rng(23);
    std::normal_distribution<double> n01(0.0, 1.0);
    std::vector<Observation> rows(40000);
    double x = 0.0;
    for (std::size_t i = 0; i < rows.size(); ++i) {
        x = 0.9 * x + std::sqrt(1.0 - 0.81) * n01(rng);
        rows[i].field_S_nT = {40000.0 + 100.0 * x, 0.0, 0.0};
        rows[i].refMagnitude_nT = 40000.0;
        rows[i].sensorSigma_nT = 15.0;
        rows[i].t_unix_s = static_cast<double>(i);
    }
    const double tau = correlationTime(rows, CalibrationParams{});
    EXPECT_NEAR(tau, 18.1, 1.5);
    // White residuals: about 1.
    for (auto& o : rows) {
        o.field_S_nT[0] = 40000.0 + 100.0 * n01(rng);
    }
    EXPECT_LT(correlationTime(rows, CalibrationParams{}), 1.1);
    EXPECT_EQ(correlationTime(std::span(rows).first(10), CalibrationParams{}), 1.0);
}

/// Data whose field direction stays near the x–y plane: z barely excited.
std::vector<Observation> weakZ(const CalibrationParams& truth, std::size_t n, std::uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> n01(0.0, 1.0);
    const Eigen::Matrix3d minv = truth.matrix.inverse();
    std::vector<Observation> rows;
    for (std::size_t i = 0; i < n; ++i) {
        const Eigen::Vector3d d = Eigen::Vector3d(n01(rng), n01(rng), 1e-3 * n01(rng)).normalized();
        const Eigen::Vector3d b = (24000.0 + 12000.0 * std::abs(n01(rng))) * d;
        const Eigen::Vector3d raw = minv * b + truth.offset_nT;
        Observation o;
        for (int a = 0; a < 3; ++a) {
            o.field_S_nT[static_cast<std::size_t>(a)] = raw(a) + 15.0 * n01(rng);
        }
        o.refMagnitude_nT = b.norm();
        o.sensorSigma_nT = 15.0;
        o.t_unix_s = 1.7e9 + static_cast<double>(i);
        rows.push_back(o);
    }
    return rows;
}

TEST(Undetermined, AWeaklyExcitedAxisIsFlaggedByEveryEstimator) {
    const ModelSpec spec{ModelKind::DIAG, 0};
    const CalibrationParams truth = test::standardTruth(spec);
    const std::vector<Observation> data = weakZ(truth, 3000, 24);
    const DataSplit split{data, {}, {}};
    std::mt19937_64 rng(1);
    std::vector<std::pair<std::string, Result<FitReport>>> fits;
    fits.emplace_back("nlls", fitNlls(split, spec));
    fits.emplace_back("twostep", fitTwoStep(split, spec));
    fits.emplace_back("rls", fitRls(split, spec));
    fits.emplace_back("sgd-pre", fitSgd(split, spec, sgdPresetPre(), rng));
    for (auto& [name, rep] : fits) {
        ASSERT_TRUE(rep) << name << ": " << rep.error().message;
        // M33: the gain of the axis that never sees the field. Its σ is a meaningless number
        // (the real case printed 1.10515 ± 448708527.7); the report says undetermined.
        EXPECT_TRUE(rep->isUndetermined(2)) << name << " σ(M33) = " << rep->sigma(2);
        ASSERT_EQ(rep->observability.undeterminedParameters.size(), 1u) << name;
        EXPECT_EQ(rep->observability.undeterminedParameters[0], "M33") << name;
        ASSERT_FALSE(rep->observability.undeterminedDirections.empty()) << name;
        EXPECT_NE(rep->observability.undeterminedDirections[0].description.find("M33"),
                  std::string::npos)
            << name;
        for (int i : {0, 1, 3, 4}) {
            EXPECT_FALSE(rep->isUndetermined(static_cast<std::size_t>(i)))
                << name << " " << rep->names[static_cast<std::size_t>(i)];
        }
        // The weakest direction is that gain.
        EXPECT_GT(std::abs(rep->observability.weakestDirection[2]), 0.99) << name;
        EXPECT_GT(rep->observability.conditionNumber, 1e8) << name;
    }
    // The same estimator on well-excited data flags nothing.
    std::mt19937_64 r2(25);
    test::SynthConfig cfg;
    cfg.n = 3000;
    const std::vector<Observation> good = test::synthesize(truth, cfg, r2);
    auto ok = fitTwoStep(DataSplit{good, {}, {}}, spec);
    ASSERT_TRUE(ok);
    EXPECT_FALSE(ok->anyUndetermined());
    EXPECT_EQ(ok->observability.undetermined.size(), 6u);
}

TEST(Undetermined, ARankDeficientFisherFlagsTheNullDirection) {
    // An hk channel that is always 0 carries no information at all: a null direction.
    const ModelSpec spec{ModelKind::BIAS, 1};
    std::mt19937_64 rng(26);
    test::SynthConfig cfg;
    cfg.n = 1000;
    cfg.hkCount = 1;
    std::vector<Observation> data = test::synthesize(test::standardTruth(ModelSpec{}), cfg, rng);
    for (Observation& o : data) {
        o.hk[0] = 0.0;
    }
    auto rep = fitNlls(DataSplit{data, {}, {}}, spec);
    ASSERT_TRUE(rep) << rep.error().message;
    EXPECT_FALSE(std::isfinite(rep->observability.conditionNumber) &&
                 rep->observability.conditionNumber < UNDETERMINED_CONDITION);
    for (std::size_t i = 0; i < 3; ++i) {
        EXPECT_FALSE(rep->isUndetermined(i)) << rep->names[i];
        EXPECT_TRUE(rep->isUndetermined(3 + i)) << rep->names[3 + i];
    }
}

TEST(CalibratedCovariance, JacobianMatchesFiniteDifferences) {
    for (const ModelSpec spec : {ModelSpec{ModelKind::BIAS, 0}, ModelSpec{ModelKind::DIAG, 0},
                                 ModelSpec{ModelKind::SYM, 2}}) {
        CalibrationParams p = test::standardTruth(spec);
        std::mt19937_64 rng(27);
        test::SynthConfig cfg;
        cfg.n = 5;
        cfg.hkCount = spec.hkCount;
        const std::vector<Observation> data = test::synthesize(p, cfg, rng);
        const ParamVec theta = pack(p, spec);
        for (const Observation& o : data) {
            const auto j = calibratedJacobian(spec, p, o);
            ASSERT_EQ(j.cols(), paramCount(spec));
            for (int k = 0; k < paramCount(spec); ++k) {
                const double h =
                    k < paramCount(spec) - 3 * spec.hkCount - 3 && spec.kind != ModelKind::BIAS
                        ? 1e-6
                        : 1e-3;
                ParamVec tp = theta, tm = theta;
                tp(k) += h;
                tm(k) -= h;
                CalibrationParams pp = p, pm = p;
                unpack(tp, spec, pp);
                unpack(tm, spec, pm);
                const Eigen::Vector3d fd = (apply(pp, o) - apply(pm, o)) / (2.0 * h);
                EXPECT_LT((fd - j.col(k)).norm(), 1e-5 * std::max(1.0, fd.norm()))
                    << toString(spec.kind) << " column " << k;
            }
        }
    }
}

TEST(CalibratedCovariance, MatchesAMonteCarloOfParametersAndSensorNoise) {
    // Draw θ ~ N(θ̂, Σθ) and raw noise ~ N(0, σ_s² I); the sample covariance of B_C must be
    // J Σθ Jᵀ + M σ_s² Mᵀ. Σθ is a real fit's covariance, scaled up so both terms matter.
    const ModelSpec spec{ModelKind::SYM, 0};
    const CalibrationParams truth = test::standardTruth(spec);
    std::mt19937_64 rng(28);
    test::SynthConfig cfg;
    cfg.n = 300;
    const std::vector<Observation> data = test::synthesize(truth, cfg, rng);
    auto fit = fitNlls(DataSplit{data, {}, {}}, spec);
    ASSERT_TRUE(fit);
    const Eigen::MatrixXd cov = fit->covariance * 40.0;
    Observation o = data[7];
    const Eigen::Matrix3d predicted = calibratedCovariance(spec, fit->params, cov, o);
    const Eigen::Matrix3d sensorOnly =
        calibratedCovariance(spec, fit->params, Eigen::MatrixXd(), o);
    const Eigen::LLT<Eigen::MatrixXd> llt(cov);
    ASSERT_EQ(llt.info(), Eigen::Success);
    const Eigen::MatrixXd l = llt.matrixL();
    std::normal_distribution<double> n01(0.0, 1.0);
    const ParamVec theta = fit->values;
    constexpr int DRAWS = 40000;
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    Eigen::Matrix3d second = Eigen::Matrix3d::Zero();
    for (int d = 0; d < DRAWS; ++d) {
        Eigen::VectorXd z(theta.size());
        for (Eigen::Index i = 0; i < z.size(); ++i) {
            z(i) = n01(rng);
        }
        CalibrationParams p = fit->params;
        unpack(ParamVec(theta + l * z), spec, p);
        Observation noisy = o;
        for (double& v : noisy.field_S_nT) {
            v += o.sensorSigma_nT * n01(rng);
        }
        const Eigen::Vector3d b = apply(p, noisy);
        mean += b;
        second += b * b.transpose();
    }
    mean /= DRAWS;
    const Eigen::Matrix3d empirical = second / DRAWS - mean * mean.transpose();
    const double rel = (empirical - predicted).norm() / predicted.norm();
    std::printf(
        "B_C covariance: predicted trace %.1f nT², Monte-Carlo %.1f nT², sensor only "
        "%.1f nT², relative difference %.3f\n",
        predicted.trace(), empirical.trace(), sensorOnly.trace(), rel);
    EXPECT_LT(rel, 0.05);
    // Both terms matter here (otherwise the test would not check the propagation).
    EXPECT_GT(predicted.trace(), 1.5 * sensorOnly.trace());
    // Positive definite.
    EXPECT_GT(Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(predicted).eigenvalues().minCoeff(),
              0.0);
}

}  // namespace
}  // namespace magcal::calib
