// Efficiency: over 50 Monte-Carlo runs, the RMS parameter error of nlls, twostep and rls is at
// most 1.3× the Cramér–Rao bound, per parameter.
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "calib/calib.hpp"
#include "synthetic.hpp"

namespace magcal::calib {
namespace {

constexpr int RUNS = 50;

struct McCase {
    ModelKind kind;
    const char* method;
};

class MonteCarlo : public ::testing::TestWithParam<McCase> {};

TEST_P(MonteCarlo, RmsErrorWithinOnePointThreeOfCramerRao) {
    const McCase c = GetParam();
    const ModelSpec spec{c.kind, 0};
    const CalibrationParams truth = test::standardTruth(spec);
    test::SynthConfig cfg;
    cfg.n = 600;
    const int p = paramCount(spec);
    Eigen::VectorXd sumSq = Eigen::VectorXd::Zero(p);
    Eigen::VectorXd crlbSum = Eigen::VectorXd::Zero(p);
    const ParamVec t = pack(truth, spec);
    std::mt19937_64 rng(4242);
    for (int run = 0; run < RUNS; ++run) {
        const std::vector<Observation> data = test::synthesize(truth, cfg, rng);
        const DataSplit split{data, {}, {}};
        Result<FitReport> rep = std::string(c.method) == "nlls"      ? fitNlls(split, spec)
                                : std::string(c.method) == "twostep" ? fitTwoStep(split, spec)
                                                                     : fitRls(split, spec);
        ASSERT_TRUE(rep) << rep.error().message;
        auto crlb = cramerRaoBound(data, spec, truth, cfg.sensorSigma_nT, cfg.refSigma_nT);
        ASSERT_TRUE(crlb) << crlb.error().message;
        for (int i = 0; i < p; ++i) {
            const double e = rep->values(i) - t(i);
            sumSq(i) += e * e;
            crlbSum(i) += (*crlb)(i, i);
        }
    }
    const std::vector<std::string> names = paramNames(spec);
    for (int i = 0; i < p; ++i) {
        const double ratio = std::sqrt(sumSq(i) / crlbSum(i));
        RecordProperty(names[static_cast<std::size_t>(i)], std::to_string(ratio));
        EXPECT_LE(ratio, 1.3) << c.method << " " << toString(c.kind) << " "
                              << names[static_cast<std::size_t>(i)] << " RMS/CRLB " << ratio;
        // An estimator that beats the bound by far is suspicious (a wrong bound or test).
        EXPECT_GE(ratio, 0.7) << names[static_cast<std::size_t>(i)];
    }
}

INSTANTIATE_TEST_SUITE_P(
    Efficient, MonteCarlo,
    ::testing::Values(McCase{ModelKind::BIAS, "nlls"}, McCase{ModelKind::DIAG, "nlls"},
                      McCase{ModelKind::SYM, "nlls"}, McCase{ModelKind::BIAS, "twostep"},
                      McCase{ModelKind::DIAG, "twostep"}, McCase{ModelKind::SYM, "twostep"},
                      McCase{ModelKind::BIAS, "rls"}, McCase{ModelKind::DIAG, "rls"},
                      McCase{ModelKind::SYM, "rls"}),
    [](const ::testing::TestParamInfo<McCase>& pinfo) {
        return std::string(pinfo.param.method) + "_" + toString(pinfo.param.kind);
    });

}  // namespace
}  // namespace magcal::calib
