// SgdConfig::recordLoss: the per-epoch loss comes out of fitSgd itself (for the replay's loss
// plot), and recording it does not change the fit.
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "calib/calib.hpp"
#include "synthetic.hpp"

namespace {

using namespace magcal::calib;

TEST(SgdLossHistory, OneEntryPerEpochPlusStartAndTheSameFit) {
    const ModelSpec spec{ModelKind::DIAG, 0};
    const CalibrationParams truth = test::standardTruth(spec);
    test::SynthConfig cfg;
    cfg.n = 600;
    std::mt19937_64 gen(5);
    const auto train = test::synthesize(truth, cfg, gen);
    cfg.n = 100;
    cfg.t0_unix_s = 1.8e9;
    const auto val = test::synthesize(truth, cfg, gen);
    const DataSplit split{train, val, {}};
    SgdConfig c = sgdPresetB25S0();
    c.epochs = 30;
    std::mt19937_64 rngA(9), rngB(9);
    auto plain = fitSgd(split, spec, c, rngA);
    c.recordLoss = true;
    auto rec = fitSgd(split, spec, c, rngB);
    ASSERT_TRUE(plain && rec);
    EXPECT_TRUE(plain->lossTrain.empty());
    ASSERT_EQ(rec->lossTrain.size(), 31U);
    ASSERT_EQ(rec->lossVal.size(), 31U);
    // Same parameters bit for bit: recording only evaluates losses.
    EXPECT_EQ(rec->params.matrix, plain->params.matrix);
    EXPECT_EQ(rec->params.offset_nT, plain->params.offset_nT);
    // Epoch 0 is the start set; the values are the losses of the iterates.
    EXPECT_DOUBLE_EQ(rec->lossTrain[0], sgdLoss(train, CalibrationParams{}));
    EXPECT_DOUBLE_EQ(rec->lossVal[0], sgdLoss(val, CalibrationParams{}));
    EXPECT_LT(rec->lossTrain.back(), rec->lossTrain.front());
    EXPECT_LT(rec->lossVal.back(), rec->lossVal.front());
    // The checkpoint is the epoch of least validation loss.
    double best = rec->lossVal[0];
    for (double v : rec->lossVal) {
        best = std::min(best, v);
    }
    EXPECT_NEAR(sgdLoss(val, rec->params), best, 1e-9 * best);
}

}  // namespace
