// bench_calib: per-update cost of the streaming estimators (target < 250 ns, i.e. 10% of one
// WMM evaluation) and batch NLLS on 100k samples. Run: tools/bench.sh calib
#include <random>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>

#include "../../unit/calib/synthetic.hpp"
#include "calib/calib.hpp"
#include "calib/covariance_model.hpp"

namespace {
using namespace magcal::calib;

std::vector<Observation> makeData(std::size_t n, ModelSpec spec, std::uint8_t hk = 0) {
    std::mt19937_64 rng(1);
    test::SynthConfig cfg;
    cfg.n = n;
    cfg.hkCount = hk;
    return test::synthesize(test::standardTruth(spec), cfg, rng);
}

void BM_SgdStreamUpdate(benchmark::State& state) {
    const ModelSpec spec{static_cast<ModelKind>(state.range(0)), 0};
    const auto data = makeData(4096, spec);
    SgdStream s(spec, sgdPresetB25S0().stream);
    std::size_t i = 0;
    for (auto _ : state) {
        benchmark::DoNotOptimize(s.update(data[i++ & 4095]));
    }
    state.SetLabel(toString(spec.kind));
    state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_SgdStreamUpdate)->Arg(0)->Arg(1)->Arg(2);

void BM_SgdPreStreamUpdate(benchmark::State& state) {
    const ModelSpec spec{static_cast<ModelKind>(state.range(0)), 0};
    const auto data = makeData(4096, spec);
    SgdStream s(spec, sgdPresetPre().stream);
    std::size_t i = 0;
    for (auto _ : state) {
        benchmark::DoNotOptimize(s.update(data[i++ & 4095]));
    }
    state.SetLabel(toString(spec.kind));
}
BENCHMARK(BM_SgdPreStreamUpdate)->Arg(1)->Arg(2);

void BM_RlsUpdate(benchmark::State& state) {
    const ModelSpec spec{static_cast<ModelKind>(state.range(0)), 0};
    const auto data = makeData(4096, spec);
    RlsEstimator r(spec);
    std::size_t i = 0;
    for (auto _ : state) {
        benchmark::DoNotOptimize(r.update(data[i++ & 4095]));
    }
    state.SetLabel(toString(spec.kind));
}
BENCHMARK(BM_RlsUpdate)->Arg(0)->Arg(1)->Arg(2);

// The daemon's per-sample covariance of B_C (magcal/calibrated.covariance_S_nT2): J Σθ Jᵀ +
// σ_s² M Mᵀ with a preallocated Σθ, as SamplePipeline::process calls it. Arg: model kind, hk.
void BM_CalibratedCovariance(benchmark::State& state) {
    const ModelSpec spec{static_cast<ModelKind>(state.range(0)),
                         static_cast<std::uint8_t>(state.range(1))};
    const auto data = makeData(4096, spec, spec.hkCount);
    const int p = paramCount(spec);
    const Eigen::MatrixXd cov = Eigen::MatrixXd::Identity(p, p) * 1e-6;
    const CalibrationParams set = test::standardTruth(spec);
    std::size_t i = 0;
    for (auto _ : state) {
        benchmark::DoNotOptimize(calibratedCovariance(spec, set, cov, data[i++ & 4095]));
    }
    state.SetLabel(std::string(toString(spec.kind)) + (spec.hkCount > 0 ? "+hk" : ""));
}
BENCHMARK(BM_CalibratedCovariance)->Args({0, 0})->Args({1, 0})->Args({2, 0})->Args({2, 2});

// The same with the work moved to the set's activation (CalibratedCovarianceModel::at), as
// the daemon runs it per sample.
void BM_CalibratedCovarianceModel(benchmark::State& state) {
    const ModelSpec spec{static_cast<ModelKind>(state.range(0)),
                         static_cast<std::uint8_t>(state.range(1))};
    const auto data = makeData(4096, spec, spec.hkCount);
    const int p = paramCount(spec);
    const Eigen::MatrixXd cov = Eigen::MatrixXd::Identity(p, p) * 1e-6;
    CalibratedCovarianceModel model;
    model.set(spec, test::standardTruth(spec), cov);
    std::size_t i = 0;
    for (auto _ : state) {
        benchmark::DoNotOptimize(model.at(data[i++ & 4095]));
    }
    state.SetLabel(std::string(toString(spec.kind)) + (spec.hkCount > 0 ? "+hk" : ""));
}
BENCHMARK(BM_CalibratedCovarianceModel)->Args({0, 0})->Args({1, 0})->Args({2, 0})->Args({2, 2});

void BM_RlsEstimate(benchmark::State& state) {
    const ModelSpec spec{ModelKind::SYM, 0};
    const auto data = makeData(4096, spec);
    RlsEstimator r(spec);
    for (const auto& o : data) {
        r.update(o);
    }
    CalibrationParams p;
    for (auto _ : state) {
        benchmark::DoNotOptimize(r.estimate(p));
    }
}
BENCHMARK(BM_RlsEstimate);

void BM_ScreeningCheck(benchmark::State& state) {
    const auto data = makeData(4096, ModelSpec{});
    Screening s;
    CalibrationParams p;
    std::size_t i = 0;
    ScreenInput in;
    for (auto _ : state) {
        in.obs = data[i++ & 4095];
        benchmark::DoNotOptimize(s.check(in, p));
    }
}
BENCHMARK(BM_ScreeningCheck);

void BM_Nlls100k(benchmark::State& state) {
    const ModelSpec spec{static_cast<ModelKind>(state.range(0)), 0};
    const auto data = makeData(100000, spec);
    int iterations = 0;
    for (auto _ : state) {
        auto rep = fitNlls(DataSplit{data, {}, {}}, spec);
        iterations = rep ? rep->iterations : -1;
        benchmark::DoNotOptimize(rep);
    }
    state.counters["lm_iterations"] = iterations;
    state.SetLabel(toString(spec.kind));
}
BENCHMARK(BM_Nlls100k)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

void BM_TwoStep100k(benchmark::State& state) {
    const ModelSpec spec{ModelKind::SYM, 0};
    const auto data = makeData(100000, spec);
    int iterations = 0;
    for (auto _ : state) {
        auto rep = fitTwoStep(DataSplit{data, {}, {}}, spec);
        iterations = rep ? rep->iterations : -1;
        benchmark::DoNotOptimize(rep);
    }
    state.counters["gn_iterations"] = iterations;
}
BENCHMARK(BM_TwoStep100k)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
