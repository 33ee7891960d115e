// calib_accuracy_table: RMS parameter error ÷ Cramér–Rao bound for every estimator × model on
// the standard synthetic case (tumbling through a 24–48 µT dipole-like field, 15 nT sensor
// noise, N = 2000 train + 500 validation, standard truth of tests/unit/calib/synthetic.hpp).
// Prints a Markdown table (recorded in tests/bench/RESULTS.md). Deterministic (fixed seeds).
//   cmake --build build/<dir> --target calib_accuracy_table
//   build/<dir>/tests/bench/calib/calib_accuracy_table [runs=50]
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "../../unit/calib/synthetic.hpp"
#include "calib/calib.hpp"
#include "calib/ekf.hpp"

using namespace magcal::calib;
using magcal::Result;

namespace {
using Fit = std::function<Result<FitReport>(const DataSplit&, ModelSpec, std::mt19937_64&)>;

SgdConfig tunedPaperSgd() {
    // Plain (unpreconditioned) paper SGD with rates from a grid search on this case, decay
    // and iterate averaging: the best the paper's update can do here.
    SgdConfig c = sgdPresetB25S0();
    c.stream.gainLearningRate = 1e-10;
    c.stream.biasLearningRate = 0.1;
    c.stream.batchSize = 10;
    c.epochs = 60;
    c.lrDecay = 0.1;
    c.averageEpochs = 30;
    c.name = "sgd";
    return c;
}
}  // namespace

int main(int argc, char** argv) {
    const int runs = argc > 1 ? std::atoi(argv[1]) : 50;
    const std::vector<std::pair<std::string, Fit>> methods = {
        {"nlls", [](const DataSplit& s, ModelSpec m, std::mt19937_64&) { return fitNlls(s, m); }},
        {"twostep",
         [](const DataSplit& s, ModelSpec m, std::mt19937_64&) { return fitTwoStep(s, m); }},
        {"rls", [](const DataSplit& s, ModelSpec m, std::mt19937_64&) { return fitRls(s, m); }},
        {"ekf (Q = 0)",
         [](const DataSplit& s, ModelSpec m, std::mt19937_64&) {
             return fitEkf(s, m, EkfConfig::constantParameters());
         }},
        {"ekf (default Q)",
         [](const DataSplit& s, ModelSpec m, std::mt19937_64&) { return fitEkf(s, m); }},
        {"sgd-pre", [](const DataSplit& s, ModelSpec m,
                       std::mt19937_64& r) { return fitSgd(s, m, sgdPresetPre(), r); }},
        {"sgd (tuned, decay+avg)",
         [](const DataSplit& s, ModelSpec m, std::mt19937_64& r) {
             return fitSgd(s, m, tunedPaperSgd(), r);
         }},
        {"sgd-b25s0 (paper)", [](const DataSplit& s, ModelSpec m,
                                 std::mt19937_64& r) { return fitSgd(s, m, sgdPresetB25S0(), r); }},
    };
    std::printf(
        "RMS parameter error / sqrt(CRLB), %d Monte-Carlo runs, N = 2000 train (+500 "
        "val for sgd checkpoints), sigma_s = 15 nT, sigma_ref = 0\n\n",
        runs);
    std::printf(
        "| estimator | model | max ratio | mean ratio | worst parameter | mean held-out "
        "RMS / floor |\n|---|---|---|---|---|---|\n");
    for (const auto& [name, fit] : methods) {
        for (ModelKind kind : {ModelKind::BIAS, ModelKind::DIAG, ModelKind::SYM}) {
            const ModelSpec spec{kind, 0};
            const CalibrationParams truth = test::standardTruth(spec);
            const ParamVec t = pack(truth, spec);
            const int p = paramCount(spec);
            std::vector<double> sumSq(static_cast<std::size_t>(p), 0.0);
            std::vector<double> crlb(static_cast<std::size_t>(p), 0.0);
            double floorRatio = 0.0;
            std::mt19937_64 rng(1234);  // the same data for every estimator
            std::mt19937_64 fitRng(99);
            test::SynthConfig cfg;
            cfg.n = 3000;
            bool failed = false;
            for (int run = 0; run < runs && !failed; ++run) {
                const auto data = test::synthesize(truth, cfg, rng);
                const std::span<const Observation> all(data);
                const DataSplit split{all.subspan(0, 2000), all.subspan(2000, 500),
                                      all.subspan(2500)};
                auto rep = fit(split, spec, fitRng);
                auto bound = cramerRaoBound(split.train, spec, truth, 15.0, 0.0);
                if (!rep || !bound) {
                    std::printf("| %s | %s | failed: %s | | | |\n", name.c_str(), toString(kind),
                                rep ? bound.error().message.c_str() : rep.error().message.c_str());
                    failed = true;
                    break;
                }
                for (int i = 0; i < p; ++i) {
                    const double e = rep->values(i) - t(i);
                    sumSq[static_cast<std::size_t>(i)] += e * e;
                    crlb[static_cast<std::size_t>(i)] += (*bound)(i, i);
                }
                double f2 = 0.0;
                Linearisation lin;
                for (const Observation& o : split.test) {
                    linearise(spec, truth, o, lin);
                    f2 += lin.variance_nT2;
                }
                floorRatio += rep->test.rms_nT / std::sqrt(f2 / 500.0);
            }
            if (failed) {
                continue;
            }
            double mx = 0.0, mean = 0.0;
            int worst = 0;
            for (int i = 0; i < p; ++i) {
                const double r = std::sqrt(sumSq[static_cast<std::size_t>(i)] /
                                           crlb[static_cast<std::size_t>(i)]);
                mean += r / p;
                if (r > mx) {
                    mx = r;
                    worst = i;
                }
            }
            std::printf("| %s | %s | %.2f | %.2f | %s | %.3f |\n", name.c_str(), toString(kind), mx,
                        mean, paramNames(spec)[static_cast<std::size_t>(worst)].c_str(),
                        floorRatio / runs);
        }
    }
    return 0;
}
