// Degenerate geometry and bad input: no divergence, no NaN, clear errors, never a crash.
#include <cmath>
#include <functional>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "calib/calib.hpp"
#include "synthetic.hpp"

namespace magcal::calib {
namespace {

using Fitter = std::function<Result<FitReport>(const DataSplit&, ModelSpec)>;

std::vector<std::pair<std::string, Fitter>> allFitters() {
    return {
        {"nlls", [](const DataSplit& s, ModelSpec m) { return fitNlls(s, m); }},
        {"twostep", [](const DataSplit& s, ModelSpec m) { return fitTwoStep(s, m); }},
        {"rls", [](const DataSplit& s, ModelSpec m) { return fitRls(s, m); }},
        {"sgd-pre",
         [](const DataSplit& s, ModelSpec m) {
             std::mt19937_64 rng(1);
             return fitSgd(s, m, sgdPresetPre(), rng);
         }},
        {"sgd-b25s0",
         [](const DataSplit& s, ModelSpec m) {
             std::mt19937_64 rng(1);
             return fitSgd(s, m, sgdPresetB25S0(), rng);
         }},
    };
}

bool hasName(const std::vector<std::string>& v, const std::string& n) {
    return std::find(v.begin(), v.end(), n) != v.end();
}

TEST(Degenerate, NearlyConstantDirectionGivesFiniteResultsAndFlagsWeakParameters) {
    for (ModelKind kind : {ModelKind::BIAS, ModelKind::DIAG, ModelKind::SYM}) {
        const ModelSpec spec{kind, 0};
        std::mt19937_64 rng(77);
        test::SynthConfig cfg;
        cfg.n = 2000;
        cfg.degenerateSpread = 0.01;  // field within ~0.6° of the x axis
        const CalibrationParams truth = test::standardTruth(spec);
        const std::vector<Observation> data = test::synthesize(truth, cfg, rng);
        const DataSplit split{std::span(data).subspan(0, 1500), std::span(data).subspan(1500), {}};
        for (const auto& [name, fit] : allFitters()) {
            auto rep = fit(split, spec);
            ASSERT_TRUE(rep) << name << ": " << rep.error().message;
            const std::string what = name + " " + toString(kind);
            EXPECT_TRUE(rep->values.allFinite()) << what;
            EXPECT_TRUE(rep->covariance.allFinite()) << what;
            EXPECT_TRUE(rep->sigma.allFinite()) << what;
            EXPECT_TRUE(std::isfinite(rep->train.rms_nT)) << what;
            // No divergence: the efficient estimators explain held-out data about as well as
            // truth; the paper's slow preset at least improves on its start.
            if (name == "sgd-b25s0") {
                EXPECT_LT(rep->val.rms_nT, residualStats(split.val, CalibrationParams{}).rms_nT)
                    << what;
            } else {
                EXPECT_LT(rep->val.rms_nT, 5.0 * cfg.sensorSigma_nT + 20.0) << what;
            }
            const auto& weak = rep->observability.weakParameters;
            EXPECT_FALSE(rep->observability.weak.empty()) << what;
            EXPECT_GT(rep->observability.conditionNumber, 1e4) << what;
            if (kind == ModelKind::BIAS) {
                EXPECT_TRUE(hasName(weak, "o_y") && hasName(weak, "o_z")) << what;
                EXPECT_FALSE(hasName(weak, "o_x")) << what;
            } else {
                EXPECT_TRUE(hasName(weak, "M22") && hasName(weak, "M33")) << what;
                EXPECT_FALSE(hasName(weak, "M11")) << what;
            }
        }
    }
}

TEST(Degenerate, WellSpreadDataHasNoWeakDirections) {
    std::mt19937_64 rng(5);
    const ModelSpec spec{ModelKind::SYM, 0};
    test::SynthConfig cfg;
    const std::vector<Observation> data = test::synthesize(test::standardTruth(spec), cfg, rng);
    auto rep = fitNlls(DataSplit{data, {}, {}}, spec);
    ASSERT_TRUE(rep);
    EXPECT_TRUE(rep->observability.weak.empty());
    EXPECT_LT(rep->observability.conditionNumber, 100.0);
}

std::vector<Observation> goodData(std::size_t n = 200) {
    std::mt19937_64 rng(3);
    test::SynthConfig cfg;
    cfg.n = n;
    return test::synthesize(test::standardTruth(ModelSpec{ModelKind::SYM, 0}), cfg, rng);
}

void expectError(const std::vector<Observation>& data, const std::string& needle,
                 const char* what) {
    for (const auto& [name, fit] : allFitters()) {
        for (ModelKind kind : {ModelKind::BIAS, ModelKind::DIAG, ModelKind::SYM}) {
            auto rep = fit(DataSplit{data, {}, {}}, ModelSpec{kind, 0});
            ASSERT_FALSE(rep) << name << " accepted " << what;
            EXPECT_NE(rep.error().message.find(needle), std::string::npos)
                << name << " " << what << ": message '" << rep.error().message << "'";
        }
    }
}

TEST(BadInput, NanFieldIsAClearError) {
    auto d = goodData();
    d[17].field_S_nT[1] = std::numeric_limits<double>::quiet_NaN();
    expectError(d, "observation 17: field_S_nT[1] is not finite", "NaN field");
}

TEST(BadInput, InfiniteReferenceIsAClearError) {
    auto d = goodData();
    d[3].refMagnitude_nT = std::numeric_limits<double>::infinity();
    expectError(d, "observation 3: refMagnitude_nT", "inf reference");
}

TEST(BadInput, ZeroReferenceIsAClearError) {
    auto d = goodData();
    d[5].refMagnitude_nT = 0.0;
    expectError(d, "observation 5: refMagnitude_nT = 0", "zero reference");
}

TEST(BadInput, EmptySetIsAClearError) {
    expectError({}, "train set is empty", "empty set");
}

TEST(BadInput, SingleSampleIsAClearError) {
    auto d = goodData();
    d.resize(1);
    expectError(d, "has 1 samples", "single sample");
}

TEST(BadInput, DuplicateSamplesAreAClearError) {
    auto d = goodData();
    d[40] = d[12];
    expectError(d, "observation 40 duplicates observation 12", "duplicates");
}

TEST(BadInput, AllSamplesIdenticalIsAClearError) {
    std::vector<Observation> d(50, goodData()[0]);
    expectError(d, "duplicates", "identical samples");
}

TEST(BadInput, ZeroSigmasAreAClearError) {
    auto d = goodData();
    d[9].sensorSigma_nT = 0.0;
    d[9].refSigma_nT = 0.0;
    expectError(d, "observation 9: refSigma_nT and sensorSigma_nT are both 0", "zero sigmas");
}

TEST(BadInput, HousekeepingModelsNeedChannelsAndUnsupportedEstimatorsSaySo) {
    auto d = goodData();
    auto nl = fitNlls(DataSplit{d, {}, {}}, ModelSpec{ModelKind::DIAG, 1});
    ASSERT_FALSE(nl);
    EXPECT_NE(nl.error().message.find("housekeeping"), std::string::npos);
    auto ts = fitTwoStep(DataSplit{d, {}, {}}, ModelSpec{ModelKind::DIAG, 1});
    ASSERT_FALSE(ts);
    EXPECT_EQ(ts.error().code, ErrorCode::UNSUPPORTED);
    // rls estimates hk terms (RlsHk::ESTIMATE): like nlls it needs the channels in the data.
    auto rl = fitRls(DataSplit{d, {}, {}}, ModelSpec{ModelKind::DIAG, 1});
    ASSERT_FALSE(rl);
    EXPECT_NE(rl.error().message.find("housekeeping"), std::string::npos);
}

TEST(BadInput, StreamingEstimatorsIgnoreBadSamplesWithACode) {
    auto d = goodData(400);
    RlsEstimator rls(ModelSpec{ModelKind::SYM, 0});
    SgdStream sgd(ModelSpec{ModelKind::SYM, 0}, SgdStreamConfig{});
    Observation bad = d[0];
    bad.field_S_nT[0] = std::numeric_limits<double>::infinity();
    EXPECT_EQ(rls.update(bad), UpdateCode::NON_FINITE);
    EXPECT_EQ(sgd.update(bad), UpdateCode::NON_FINITE);
    Observation zeroRef = d[0];
    zeroRef.refMagnitude_nT = 0.0;
    EXPECT_EQ(rls.update(zeroRef), UpdateCode::BAD_REFERENCE);
    EXPECT_EQ(sgd.update(zeroRef), UpdateCode::BAD_REFERENCE);
    Observation zeroField = d[0];
    zeroField.field_S_nT = {0.0, 0.0, 0.0};
    EXPECT_EQ(sgd.update(zeroField), UpdateCode::DEGENERATE);
    CalibrationParams p;
    EXPECT_FALSE(rls.estimate(p)) << "no estimate before enough samples";
    EXPECT_EQ(rls.count(), 0U);
    EXPECT_TRUE(rls.covariance().size() == 0);
    for (const Observation& o : d) {
        rls.update(o);
        sgd.update(o);
    }
    ASSERT_TRUE(rls.estimate(p));
    EXPECT_TRUE(p.matrix.allFinite() && p.offset_nT.allFinite());
    EXPECT_TRUE(sgd.params().offset_nT.allFinite());
    // A stream of identical samples: no NaN in the estimate or its covariance.
    RlsEstimator same(ModelSpec{ModelKind::SYM, 0});
    for (int i = 0; i < 100; ++i) {
        same.update(d[1]);
    }
    CalibrationParams q;
    if (same.estimate(q)) {
        EXPECT_TRUE(q.matrix.allFinite() && q.offset_nT.allFinite());
        EXPECT_TRUE(same.covariance().allFinite());
    }
}

TEST(BadInput, CramerRaoBoundRejectsBadSigmasAndData) {
    auto d = goodData();
    const ModelSpec spec{ModelKind::DIAG, 0};
    EXPECT_FALSE(cramerRaoBound(d, spec, CalibrationParams{}, 0.0, 0.0));
    EXPECT_FALSE(cramerRaoBound(d, spec, CalibrationParams{}, -1.0, 0.0));
    EXPECT_FALSE(cramerRaoBound({}, spec, CalibrationParams{}, 15.0, 0.0));
    EXPECT_TRUE(cramerRaoBound(d, spec, CalibrationParams{}, 15.0, 0.0));
}

}  // namespace
}  // namespace magcal::calib
