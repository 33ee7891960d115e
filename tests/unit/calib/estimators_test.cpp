// Synthetic truth: every estimator × model lands within 3σ (its own covariance) of the truth,
// and the efficient estimators' held-out residual is at the noise floor.
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "calib/calib.hpp"
#include "synthetic.hpp"

namespace magcal::calib {
namespace {

using test::SynthConfig;

struct Case {
    ModelKind kind;
    const char* method;
};

Result<FitReport> runMethod(const std::string& m, const DataSplit& split, ModelSpec spec,
                            std::mt19937_64& rng) {
    if (m == "nlls") {
        return fitNlls(split, spec);
    }
    if (m == "twostep") {
        return fitTwoStep(split, spec);
    }
    if (m == "rls") {
        return fitRls(split, spec);
    }
    if (m == "sgd-pre") {
        return fitSgd(split, spec, sgdPresetPre(), rng);
    }
    return fail(ErrorCode::INVALID_ARGUMENT, "unknown method " + m);
}

class WithinThreeSigma : public ::testing::TestWithParam<Case> {};

TEST_P(WithinThreeSigma, EstimateIsWithinThreeSigmaOfTruth) {
    const Case c = GetParam();
    const ModelSpec spec{c.kind, 0};
    std::mt19937_64 rng(20261214);
    const CalibrationParams truth = test::standardTruth(spec);
    SynthConfig cfg;
    cfg.n = 3000;
    const std::vector<Observation> data = test::synthesize(truth, cfg, rng);
    const DataSplit split{std::span(data).subspan(0, 2000), std::span(data).subspan(2000, 500),
                          std::span(data).subspan(2500)};
    auto rep = runMethod(c.method, split, spec, rng);
    ASSERT_TRUE(rep) << rep.error().message;
    EXPECT_TRUE(rep->converged) << rep->reason;
    const ParamVec t = pack(truth, spec);
    for (int i = 0; i < paramCount(spec); ++i) {
        const double err = rep->values(i) - t(i);
        EXPECT_LT(std::abs(err), 3.0 * rep->sigma(i))
            << c.method << " " << toString(c.kind) << " " << rep->names[static_cast<size_t>(i)]
            << ": estimate " << rep->values(i) << " truth " << t(i) << " sigma " << rep->sigma(i);
        EXPECT_GT(rep->sigma(i), 0.0);
    }
    // Held-out residual within 5% of the noise floor (σ_s·|Mᵀŷ| RMS over the test set).
    double floor2 = 0.0;
    Linearisation lin;
    for (const Observation& o : split.test) {
        linearise(spec, truth, o, lin);
        floor2 += lin.variance_nT2;
    }
    const double floor = std::sqrt(floor2 / static_cast<double>(split.test.size()));
    EXPECT_LT(rep->test.rms_nT, 1.05 * floor) << c.method << " floor " << floor;
    EXPECT_NEAR(rep->residualVariance, 1.0, 0.15);
}

INSTANTIATE_TEST_SUITE_P(
    AllModels, WithinThreeSigma,
    ::testing::Values(Case{ModelKind::BIAS, "nlls"}, Case{ModelKind::DIAG, "nlls"},
                      Case{ModelKind::SYM, "nlls"}, Case{ModelKind::BIAS, "twostep"},
                      Case{ModelKind::DIAG, "twostep"}, Case{ModelKind::SYM, "twostep"},
                      Case{ModelKind::BIAS, "rls"}, Case{ModelKind::DIAG, "rls"},
                      Case{ModelKind::SYM, "rls"}, Case{ModelKind::BIAS, "sgd-pre"},
                      Case{ModelKind::DIAG, "sgd-pre"}, Case{ModelKind::SYM, "sgd-pre"}),
    [](const ::testing::TestParamInfo<Case>& pinfo) {
        std::string n = std::string(pinfo.param.method) + "_" + toString(pinfo.param.kind);
        for (char& ch : n) {
            if (ch == '-') {
                ch = '_';
            }
        }
        return n;
    });

}  // namespace
}  // namespace magcal::calib
