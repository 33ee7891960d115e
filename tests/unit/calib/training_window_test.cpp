// TrainingWindow: the daemon's ring of trained samples and the σ of a streaming set at its
// final point (reportAt over the ring with the √τ inflation).
#include <algorithm>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "counting_allocator.hpp"

#include "calib/calib.hpp"
#include "calib/covariance_model.hpp"
#include "synthetic.hpp"

namespace magcal::calib {
namespace {

std::vector<Observation> data(std::size_t n, std::uint64_t seed, ModelSpec spec) {
    std::mt19937_64 rng(seed);
    test::SynthConfig cfg;
    cfg.n = n;
    std::vector<Observation> rows = test::synthesize(test::standardTruth(spec), cfg, rng);
    for (std::size_t i = 0; i < rows.size(); ++i) {
        rows[i].t_unix_s = 1000.0 + static_cast<double>(i);  // time order = add order
    }
    return rows;
}

TEST(TrainingWindow, KeepsTheNewestInTheOrderAdded) {
    const ModelSpec spec{ModelKind::DIAG, 0};
    const std::vector<Observation> rows = data(25, 1, spec);
    TrainingWindow w(10);
    EXPECT_EQ(w.capacity(), 10U);
    EXPECT_EQ(w.oldest_unix_s(), 0.0);
    for (const Observation& o : rows) {
        ASSERT_TRUE(w.add(o));
    }
    EXPECT_EQ(w.size(), 10U);
    EXPECT_EQ(w.added(), 25U);
    EXPECT_DOUBLE_EQ(w.oldest_unix_s(), rows[15].t_unix_s);
    EXPECT_DOUBLE_EQ(w.newest_unix_s(), rows[24].t_unix_s);
    std::vector<Observation> kept;
    w.ordered(kept);
    ASSERT_EQ(kept.size(), 10U);
    for (std::size_t i = 0; i < kept.size(); ++i) {
        EXPECT_DOUBLE_EQ(kept[i].t_unix_s, rows[15 + i].t_unix_s) << i;
        EXPECT_DOUBLE_EQ(kept[i].field_S_nT[1], rows[15 + i].field_S_nT[1]) << i;
    }
    Observation bad = rows[0];
    bad.field_S_nT[2] = std::nan("");
    EXPECT_FALSE(w.add(bad)) << "a non-finite sample is not kept";
    EXPECT_EQ(w.added(), 25U);
    w.clear();
    EXPECT_EQ(w.size(), 0U);
    TrainingWindow zero(0);
    EXPECT_EQ(zero.capacity(), 1U) << "capacity clamped to 1";
}

TEST(TrainingWindow, AddDoesNotAllocate) {
    const ModelSpec spec{ModelKind::SYM, 0};
    const std::vector<Observation> rows = data(300, 2, spec);
    TrainingWindow w(100);  // allocated here, at "start-up"
    std::size_t kept = 0;
    const magcal::test::AllocationScope scope;
    for (const Observation& o : rows) {
        kept += w.add(o) ? 1U : 0U;
    }
    EXPECT_EQ(scope.allocations(), 0U) << "allocations in TrainingWindow::add";
    EXPECT_EQ(kept, 300U);
}

TEST(TrainingWindow, ReportIsReportAtOnTheKeptSamplesWithTheCorrelationFactor) {
    const ModelSpec spec{ModelKind::DIAG, 0};
    const std::vector<Observation> rows = data(3000, 3, spec);
    TrainingWindow w(2000);
    for (const Observation& o : rows) {
        ASSERT_TRUE(w.add(o));
    }
    const CalibrationParams truth = test::standardTruth(spec);
    const FitReport rep = w.report(spec, truth, "sgd-pre", 0, 1234);
    const DataSplit last{std::span(rows).last(2000), {}, {}};
    const FitReport ref = reportAt(last, spec, truth, "sgd-pre", 0, 1234);
    ASSERT_EQ(rep.covariance.rows(), paramCount(spec)) << rep.reason;
    EXPECT_EQ(rep.method, "sgd-pre");
    EXPECT_EQ(rep.steps, 1234U);
    EXPECT_EQ(rep.train.n, 2000U) << "the kept samples only";
    EXPECT_TRUE(rep.sigma.allFinite());
    EXPECT_GT(rep.observability.conditionNumber, 1.0);
    EXPECT_EQ(rep.observability.weakestDirection.size(), 6U);
    for (int i = 0; i < rep.sigma.size(); ++i) {
        EXPECT_DOUBLE_EQ(rep.sigma(i), ref.sigma(i)) << i;
    }
    EXPECT_DOUBLE_EQ(rep.sigmaInflation, ref.sigmaInflation);
    // White residuals at the truth: τ ≈ 1, so σ is the white figure within a few per cent.
    const FitReport white = w.report(spec, truth, "sgd-pre", 0, 1234, SigmaMode::WHITE);
    EXPECT_EQ(white.sigmaInflation, 1.0);
    EXPECT_NEAR(rep.sigma(3) / white.sigma(3), 1.0, 0.1);
}

TEST(TrainingWindow, TooFewSamplesGiveNoCovarianceAndSayWhy) {
    const ModelSpec spec{ModelKind::SYM, 0};
    const std::vector<Observation> rows = data(5, 4, spec);
    TrainingWindow w(100);
    for (const Observation& o : rows) {
        ASSERT_TRUE(w.add(o));
    }
    const FitReport rep = w.report(spec, test::standardTruth(spec), "rls", 0, 5);
    EXPECT_EQ(rep.covariance.size(), 0);
    EXPECT_EQ(rep.sigma.size(), 0);
    EXPECT_NE(rep.reason.find("5 trained samples kept, 10 needed"), std::string::npos)
        << rep.reason;
}

TEST(CalibratedCovarianceModel, EqualsCalibratedCovarianceAndDoesNotAllocate) {
    for (const ModelSpec spec : {ModelSpec{ModelKind::BIAS, 0}, ModelSpec{ModelKind::DIAG, 0},
                                 ModelSpec{ModelKind::SYM, 0}, ModelSpec{ModelKind::SYM, 2}}) {
        std::mt19937_64 rng(5);
        test::SynthConfig cfg;
        cfg.n = 200;
        cfg.hkCount = spec.hkCount;
        const CalibrationParams set = test::standardTruth(spec);
        const std::vector<Observation> rows = test::synthesize(set, cfg, rng);
        // A covariance with correlations: the white report of the set on the data.
        const FitReport rep =
            reportAt(DataSplit{rows, {}, {}}, spec, set, "x", 0, 0, SigmaMode::WHITE);
        ASSERT_EQ(rep.covariance.rows(), paramCount(spec));
        CalibratedCovarianceModel model;
        const magcal::test::AllocationScope scope;
        model.set(spec, set, rep.covariance);
        ASSERT_TRUE(model.hasParameterTerm());
        double worst = 0.0;
        for (const Observation& o : rows) {
            const Eigen::Matrix3d fast = model.at(o);
            const Eigen::Matrix3d ref = calibratedCovariance(spec, set, rep.covariance, o);
            worst = std::max(worst, (fast - ref).cwiseAbs().maxCoeff() / ref.cwiseAbs().maxCoeff());
        }
        EXPECT_EQ(scope.allocations(), 0U) << "set() and at() are allocation-free";
        EXPECT_LT(worst, 1e-9) << toString(spec.kind) << "+" << int(spec.hkCount);
    }
    CalibratedCovarianceModel none;
    none.set(ModelSpec{ModelKind::SYM, 0}, CalibrationParams{}, Eigen::MatrixXd(2, 2));
    EXPECT_FALSE(none.hasParameterTerm()) << "a wrong size: the sensor term only";
    Observation o;
    o.sensorSigma_nT = 10.0;
    EXPECT_NEAR(none.at(o)(1, 1), 100.0, 1e-12);
    EXPECT_EQ(none.at(o)(0, 1), 0.0);
}

}  // namespace
}  // namespace magcal::calib
