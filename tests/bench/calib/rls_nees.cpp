// calib_rls_nees: how honest is the σ magcald publishes for an RLS set? The daemon judges the
// RLS's set at its final point on the newest 8192 trained samples (TrainingWindow::report:
// inverse Fisher × reduced χ² × τ), while the RLS integrates every sample since its start, so
// the window's σ is conservative after more than 8192 samples. Two alternatives are printed
// beside it: the window's covariance scaled by 8192/N, and the RLS's own covariance over all
// its samples (RlsEstimator::covariance()) × τ of the window. This program measures them
// on the correlated-error Monte-Carlo of tests/unit/calib/correlated_mc_test.cpp (crustal field
// + auroral external field as the reference error, tumbling, 500 km sun-synchronous), with the
// daemon's 1 s sampling and several orbits per run, so the window holds a fraction of the
// RLS's samples. Printed per σ source: mean NEES over the runs (dimension 6, diag model) and
// the most runs in which one parameter's error exceeds 3σ. Deterministic (fixed seeds).
//   cmake --build build/<dir> --target calib_rls_nees
//   build/<dir>/tests/bench/calib/calib_rls_nees [runs=40] [orbits=4]
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Cholesky>

#include "calib/calib.hpp"
#include "correlated_mc_scenario.hpp"
#include "sim/scenario.hpp"
#include "sim/simulator.hpp"
#include "sim/truth_field.hpp"

using namespace magcal;
using namespace magcal::calib;
namespace fs = std::filesystem;

namespace {

/// correlated_mc_test's scenario, with `orbits` orbits at 1 s.
sim::Scenario mcScenario(std::mt19937_64& rng, double orbits) {
    return test::correlatedMcScenario(rng, "rls-nees", orbits, 1.0);
}

struct Tally {
    const char* name;
    double neesSum{0.0};
    std::vector<int> beyond3;
    int runs{0};
};

void add(Tally& t, const Eigen::VectorXd& err, const FitReport& rep) {
    const Eigen::LDLT<Eigen::MatrixXd> ldlt(rep.covariance);
    t.neesSum += err.dot(ldlt.solve(err));
    t.beyond3.resize(static_cast<std::size_t>(err.size()), 0);
    for (Eigen::Index i = 0; i < err.size(); ++i) {
        t.beyond3[static_cast<std::size_t>(i)] += std::abs(err(i)) > 3.0 * rep.sigma(i) ? 1 : 0;
    }
    ++t.runs;
}

}  // namespace

int main(int argc, char** argv) {
    const int runs = argc > 1 ? std::atoi(argv[1]) : 40;
    const double orbits = argc > 2 ? std::atof(argv[2]) : 4.0;
    const std::vector<fs::path> dirs{fs::path(MAGCAL_SOURCE_DIR) / "data/wmm"};
    sim::FieldSpec fieldSpec;
    fieldSpec.truthModel = "dipole";
    fieldSpec.crustal = true;
    auto fields = sim::loadTruthFields(fieldSpec, dirs);
    if (!fields || !fields->crustal) {
        std::fprintf(stderr, "calib_rls_nees: the crustal field (data/wmm/wmmhr2025.wmm): %s\n",
                     fields ? "missing" : fields.error().message.c_str());
        return 1;
    }
    const ModelSpec spec{ModelKind::DIAG, 0};
    const int p = paramCount(spec);
    constexpr std::size_t DAEMON_WINDOW = 8192;  // PolicyRunner::Options::qualityWindowSamples
    std::mt19937_64 rng(20261221);
    Tally daemonWin{"rls, sigma on the newest 8192 samples (magcald)", 0.0, {}, 0};
    Tally scaledWin{"rls, the same x 8192/N (the window taken as all N samples)", 0.0, {}, 0};
    Tally ownCov{"rls, its own covariance (every sample) x tau of the window", 0.0, {}, 0};
    Tally allWin{"rls, sigma on every sample of the run", 0.0, {}, 0};
    Tally nlls{"nlls on every sample, sqrt(tau) inflated (the replay)", 0.0, {}, 0};
    std::size_t rowsSum = 0;
    double tauDaemon = 0.0, tauAll = 0.0;
    for (int run = 0; run < runs; ++run) {
        const sim::Scenario sc = mcScenario(rng, orbits);
        std::mt19937_64 simRng(sc.seed);
        auto simr = sim::Simulator::create(sc, *fields->main, fields->crustal.get(), simRng);
        if (!simr) {
            std::fprintf(stderr, "calib_rls_nees: %s\n", simr.error().message.c_str());
            return 1;
        }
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
            rows.push_back(o);
        }
        rowsSum += rows.size();
        CalibrationParams truth;
        truth.matrix = simr->truth().matrix;
        truth.offset_nT = simr->truth().offset_nT;
        const Eigen::VectorXd t = pack(truth, spec);

        RlsEstimator rls(spec);
        TrainingWindow window(DAEMON_WINDOW);
        TrainingWindow every(rows.size());
        for (const Observation& o : rows) {
            (void)rls.update(o);
            (void)window.add(o);
            (void)every.add(o);
        }
        CalibrationParams set;
        if (!rls.estimate(set)) {
            std::fprintf(stderr, "calib_rls_nees: run %d: no RLS estimate\n", run);
            return 1;
        }
        const FitReport d = window.report(spec, set, "rls", 0, rls.count());
        FitReport scaled = d;
        const double factor = static_cast<double>(window.size()) / static_cast<double>(rows.size());
        scaled.covariance *= factor;
        scaled.sigma *= std::sqrt(factor);
        const FitReport a = every.report(spec, set, "rls", 0, rls.count());
        auto n = fitNlls(DataSplit{rows, {}, {}}, spec);
        if (d.covariance.rows() != p || a.covariance.rows() != p || !n) {
            std::fprintf(stderr, "calib_rls_nees: run %d: no covariance\n", run);
            return 1;
        }
        (void)inflateForCorrelation(*n, rows);
        const Eigen::VectorXd e = Eigen::VectorXd(pack(set, spec)) - t;
        add(daemonWin, e, d);
        add(scaledWin, e, scaled);
        FitReport own = d;
        own.covariance = rls.covariance() * (d.sigmaInflation * d.sigmaInflation);
        if (own.covariance.rows() != p) {
            std::fprintf(stderr, "calib_rls_nees: run %d: no RLS covariance\n", run);
            return 1;
        }
        own.sigma = own.covariance.diagonal().cwiseMax(0.0).cwiseSqrt();
        add(ownCov, e, own);
        add(allWin, e, a);
        add(nlls, Eigen::VectorXd(n->values) - t, *n);
        tauDaemon += d.sigmaInflation * d.sigmaInflation;
        tauAll += a.sigmaInflation * a.sigmaInflation;
    }
    std::printf(
        "RLS sigma on the correlated-error Monte-Carlo: %d runs of %.0f orbits at 1 s (%zu "
        "samples per run; the daemon's window holds %.0f %% of them), diag model (p = %d)\n\n",
        runs, orbits, rowsSum / static_cast<std::size_t>(runs),
        100.0 * static_cast<double>(DAEMON_WINDOW) /
            (static_cast<double>(rowsSum) / static_cast<double>(runs)),
        p);
    std::printf("| sigma | mean NEES | NEES / p | most runs of one parameter beyond 3 sigma |\n");
    std::printf("|---|---|---|---|\n");
    for (const Tally* tl : {&daemonWin, &scaledWin, &ownCov, &allWin, &nlls}) {
        const double nees = tl->neesSum / tl->runs;
        const int worst = *std::max_element(tl->beyond3.begin(), tl->beyond3.end());
        std::printf("| %s | %.2f | %.2f | %d of %d |\n", tl->name, nees, nees / p, worst, tl->runs);
    }
    std::printf("\nmean tau: newest-8192 window %.2f, every sample %.2f\n", tauDaemon / runs,
                tauAll / runs);
    return 0;
}
