// The paper's SGD settings on the BRMM-like synthetic case (truth = Table 3 NLLS column).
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

// The accuracy table's B25S0 figures: mean held-out RMS over the floor of its 50 runs
// (tests/bench/RESULTS.md; lib/calib/README.md states them).
constexpr double TABLE_B25S0_BIAS = 1.002;
constexpr double TABLE_B25S0_DIAG = 14.41;

struct Brmm {
    std::vector<Observation> data;
    DataSplit split;
};

Brmm makeBrmm(std::uint64_t seed) {
    std::mt19937_64 rng(seed);
    test::SynthConfig cfg;
    cfg.n = 675 + 75 + 269;  // the paper's train / validation / test sizes
    cfg.refSigma_nT = 150.0;
    Brmm b;
    b.data = test::synthesize(test::brmmTruth(), cfg, rng);
    const std::span<const Observation> all(b.data);
    b.split = DataSplit{all.subspan(0, 675), all.subspan(675, 75), all.subspan(750)};
    return b;
}

/// The accuracy table's case (tests/bench/calib/accuracy_table.cpp): the standard truth, 2000
/// train + 500 validation + 500 test rows per run, the table's data stream (seed 1234) and fit
/// stream (seed 99), so run k here is the table's run k. Returns each run's held-out RMS over
/// the floor (the RMS the truth's linearised noise gives on the test rows), as the table does.
template <typename Fit>
std::vector<double> tableFloorRatios(ModelKind kind, int runs, Fit fit) {
    const ModelSpec spec{kind, 0};
    const CalibrationParams truth = test::standardTruth(spec);
    std::mt19937_64 rng(1234);
    std::mt19937_64 fitRng(99);
    test::SynthConfig cfg;
    cfg.n = 3000;
    std::vector<double> ratios;
    for (int run = 0; run < runs; ++run) {
        const auto data = test::synthesize(truth, cfg, rng);
        const std::span<const Observation> all(data);
        const DataSplit split{all.subspan(0, 2000), all.subspan(2000, 500), all.subspan(2500)};
        auto rep = fit(split, spec, fitRng);
        EXPECT_TRUE(rep) << rep.error().message;
        if (!rep) {
            return ratios;
        }
        double f2 = 0.0;
        Linearisation lin;
        for (const Observation& o : split.test) {
            linearise(spec, truth, o, lin);
            f2 += lin.variance_nT2;
        }
        ratios.push_back(rep->test.rms_nT / std::sqrt(f2 / 500.0));
    }
    return ratios;
}

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    const std::size_t n = v.size();
    return n == 0 ? std::nan("") : (n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]));
}

std::string joined(const std::vector<double>& v) {
    std::string out;
    for (double x : v) {
        out += (out.empty() ? "" : " ") + std::to_string(x);
    }
    return out;
}

/// Plain paper SGD with rates from a grid search on the table's case, decay and averaging
/// (the table's "sgd (tuned, decay+avg)" row).
SgdConfig tunedPaperSgd() {
    SgdConfig c = sgdPresetB25S0();
    c.stream.gainLearningRate = 1e-10;
    c.stream.biasLearningRate = 0.1;
    c.stream.batchSize = 10;
    c.epochs = 60;
    c.lrDecay = 0.1;
    c.averageEpochs = 30;
    return c;
}

// What lib/calib/README.md says of B25S0 on the table's case: the bias-only fit reaches the
// floor; with gains (diag) the paper's gain rate barely moves them from the identity start in
// 100 epochs, so the held-out RMS stays at the table's factor of the floor (14.4 for diag).
// Asserted on the median of the table's first 9 runs, with the margins measured on them.
TEST(SgdPaper, B25S0IsWithinTheAccuracyTablesFactorOfTheFloor) {
    const auto b25s0 = [](const DataSplit& s, ModelSpec m, std::mt19937_64& r) {
        return fitSgd(s, m, sgdPresetB25S0(), r);
    };
    const std::vector<double> bias = tableFloorRatios(ModelKind::BIAS, 9, b25s0);
    const std::vector<double> diag = tableFloorRatios(ModelKind::DIAG, 9, b25s0);
    ASSERT_EQ(bias.size(), 9U);
    ASSERT_EQ(diag.size(), 9U);
    RecordProperty("bias_floor_ratios", joined(bias));
    RecordProperty("diag_floor_ratios", joined(diag));
    // Measured on these 9 runs: bias 0.918–1.042 (median 0.999), diag 13.73–15.25 (median
    // 13.92). The median of 9 has a sampling error of about 2 % (bias) and 1.5 % (diag): the
    // bands are ±5 % and ±10 % around the table's figures.
    EXPECT_NEAR(median(bias), TABLE_B25S0_BIAS, 0.05 * TABLE_B25S0_BIAS) << joined(bias);
    EXPECT_NEAR(median(diag), TABLE_B25S0_DIAG, 0.10 * TABLE_B25S0_DIAG) << joined(diag);
}

TEST(SgdPaper, B1SBHalvesHeldOutErrorAgainstDefault) {
    const Brmm b = makeBrmm(2);
    std::mt19937_64 rng(8);
    const ModelSpec spec{ModelKind::DIAG, 0};
    const CalibrationParams existing = test::brmmExisting();
    auto rep = fitSgd(b.split, spec, sgdPresetB1SB(), rng, &existing);
    ASSERT_TRUE(rep) << rep.error().message;
    const double before = magnitudeError(b.split.test, CalibrationParams{}).mean_abs_nT;
    const double existingErr = magnitudeError(b.split.test, existing).mean_abs_nT;
    const double after = rep->test.mean_abs_nT;
    RecordProperty("default_mean_abs_nT", std::to_string(before));
    RecordProperty("existing_mean_abs_nT", std::to_string(existingErr));
    RecordProperty("b1sb_mean_abs_nT", std::to_string(after));
    EXPECT_LT(after, 0.5 * before) << "default " << before << " B1SB " << after;
    EXPECT_LT(after, existingErr) << "B1SB must also improve on its warm start";
}

// The checkpoint starts from the start set, so "no worse than the start on validation" holds by
// construction. What can fail: on a case where the start set is known bad (the identity, 1.5 µT
// of offset away from the truth; a warm start 600 nT off), the returned set beats it on the
// held-out test rows, which the checkpoint never saw, and reaches the floor the truth gives on
// them. With a rate far too large, the returned set is the best epoch, not the last.
TEST(SgdPaper, CheckpointBeatsAKnownBadStartOnHeldOutRows) {
    const ModelSpec spec{ModelKind::DIAG, 0};
    const CalibrationParams truth = test::standardTruth(spec);
    CalibrationParams warm = truth;
    warm.offset_nT += Eigen::Vector3d(600.0, -400.0, 300.0);
    warm.matrix(1, 1) = 1.0;
    test::SynthConfig cfg;
    cfg.n = 3000;
    for (std::uint64_t seed = 10; seed < 13; ++seed) {
        std::mt19937_64 data(seed);
        const auto rows = test::synthesize(truth, cfg, data);
        const std::span<const Observation> all(rows);
        const DataSplit split{all.subspan(0, 2000), all.subspan(2000, 500), all.subspan(2500)};
        const double truthRms = magnitudeError(split.test, truth).rms_nT;
        for (const bool fromWarm : {false, true}) {
            SgdConfig c = tunedPaperSgd();
            c.start = fromWarm ? SgdStart::WARM : SgdStart::DEFAULT;
            const CalibrationParams start = fromWarm ? warm : CalibrationParams{};
            std::mt19937_64 rng(seed);
            auto rep = fitSgd(split, spec, c, rng, &warm);
            ASSERT_TRUE(rep) << rep.error().message;
            const double startRms = magnitudeError(split.test, start).rms_nT;
            ASSERT_GT(startRms, 10.0 * truthRms) << "the start set must be known bad";
            EXPECT_LE(rep->test.rms_nT, 1.1 * truthRms)
                << "seed " << seed << (fromWarm ? " warm" : " default") << ": test RMS "
                << rep->test.rms_nT << " nT, truth " << truthRms << " nT, start " << startRms
                << " nT; " << rep->reason;
            EXPECT_TRUE(rep->converged) << rep->reason;
        }
        // The paper's B25S0 with a gain rate 10^4 times its own: the iterates oscillate far
        // from the truth and the last epoch is much worse than the best. The returned set must
        // be the best epoch of the recorded validation curve (not the last), and still beat
        // the start on the test rows.
        SgdConfig wild = sgdPresetB25S0();
        wild.stream.gainLearningRate = 1e-8;
        wild.epochs = 20;
        wild.recordLoss = true;
        std::mt19937_64 rng(seed);
        auto rep = fitSgd(split, spec, wild, rng);
        ASSERT_TRUE(rep) << rep.error().message;
        ASSERT_EQ(rep->lossVal.size(), 21U);
        const double best = *std::min_element(rep->lossVal.begin(), rep->lossVal.end());
        EXPECT_GT(rep->lossVal.back(), 1.1 * best) << "the case must need the checkpoint";
        EXPECT_DOUBLE_EQ(sgdLoss(split.val, rep->params), best) << rep->reason;
        EXPECT_LT(rep->test.rms_nT, magnitudeError(split.test, CalibrationParams{}).rms_nT);
        EXPECT_TRUE(rep->params.matrix.allFinite() && rep->params.offset_nT.allFinite());
    }
}

TEST(SgdPaper, TrueGradientStepReducesLoss) {
    // The paper's eqs. (6)–(7) drop the sign of dL/dS_C; with it, one small full-batch step
    // from the default set must lower the loss.
    const Brmm b = makeBrmm(3);
    SgdStreamConfig cfg;
    cfg.batchSize = static_cast<std::uint32_t>(b.split.train.size());
    cfg.gainLearningRate = 1e-13;
    cfg.biasLearningRate = 1e-3;
    SgdStream s(ModelSpec{ModelKind::DIAG, 0}, cfg);
    const double before = sgdLoss(b.split.train, s.params());
    for (const Observation& o : b.split.train) {
        s.update(o);
    }
    EXPECT_EQ(s.steps(), 1U);
    EXPECT_LT(sgdLoss(b.split.train, s.params()), before);
}

TEST(SgdPaper, ShufflingDependsOnlyOnTheInjectedSeed) {
    const Brmm b = makeBrmm(4);
    SgdConfig cfg = sgdPresetB25S0();
    cfg.epochs = 5;
    std::mt19937_64 r1(99), r2(99), r3(100);
    auto a = fitSgd(b.split, ModelSpec{}, cfg, r1);
    auto c = fitSgd(b.split, ModelSpec{}, cfg, r2);
    auto d = fitSgd(b.split, ModelSpec{}, cfg, r3);
    ASSERT_TRUE(a && c && d);
    EXPECT_EQ(a->values, c->values);
    EXPECT_NE(a->values, d->values);
}

TEST(SgdPaper, WarmStartWithoutStartSetIsAnError) {
    const Brmm b = makeBrmm(5);
    std::mt19937_64 rng(1);
    auto rep = fitSgd(b.split, ModelSpec{}, sgdPresetB1SB(), rng, nullptr);
    ASSERT_FALSE(rep);
    EXPECT_NE(rep.error().message.find("warm start"), std::string::npos);
}

// Re-running each combination with the same seed and comparing it with the grid's choice
// compares the grid with itself. Here the optimum is known independently: of four
// combinations, three have a rate too small to move their parameters from the identity start
// in 60 epochs (gains or offsets stay where they start, 1.5 µT or 5 % off), one is the tuned
// pair. The grid must choose the tuned pair, and its set must reach the truth's RMS on the
// held-out test rows.
TEST(SgdPaper, GridSearchFindsTheKnownOptimum) {
    const ModelSpec spec{ModelKind::DIAG, 0};
    const CalibrationParams truth = test::standardTruth(spec);
    test::SynthConfig cfg;
    cfg.n = 3000;
    std::mt19937_64 data(6);
    const auto rows = test::synthesize(truth, cfg, data);
    const std::span<const Observation> all(rows);
    const DataSplit split{all.subspan(0, 2000), all.subspan(2000, 500), all.subspan(2500)};
    SgdGrid grid;
    grid.gainLearningRates = {1e-20, 1e-10};
    grid.biasLearningRates = {1e-9, 0.1};
    grid.batchSizes = {10};
    std::mt19937_64 rng(3);
    auto res = gridSearchSgd(split, spec, tunedPaperSgd(), grid, rng);
    ASSERT_TRUE(res) << res.error().message;
    EXPECT_EQ(res->combinations, 4U);
    EXPECT_EQ(res->best.stream.gainLearningRate, 1e-10);
    EXPECT_EQ(res->best.stream.biasLearningRate, 0.1);
    const double truthRms = magnitudeError(split.test, truth).rms_nT;
    EXPECT_LE(res->report.test.rms_nT, 1.1 * truthRms)
        << "test RMS " << res->report.test.rms_nT << " nT, truth " << truthRms << " nT";
    // The reported best loss is the chosen set's, and close to the truth's own.
    EXPECT_DOUBLE_EQ(res->bestValidationLoss, sgdLoss(split.val, res->report.params));
    EXPECT_LE(res->bestValidationLoss, 1.2 * sgdLoss(split.val, truth));
}

}  // namespace
}  // namespace magcal::calib
