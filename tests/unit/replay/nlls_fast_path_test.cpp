/// @file nlls_fast_path_test.cpp
/// @brief lib/calib NLLS: the fixed-size accumulation (models without housekeeping terms, what
/// the replay fits on 1M rows) gives the same normal equations and cost as the generic path
/// through `linearise`, for every model kind, both residual forms, with and without Huber
/// weights, and on a zero-magnitude sample; and the fit still recovers the truth.
///
/// Lives here (tests/unit/replay) because tests/unit/calib/CMakeLists.txt is not the replay's
/// to edit; it tests lib/calib only.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

#include "../calib/synthetic.hpp"
#include "calib/nlls.hpp"

namespace magcal::calib {
namespace {

double relDiff(const ParamMat& a, const ParamMat& b) {
    return (a - b).cwiseAbs().maxCoeff() / std::max(b.cwiseAbs().maxCoeff(), 1e-300);
}
double relDiff(const ParamVec& a, const ParamVec& b) {
    return (a - b).cwiseAbs().maxCoeff() / std::max(b.cwiseAbs().maxCoeff(), 1e-300);
}

TEST(NllsFastPath, NormalEquationsEqualTheGenericPath) {
    for (ModelKind kind : {ModelKind::BIAS, ModelKind::DIAG, ModelKind::SYM}) {
        const ModelSpec spec{kind, 0};
        test::SynthConfig cfg;
        cfg.n = 3000;
        cfg.refSigma_nT = 30.0;
        std::mt19937_64 rng(11);
        std::vector<Observation> data = test::synthesize(test::standardTruth(spec), cfg, rng);
        data[6].sensorSigma_nT = 0.0;
        data[6].refSigma_nT = 0.0;  // no weight: skipped by both
        // Evaluate away from the truth too (large residuals, the Huber branch).
        CalibrationParams at = test::standardTruth(spec);
        CalibrationParams off;
        off.offset_nT = Eigen::Vector3d(900.0, -500.0, 100.0);
        if (kind != ModelKind::BIAS) {
            off.matrix(0, 0) = 1.1;
            off.matrix(2, 2) = 0.95;
        }
        if (kind == ModelKind::SYM) {
            off.matrix(0, 1) = off.matrix(1, 0) = 0.02;
        }
        // |B_C| = 0 at `off` for this sample: the zero-Jacobian branch.
        data[5].field_S_nT = {off.offset_nT.x(), off.offset_nT.y(), off.offset_nT.z()};
        for (const CalibrationParams* p : {&at, &off}) {
            for (ResidualForm form : {ResidualForm::MAGNITUDE, ResidualForm::SQUARED}) {
                for (double huber : {0.0, 1.5}) {
                    SCOPED_TRACE(std::string(toString(kind)) + (p == &at ? " truth" : " off") +
                                 (form == ResidualForm::SQUARED ? " squared" : " magnitude") +
                                 " huber " + std::to_string(huber));
                    const NormalEquations fast = normalEquations(data, spec, *p, form, huber);
                    const NormalEquations ref = normalEquations(data, spec, *p, form, huber, true);
                    ASSERT_EQ(fast.a.rows(), paramCount(spec));
                    ASSERT_EQ(ref.a.rows(), paramCount(spec));
                    EXPECT_TRUE(fast.finite && ref.finite);
                    EXPECT_GT(ref.cost, 0.0);
                    EXPECT_LE(std::abs(fast.cost - ref.cost), 1e-13 * ref.cost);
                    EXPECT_LE(relDiff(fast.a, ref.a), 1e-13);
                    EXPECT_LE(relDiff(fast.g, ref.g), 1e-13);
                    EXPECT_TRUE(fast.a.isApprox(fast.a.transpose(), 0.0)) << "symmetric";
                }
            }
        }
    }
}

TEST(NllsFastPath, FitRecoversTheTruthWithinThreeSigma) {
    const ModelSpec spec{ModelKind::SYM, 0};
    test::SynthConfig cfg;
    cfg.n = 5000;
    std::mt19937_64 rng(3);
    const CalibrationParams truth = test::standardTruth(spec);
    const std::vector<Observation> data = test::synthesize(truth, cfg, rng);
    auto rep = fitNlls(DataSplit{data, {}, {}}, spec);
    ASSERT_TRUE(rep.has_value()) << rep.error().message;
    EXPECT_TRUE(rep->converged) << rep->reason;
    EXPECT_LE(rep->iterations, 10);
    const ParamVec t = [&] {
        ParamVec v(9);
        v << truth.matrix(0, 0), truth.matrix(1, 1), truth.matrix(2, 2), truth.matrix(0, 1),
            truth.matrix(0, 2), truth.matrix(1, 2), truth.offset_nT;
        return v;
    }();
    for (int i = 0; i < 9; ++i) {
        EXPECT_LT(std::abs(rep->values(i) - t(i)), 3.0 * rep->sigma(i) + 1e-12)
            << rep->names[static_cast<std::size_t>(i)];
    }
}

/// A source over a vector, in blocks (what the replay does over its rows).
class VectorSource final : public ObservationSource {
public:
    explicit VectorSource(const std::vector<Observation>& v) : m_v(v) {}
    [[nodiscard]] std::size_t size() const noexcept override { return m_v.size(); }
    void fill(std::size_t first, std::span<Observation> out) const noexcept override {
        std::copy_n(m_v.begin() + static_cast<std::ptrdiff_t>(first), out.size(), out.begin());
    }

private:
    const std::vector<Observation>& m_v;
};

void expectSameReport(const FitReport& a, const FitReport& b) {
    EXPECT_EQ(a.iterations, b.iterations);
    EXPECT_EQ(a.converged, b.converged);
    EXPECT_EQ(a.reason, b.reason);
    ASSERT_EQ(a.values.size(), b.values.size());
    for (Eigen::Index i = 0; i < a.values.size(); ++i) {
        EXPECT_NEAR(a.values(i), b.values(i), 1e-12 * std::max(1.0, std::abs(b.values(i))))
            << a.names[static_cast<std::size_t>(i)];
        // The span version's covariance comes from finishReport's generic Fisher matrix, the
        // source version's from the fixed-size one (the same terms, summed in another
        // grouping); inverting a sym model's Fisher matrix (condition ~1e8 in these units)
        // turns that last-bit difference into ~1e-8 relative.
        EXPECT_NEAR(a.sigma(i), b.sigma(i), 1e-6 * b.sigma(i));
    }
    EXPECT_NEAR(a.residualVariance, b.residualVariance, 1e-12 * b.residualVariance);
    for (const auto& [x, y] :
         {std::pair{a.train, b.train}, std::pair{a.val, b.val}, std::pair{a.test, b.test}}) {
        EXPECT_EQ(x.n, y.n);
        EXPECT_NEAR(x.mean_abs_nT, y.mean_abs_nT, 1e-9);
        EXPECT_NEAR(x.rms_nT, y.rms_nT, 1e-9);
        EXPECT_NEAR(x.max_nT, y.max_nT, 1e-9);
    }
    EXPECT_NEAR(a.observability.conditionNumber, b.observability.conditionNumber,
                1e-9 * b.observability.conditionNumber);
    EXPECT_EQ(a.observability.weakParameters, b.observability.weakParameters);
}

TEST(NllsSource, BlockedFitEqualsTheSpanFit) {
    // More samples than one block (2048), so several blocks and a partial last one.
    for (ModelSpec spec : {ModelSpec{ModelKind::DIAG, 0}, ModelSpec{ModelKind::SYM, 0},
                           ModelSpec{ModelKind::DIAG, 1}}) {
        SCOPED_TRACE(std::string(toString(spec.kind)) + " hk " + std::to_string(spec.hkCount));
        test::SynthConfig cfg;
        cfg.n = 7000;
        cfg.refSigma_nT = 20.0;
        cfg.hkCount = spec.hkCount;
        std::mt19937_64 rng(21);
        const std::vector<Observation> all = test::synthesize(test::standardTruth(spec), cfg, rng);
        const std::vector<Observation> train(all.begin(), all.begin() + 5000);
        const std::vector<Observation> val(all.begin() + 5000, all.begin() + 5500);
        const std::vector<Observation> test(all.begin() + 5500, all.end());
        const VectorSource tr(train), va(val), te(test);
        auto a = fitNlls(SourceSplit{&tr, &va, &te}, spec);
        auto b = fitNlls(DataSplit{train, val, test}, spec);
        ASSERT_TRUE(a.has_value()) << a.error().message;
        ASSERT_TRUE(b.has_value()) << b.error().message;
        expectSameReport(*a, *b);
        // A given start, and no val/test.
        const CalibrationParams start = test::standardTruth(spec);
        auto c = fitNlls(SourceSplit{&tr, nullptr, nullptr}, spec, NllsConfig{}, &start);
        auto d = fitNlls(DataSplit{train, {}, {}}, spec, NllsConfig{}, &start);
        ASSERT_TRUE(c && d);
        expectSameReport(*c, *d);
    }
}

TEST(NllsSource, InvalidDataGivesTheSpanVersionsMessage) {
    const ModelSpec spec{ModelKind::DIAG, 0};
    test::SynthConfig cfg;
    cfg.n = 3000;
    std::mt19937_64 rng(5);
    std::vector<Observation> data = test::synthesize(test::standardTruth(spec), cfg, rng);
    const VectorSource src(data);
    auto check = [&](const char* what) {
        auto a = fitNlls(SourceSplit{&src, nullptr, nullptr}, spec);
        auto b = fitNlls(DataSplit{data, {}, {}}, spec);
        ASSERT_FALSE(a.has_value()) << what;
        ASSERT_FALSE(b.has_value()) << what;
        EXPECT_EQ(a.error().message, b.error().message) << what;
        EXPECT_EQ(a.error().code, b.error().code) << what;
    };
    const Observation keep = data[2500];
    data[2500].refMagnitude_nT = -1.0;
    check("negative reference");
    data[2500] = keep;
    data[2600] = data[2599];
    check("duplicate");
    data.resize(4);
    check("too few");
    // Out of time order but no duplicate: valid (the slow path), same fit.
    data = test::synthesize(test::standardTruth(spec), cfg, rng);
    std::swap(data[10], data[2900]);
    auto a = fitNlls(SourceSplit{&src, nullptr, nullptr}, spec);
    auto b = fitNlls(DataSplit{data, {}, {}}, spec);
    ASSERT_TRUE(a && b);
    expectSameReport(*a, *b);
    // The Fisher matrix from the source equals the span's normal matrix.
    const NormalEquations ns = normalEquations(src, spec, a->params, ResidualForm::MAGNITUDE);
    const NormalEquations nv = normalEquations(data, spec, a->params, ResidualForm::MAGNITUDE);
    EXPECT_EQ(ns.a, nv.a);
    EXPECT_EQ(ns.cost, nv.cost);
}

TEST(NllsSource, ReportFromTheLastLmPassEqualsAFreshReportPass) {
    // fitNlls over a source takes the report's Fisher matrix, chi^2 and training figures from
    // the LM's last pass (no extra pass); they must be, bit for bit, what a separate pass at
    // the fitted parameters gives (normalEquations with stats is that pass).
    for (ModelSpec spec : {ModelSpec{ModelKind::BIAS, 0}, ModelSpec{ModelKind::SYM, 0}}) {
        SCOPED_TRACE(toString(spec.kind));
        test::SynthConfig cfg;
        cfg.n = 6000;
        cfg.refSigma_nT = 20.0;
        std::mt19937_64 rng(33);
        const std::vector<Observation> train =
            test::synthesize(test::standardTruth(spec), cfg, rng);
        const VectorSource tr(train);
        auto rep = fitNlls(SourceSplit{&tr, nullptr, nullptr}, spec);
        ASSERT_TRUE(rep.has_value()) << rep.error().message;
        ResidualStats st;
        const NormalEquations ne =
            normalEquations(tr, spec, rep->params, ResidualForm::MAGNITUDE, 0.0, &st);
        EXPECT_EQ(rep->train.n, st.n);
        EXPECT_EQ(rep->train.mean_nT, st.mean_nT);
        EXPECT_EQ(rep->train.mean_abs_nT, st.mean_abs_nT);
        EXPECT_EQ(rep->train.rms_nT, st.rms_nT);
        EXPECT_EQ(rep->train.max_nT, st.max_nT);
        // covariance = F^-1 * chi^2/(n-p): the inverse of the fresh pass's Fisher matrix,
        // scaled by the report's own residual variance, is the report's covariance (to the
        // ~1e-8 that a different inversion of a sym Fisher matrix, condition ~1e8, gives).
        const Eigen::MatrixXd fInv = Eigen::MatrixXd(ne.a).inverse() * rep->residualVariance;
        EXPECT_NEAR((fInv - rep->covariance).norm(), 0.0, 1e-6 * rep->covariance.norm());
        // With a Huber weight the LM's normal matrix is not the Fisher matrix: the report
        // then makes its own pass, and its training figures are still residualStats'.
        NllsConfig huber;
        huber.huberK = 1.5;
        auto rh = fitNlls(SourceSplit{&tr, nullptr, nullptr}, spec, huber);
        ASSERT_TRUE(rh.has_value()) << rh.error().message;
        ResidualStats sh;
        const NormalEquations nh =
            normalEquations(tr, spec, rh->params, ResidualForm::MAGNITUDE, 0.0, &sh);
        EXPECT_EQ(rh->train.rms_nT, sh.rms_nT);
        EXPECT_EQ(rh->train.max_nT, sh.max_nT);
        const Eigen::MatrixXd hInv = Eigen::MatrixXd(nh.a).inverse() * rh->residualVariance;
        EXPECT_NEAR((hInv - rh->covariance).norm(), 0.0, 1e-6 * rh->covariance.norm());
    }
}

}  // namespace
}  // namespace magcal::calib
