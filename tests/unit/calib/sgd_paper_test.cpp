// The paper's SGD settings on the BRMM-like synthetic case (truth = Table 3 NLLS column).
#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "calib/calib.hpp"
#include "synthetic.hpp"

namespace magcal::calib {
namespace {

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

TEST(SgdPaper, B25S0HalvesHeldOutErrorAgainstDefault) {
    const Brmm b = makeBrmm(1);
    std::mt19937_64 rng(7);
    const ModelSpec spec{ModelKind::DIAG, 0};
    auto rep = fitSgd(b.split, spec, sgdPresetB25S0(), rng);
    ASSERT_TRUE(rep) << rep.error().message;
    const double before = magnitudeError(b.split.test, CalibrationParams{}).mean_abs_nT;
    const double after = rep->test.mean_abs_nT;
    RecordProperty("default_mean_abs_nT", std::to_string(before));
    RecordProperty("b25s0_mean_abs_nT", std::to_string(after));
    EXPECT_LT(after, 0.5 * before)
        << "default " << before << " B25S0 " << after << " " << rep->reason;
    EXPECT_TRUE(rep->converged) << rep->reason;
    EXPECT_EQ(rep->iterations, 100);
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

TEST(SgdPaper, CheckpointNeverWorseThanStartOnValidation) {
    // Includes a deliberately too-large gain rate that makes plain SGD diverge: the checkpoint
    // must still return a set no worse than the start.
    const ModelSpec spec{ModelKind::DIAG, 0};
    const CalibrationParams existing = test::brmmExisting();
    for (std::uint64_t seed = 10; seed < 14; ++seed) {
        const Brmm b = makeBrmm(seed);
        for (double gainLr : {1e-12, 1e-11, 1e-8}) {
            for (SgdConfig cfg : {sgdPresetB25S0(), sgdPresetB1SB()}) {
                cfg.stream.gainLearningRate = gainLr;
                cfg.epochs = 20;
                std::mt19937_64 rng(seed);
                auto rep = fitSgd(b.split, spec, cfg, rng, &existing);
                ASSERT_TRUE(rep) << rep.error().message;
                const CalibrationParams start =
                    cfg.start == SgdStart::WARM ? existing : CalibrationParams{};
                EXPECT_LE(sgdLoss(b.split.val, rep->params), sgdLoss(b.split.val, start))
                    << cfg.name << " gainLr " << gainLr << " seed " << seed << " " << rep->reason;
                EXPECT_TRUE(rep->params.matrix.allFinite() && rep->params.offset_nT.allFinite());
            }
        }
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

TEST(SgdPaper, GridSearchPicksLowestValidationLoss) {
    const Brmm b = makeBrmm(6);
    std::mt19937_64 rng(3);
    SgdConfig base = sgdPresetB25S0();
    base.epochs = 10;
    SgdGrid grid;
    grid.gainLearningRates = {1e-13, 1e-12};
    grid.biasLearningRates = {1e-3, 1e-2};
    grid.batchSizes = {25};
    auto res = gridSearchSgd(b.split, ModelSpec{}, base, grid, rng);
    ASSERT_TRUE(res) << res.error().message;
    EXPECT_EQ(res->combinations, 4U);
    // Re-run every combination: none beats the chosen one on validation.
    std::mt19937_64 rng2(3);
    for (double g : grid.gainLearningRates) {
        for (double bl : grid.biasLearningRates) {
            SgdConfig c = base;
            c.stream.gainLearningRate = g;
            c.stream.biasLearningRate = bl;
            auto r = fitSgd(b.split, ModelSpec{}, c, rng2);
            ASSERT_TRUE(r);
            EXPECT_GE(sgdLoss(b.split.val, r->params), res->bestValidationLoss);
        }
    }
}

}  // namespace
}  // namespace magcal::calib
