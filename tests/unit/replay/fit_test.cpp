// Unit tests of the replay's fit unit (tools/replay/fit.*): the autocorrelation time against
// a one-lag-at-a-time reference, the fitted-set residual screen, and the fits of --methods
// (truth recovered, independent of the thread count), on hand-made rows.
#include <gtest/gtest.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "replay/fit.hpp"
#include "replay/rows.hpp"
#include "synthetic_rows.hpp"

namespace {

using namespace magcal;

/// Rows whose residual with the identity set is an AR(1) series with coefficient `phi`.
replay::ReplayResult ar1Rows(std::size_t n, double phi, std::uint64_t seed) {
    replay::ReplayResult res;
    res.data.resize(n);
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> g(0.0, 10.0);
    double x = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
        x = phi * x + g(rng);
        res.data[i].t_unix_s = static_cast<double>(i);
        res.data[i].ref_nT = 50000.0;
        res.data[i].mag_nT = {50000.0 + x, 0.0, 0.0};
        res.trainValRows.push_back(i);
    }
    res.trainCount = n;
    return res;
}

/// τ with one lag at a time, each c_k summed in increasing i (what correlationTime's blocked
/// sums must equal bit for bit).
double referenceTau(const replay::ReplayResult& res, const calib::CalibrationParams& p) {
    const std::size_t n = res.trainCount;
    std::vector<double> r(n);
    double mean = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
        r[i] = replay::residualOf(res, res.trainValRows[i], p);
        mean += r[i];
    }
    mean /= static_cast<double>(n);
    double var = 0.0;
    for (double& v : r) {
        v -= mean;
        var += v * v;
    }
    double tau = 1.0;
    const std::size_t maxLag = std::min<std::size_t>(2000, n / 4);
    for (std::size_t k = 1; k <= maxLag; ++k) {
        double c = 0.0;
        for (std::size_t i = k; i < n; ++i) {
            c += r[i] * r[i - k];
        }
        const double rho = c / var;
        if (rho < 0.05) {
            break;
        }
        tau += 2.0 * rho;
    }
    return tau;
}

TEST(ReplayFit, CorrelationTimeEqualsTheOneLagLoopAndTheAr1Value) {
    const calib::CalibrationParams identity{};
    for (double phi : {0.9, 0.99, 0.995}) {
        SCOPED_TRACE(phi);
        const auto res = ar1Rows(40000, phi, 5);
        const double tau = replay::correlationTime(res.train(), identity);
        EXPECT_EQ(std::bit_cast<std::uint64_t>(tau),
                  std::bit_cast<std::uint64_t>(referenceTau(res, identity)));
        // AR(1): ρ_k = φ^k, summed while ρ ≥ 0.05: 1 + 2φ(1 − φ^K)/(1 − φ). At φ = 0.995 the
        // 40 000 samples hold only ~100 times τ, and the sample autocorrelation is biased low,
        // so the value is checked where the series is long against τ; the bits everywhere.
        if (phi < 0.995) {
            const auto kMax = static_cast<int>(std::ceil(std::log(0.05) / std::log(phi))) - 1;
            const double want = 1.0 + 2.0 * phi * (1.0 - std::pow(phi, kMax)) / (1.0 - phi);
            EXPECT_NEAR(tau, want, 0.25 * want);
        }
    }
    const auto white = ar1Rows(40000, 0.0, 6);
    EXPECT_EQ(replay::correlationTime(white.train(), identity), 1.0);
    const auto few = ar1Rows(19, 0.99, 7);
    EXPECT_EQ(replay::correlationTime(few.train(), identity), 1.0);
}

TEST(ReplayFit, ResidualScreenRemovesOnlyTheSpikes) {
    const auto truth = replay_test::knownSet();
    auto res = replay_test::syntheticResult(2000, truth, 20.0);
    const std::size_t spikes[] = {100, 1300, 1900};  // one each in train, val and test
    for (std::size_t i : spikes) {
        res.data[i].ref_nT += 5000.0;
    }
    const std::size_t train0 = res.trainCount, val0 = res.val().size(), test0 = res.test().size();
    const auto removed = replay::residualScreen(res, truth, 5.0, 15.0);
    EXPECT_EQ(removed, 3U);
    for (std::size_t i : spikes) {
        EXPECT_EQ(res.data[i].reason, replay::RESIDUAL_OUTLIER_REASON) << i;
    }
    EXPECT_EQ(res.trainCount, train0 - 1);
    EXPECT_EQ(res.val().size(), val0 - 1);
    EXPECT_EQ(res.test().size(), test0 - 1);
    EXPECT_TRUE(std::is_sorted(res.test().rows().begin(), res.test().rows().end()));
    // The limit is k·1.4826·MAD of the residuals (σ ≈ 20 nT here, above the 15 nT floor).
    EXPECT_GT(res.residualLimit_nT, 5.0 * 15.0);
    EXPECT_LT(res.residualLimit_nT, 5.0 * 30.0);
    // Fewer than 8 samples: nothing is screened.
    auto tiny = replay_test::syntheticResult(7, truth, 20.0, 1, "time:1,0,0");
    tiny.data[3].ref_nT += 1e6;
    EXPECT_EQ(replay::residualScreen(tiny, truth, 5.0, 15.0), 0U);
}

TEST(ReplayFit, ScreenResidualsFitsFirstThenScreens) {
    const auto truth = replay_test::knownSet();
    auto res = replay_test::syntheticResult(3000, truth, 20.0, 2);
    res.data[500].ref_nT -= 8000.0;
    replay::ReplayOptions opts;
    opts.outlierK = 5.0;
    opts.sensorSigma_nT = 15.0;
    ASSERT_TRUE(replay::screenResiduals(res, opts, calib::ModelSpec{calib::ModelKind::DIAG, 0}));
    EXPECT_EQ(res.residualOutliers, 1U);
    EXPECT_EQ(res.accepted, 2999U);
    EXPECT_EQ(res.data[500].reason, replay::RESIDUAL_OUTLIER_REASON);
}

TEST(ReplayFit, MethodsRecoverTheTruthWhateverTheThreadCount) {
    const auto truth = replay_test::knownSet();
    const auto res = replay_test::syntheticResult(3000, truth, 20.0, 3);
    const std::vector<std::string> methods{"nlls", "twostep", "rls", "sgd-b1sb"};
    replay::FitContext ctx;
    ctx.spec = calib::ModelSpec{calib::ModelKind::DIAG, 0};
    ctx.seed = 11;
    ctx.threads = 1;
    const auto one = replay::fitMethods(res, methods, ctx);
    ctx.threads = 2;
    const auto two = replay::fitMethods(res, methods, ctx);
    ASSERT_EQ(one.size(), methods.size());
    ASSERT_EQ(two.size(), methods.size());
    for (std::size_t k = 0; k < methods.size(); ++k) {
        SCOPED_TRACE(methods[k]);
        EXPECT_EQ(one[k].name, methods[k]);
        EXPECT_EQ(one[k].origin, "fit");
        ASSERT_TRUE(one[k].error.empty()) << one[k].error;
        ASSERT_TRUE(one[k].fit.has_value());
        EXPECT_EQ(one[k].params.matrix, two[k].params.matrix);
        EXPECT_EQ(one[k].params.offset_nT, two[k].params.offset_nT);
    }
    for (std::size_t k = 0; k < 3; ++k) {  // the batch estimators: close to the truth
        SCOPED_TRACE(methods[k]);
        for (int a = 0; a < 3; ++a) {
            EXPECT_NEAR(one[k].params.matrix(a, a), truth.matrix(a, a), 2e-3);
            EXPECT_NEAR(one[k].params.offset_nT(a), truth.offset_nT(a), 20.0);
        }
    }
    // NLLS reports σ, inflated by sqrt(τ): the residuals here are white, so τ is about 1.
    EXPECT_TRUE(one[0].hasSigma);
    EXPECT_GE(one[0].sigmaInflation, 1.0);
    EXPECT_LT(one[0].sigmaInflation, 1.2);
}

TEST(ReplayFit, KnownMethodsAreTheDocumentedListInOrder) {
    const std::vector<std::string> want{"default", "sgd-b25s0", "sgd-b1sb", "sgd", "sgd-pre",
                                        "nlls",    "twostep",   "rls",      "ekf"};
    EXPECT_EQ(replay::knownMethods(), want);
    replay::FitContext ctx;
    ctx.spec = calib::ModelSpec{calib::ModelKind::DIAG, 0};
    const auto res = replay_test::syntheticResult(200, replay_test::knownSet(), 20.0, 4);
    const auto bad = replay::fitMethods(res, {"nope"}, ctx);
    ASSERT_EQ(bad.size(), 1U);
    EXPECT_EQ(bad[0].error, "not run");
}

}  // namespace
