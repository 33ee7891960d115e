// Is the reported covariance honest when the reference error is correlated along the orbit?
// A Monte-Carlo over simulated orbits (lib/sim) whose reference error is the crustal field
// (WMMHR2025 − WMM2025) plus the auroral-zone external field (a Gauss–Markov process, τ =
// 120 s): the reference is the main field itself, so the calibrator sees exactly that error
// plus the sensor noise. Every run draws its own orbit plane, phase and tumbling rate (so the
// crustal field it flies through differs) and its own noise and auroral streams. The fit is
// nlls with the covariance inflated by τ of its training residuals (inflateForCorrelation,
// as the replay reports it). Asserted: the mean NEES of the reported covariance is within
// [0.5, 2] × the dimension, and no parameter's error exceeds 3 reported σ in more than 1 % of
// the runs. The same is asserted for the streaming estimators' σ (what the daemon publishes
// on magcal/params): sgd-pre's final point judged on a TrainingWindow of the run's samples,
// σ from the same Fisher information and √τ inflation (TrainingWindow::report), over the
// first SGD_RUNS runs.
//
// The ring current is off: a constant Dst gives the same slowly varying error on every orbit,
// a systematic bias common to all runs that no per-run covariance can describe (and that the
// residuals' autocorrelation, which removes their mean, cannot see).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Cholesky>

#include "calib/calib.hpp"
#include "correlated_mc_scenario.hpp"
#include "sim/scenario.hpp"
#include "sim/simulator.hpp"
#include "sim/truth_field.hpp"

namespace magcal::calib {
namespace {

namespace fs = std::filesystem;

constexpr int RUNS = 200;
constexpr int SGD_RUNS = 60;  ///< runs that also fit sgd-pre (≥ 50 seeds)

sim::Scenario mcScenario(std::mt19937_64& rng) {
    return test::correlatedMcScenario(rng, "correlated-mc", 1.0, 10.0);
}

TEST(CorrelatedErrorMonteCarlo, ReportedCovarianceIsHonest) {
    const std::vector<fs::path> dirs{fs::path(MAGCAL_SOURCE_DIR) / "data/wmm"};
    if (!fs::exists(dirs[0] / "wmmhr2025.wmm")) {
        GTEST_SKIP() << "data/wmm/wmmhr2025.wmm is missing (the crustal field)";
    }
    const auto started = std::chrono::steady_clock::now();
    sim::FieldSpec fieldSpec;
    fieldSpec.truthModel = "dipole";
    fieldSpec.crustal = true;
    auto fields = sim::loadTruthFields(fieldSpec, dirs);
    ASSERT_TRUE(fields) << fields.error().message;
    ASSERT_NE(fields->crustal, nullptr);

    const ModelSpec spec{ModelKind::DIAG, 0};
    const int p = paramCount(spec);
    std::mt19937_64 rng(20261221);
    double neesSum = 0.0, neesWhiteSum = 0.0;
    std::vector<int> beyond3(static_cast<std::size_t>(p), 0);
    double tauSum = 0.0, refErrSq = 0.0;
    double neesSgdSum = 0.0;
    std::vector<int> beyond3Sgd(static_cast<std::size_t>(p), 0);
    std::size_t refErrN = 0, rowsSum = 0;
    for (int run = 0; run < RUNS; ++run) {
        const sim::Scenario sc = mcScenario(rng);
        std::mt19937_64 simRng(sc.seed);
        auto simr = sim::Simulator::create(sc, *fields->main, fields->crustal.get(), simRng);
        ASSERT_TRUE(simr) << simr.error().message;
        std::vector<Observation> rows;
        sim::SimSample s;
        while (simr->next(s) == sim::SimStatus::OK) {
            Observation o;
            for (int a = 0; a < 3; ++a) {
                o.field_S_nT[static_cast<std::size_t>(a)] = s.fieldDownlink_S_nT(a);
            }
            o.refMagnitude_nT = s.fieldMain_itrs_nT.norm();  // the error: crustal + external
            o.sensorSigma_nT = simr->truth().sensorSigma_nT;
            o.t_unix_s = s.t_unix_s;
            const double e = s.fieldTrue_itrs_nT.norm() - o.refMagnitude_nT;
            refErrSq += e * e;
            ++refErrN;
            rows.push_back(o);
        }
        ASSERT_GT(rows.size(), 500u);
        rowsSum += rows.size();
        auto fit = fitNlls(DataSplit{rows, {}, {}}, spec);
        ASSERT_TRUE(fit) << fit.error().message;
        const FitReport white = *fit;
        tauSum += inflateForCorrelation(*fit, rows);
        CalibrationParams truth;
        truth.matrix = simr->truth().matrix;
        truth.offset_nT = simr->truth().offset_nT;
        const Eigen::VectorXd e = fit->values - Eigen::VectorXd(pack(truth, spec));
        const Eigen::LDLT<Eigen::MatrixXd> ldlt(fit->covariance);
        ASSERT_EQ(ldlt.info(), Eigen::Success);
        neesSum += e.dot(ldlt.solve(e));
        neesWhiteSum += e.dot(white.covariance.ldlt().solve(e));
        for (int i = 0; i < p; ++i) {
            beyond3[static_cast<std::size_t>(i)] += std::abs(e(i)) > 3.0 * fit->sigma(i) ? 1 : 0;
        }
        if (run < SGD_RUNS) {
            std::mt19937_64 sgdRng(sc.seed + 1);
            auto sgd = fitSgd(DataSplit{rows, {}, {}}, spec, sgdPresetPre(), sgdRng);
            ASSERT_TRUE(sgd) << sgd.error().message;
            TrainingWindow window(rows.size());
            for (const Observation& o : rows) {
                ASSERT_TRUE(window.add(o));
            }
            const FitReport at =
                window.report(spec, sgd->params, "sgd-pre", sgd->iterations, sgd->steps);
            ASSERT_EQ(at.covariance.rows(), p) << at.reason;
            EXPECT_GT(at.sigmaInflation, 1.0) << "σ carries the √τ factor";
            const Eigen::VectorXd es = at.values - Eigen::VectorXd(pack(truth, spec));
            const Eigen::LDLT<Eigen::MatrixXd> ls(at.covariance);
            ASSERT_EQ(ls.info(), Eigen::Success);
            neesSgdSum += es.dot(ls.solve(es));
            for (int i = 0; i < p; ++i) {
                beyond3Sgd[static_cast<std::size_t>(i)] +=
                    std::abs(es(i)) > 3.0 * at.sigma(i) ? 1 : 0;
            }
        }
    }
    const double meanNees = neesSum / RUNS;
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    const std::vector<std::string> names = paramNames(spec);
    std::string worst;
    int worstCount = 0;
    for (int i = 0; i < p; ++i) {
        if (beyond3[static_cast<std::size_t>(i)] >= worstCount) {
            worstCount = beyond3[static_cast<std::size_t>(i)];
            worst = names[static_cast<std::size_t>(i)];
        }
    }
    std::printf(
        "correlated-error Monte-Carlo, %d runs of %zu rows: reference error RMS %.1f nT, "
        "mean τ %.2f, mean NEES %.2f (dimension %d, ratio %.2f; white covariance %.2f), most "
        "runs beyond 3σ: %s %d (%.1f %%), %.1f s\n",
        RUNS, rowsSum / RUNS, std::sqrt(refErrSq / static_cast<double>(refErrN)), tauSum / RUNS,
        meanNees, p, meanNees / p, neesWhiteSum / RUNS, worst.c_str(), worstCount,
        100.0 * worstCount / RUNS, seconds);
    RecordProperty("mean_nees", std::to_string(meanNees));
    const double meanNeesSgd = neesSgdSum / SGD_RUNS;
    int worstSgd = 0;
    for (int c : beyond3Sgd) {
        worstSgd = std::max(worstSgd, c);
    }
    std::printf(
        "sgd-pre at its final point (TrainingWindow::report), %d runs: mean NEES %.2f "
        "(ratio %.2f), most runs of one parameter beyond 3σ: %d (%.1f %%)\n",
        SGD_RUNS, meanNeesSgd, meanNeesSgd / p, worstSgd, 100.0 * worstSgd / SGD_RUNS);
    RecordProperty("mean_nees_sgd_pre", std::to_string(meanNeesSgd));
    EXPECT_GE(meanNeesSgd, 0.5 * p);
    EXPECT_LE(meanNeesSgd, 2.0 * p);
    for (int i = 0; i < p; ++i) {
        // ≤ 1 % of 60 runs: none.
        EXPECT_LE(beyond3Sgd[static_cast<std::size_t>(i)], SGD_RUNS / 100)
            << names[static_cast<std::size_t>(i)] << " (sgd-pre): error beyond 3 reported σ in "
            << beyond3Sgd[static_cast<std::size_t>(i)] << " of " << SGD_RUNS << " runs";
    }
    EXPECT_GE(meanNees, 0.5 * p);
    EXPECT_LE(meanNees, 2.0 * p);
    for (int i = 0; i < p; ++i) {
        EXPECT_LE(beyond3[static_cast<std::size_t>(i)], RUNS / 100)
            << names[static_cast<std::size_t>(i)] << ": error beyond 3 reported σ in "
            << beyond3[static_cast<std::size_t>(i)] << " of " << RUNS << " runs";
    }
    // The error is really correlated (otherwise this would test the white case only), and
    // the white-noise covariance is not honest here: the inflation is what makes it so.
    EXPECT_GT(tauSum / RUNS, 1.5);
    EXPECT_GT(neesWhiteSum / RUNS, 2.0 * p);
}

}  // namespace
}  // namespace magcal::calib
