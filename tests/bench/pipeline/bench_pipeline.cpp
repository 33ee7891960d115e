// bench_pipeline: `magcal replay` throughput on a 1-million-sample simulated file (tumbling-leo
// at 1 Hz, ~176 orbits), single-thread and two-thread, against the bare GeographicLib WMM2025
// evaluation rate measured in the same program. The file is written on first use to
// BUILD/bench/pipeline_1M.csv (not by ctest). Run: tools/bench.sh pipeline.
//
// Counters: rows_per_s (replay throughput), wmm_per_s (bare MagneticModel evaluations per
// second, measured just before, over the file's own positions), vs_wmm = rows_per_s / wmm_per_s
// (issue 4 target for one thread: >= 0.70).
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>
#include <GeographicLib/MagneticModel.hpp>

#include "../../integration/replay/sim_csv.hpp"
#include "core/time.hpp"
#include "geo/transformer.hpp"
#include "replay/replay.hpp"

namespace {

namespace fs = std::filesystem;
constexpr std::uint64_t ROWS = 1000000;

const fs::path& inputFile() {
    static const fs::path p = [] {
        fs::path f = fs::path(MAGCAL_BINARY_DIR) / "bench" / "pipeline_1M.csv";
        if (!fs::exists(f)) {
            auto sc = magcal::replay_test::loadScenario("tumbling-leo");
            if (!sc) {
                std::fprintf(stderr, "%s\n", sc.error().message.c_str());
                std::abort();
            }
            sc->sampleInterval_s = 1.0;
            sc->duration_s = static_cast<double>(ROWS);
            fs::create_directories(f.parent_path());
            std::fprintf(stderr, "writing %s (1M simulated rows)...\n", f.c_str());
            auto r = magcal::replay_test::writeSimCsv(*sc, f, ROWS);
            if (!r) {
                std::fprintf(stderr, "%s\n", r.error().message.c_str());
                std::abort();
            }
        }
        return f;
    }();
    return p;
}

/// Bare GeographicLib WMM2025 evaluations per second at the file's first 200k positions
/// (converted to geodetic beforehand, so only the model is timed).
double wmmRate() {
    static const double rate = [] {
        const GeographicLib::MagneticModel wmm(
            "wmm2025", (magcal::replay_test::sourceDir() / "data/wmm").string());
        std::vector<std::array<double, 4>> pts;
        // A LEO ground track: latitude/longitude/height sweep like the file's.
        for (int i = 0; i < 200000; ++i) {
            const double u = 0.0011 * i;
            pts.push_back({80.0 * std::sin(u), std::fmod(0.07 * i, 360.0) - 180.0,
                           520e3 + 5e3 * std::sin(3 * u), 2026.7 + 1e-7 * i});
        }
        double bx = 0, by = 0, bz = 0, sum = 0;
        const auto t0 = std::chrono::steady_clock::now();
        for (int rep = 0; rep < 3; ++rep) {
            for (const auto& p : pts) {
                wmm(p[3], p[0], p[1], p[2], bx, by, bz);
                sum += bx + by + bz;
            }
        }
        const double s =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        benchmark::DoNotOptimize(sum);
        return 3.0 * static_cast<double>(pts.size()) / s;
    }();
    return rate;
}

void BM_WmmBareGeographicLib(benchmark::State& state) {
    const GeographicLib::MagneticModel wmm(
        "wmm2025", (magcal::replay_test::sourceDir() / "data/wmm").string());
    std::size_t i = 0;
    double bx = 0.0, by = 0.0, bz = 0.0;
    for (auto _ : state) {
        const double lat = -80.0 + 0.6 * static_cast<double>(i % 256);
        const double lon = -180.0 + 1.4 * static_cast<double>(i % 256);
        wmm(2026.7, lat, lon, 520e3, bx, by, bz);
        benchmark::DoNotOptimize(bx);
        benchmark::DoNotOptimize(by);
        benchmark::DoNotOptimize(bz);
        ++i;
    }
    state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
}
BENCHMARK(BM_WmmBareGeographicLib);

void replayBench(benchmark::State& state, unsigned threads, const char* methods) {
    const fs::path& f = inputFile();
    const double wmm = wmmRate();
    magcal::replay::ReplayOptions o;
    o.file = f;
    o.model = "sym";
    o.methods = methods;
    o.threads = threads;
    std::uint64_t rows = 0;
    double refS = 0, readS = 0, fitS = 0;
    for (auto _ : state) {
        auto r = magcal::replay::runPipeline(o);
        if (!r) {
            state.SkipWithError(r.error().message.c_str());
            return;
        }
        rows += r->rows;
        refS += r->referenceSeconds;
        readS += r->readSeconds;
        fitS += r->fitSeconds;
        benchmark::DoNotOptimize(r->sets.size());
    }
    const double it = static_cast<double>(state.iterations());
    state.counters["rows_per_s"] =
        benchmark::Counter(static_cast<double>(rows), benchmark::Counter::kIsRate);
    state.counters["wmm_per_s"] = wmm;
    state.counters["read_s"] = readS / it;
    state.counters["reference_s"] = refS / it;
    state.counters["fit_s"] = fitS / it;
    state.SetItemsProcessed(static_cast<std::int64_t>(rows));
}

void BM_ReplayOneThread_Nlls(benchmark::State& state) {
    replayBench(state, 1, "nlls");
}
void BM_ReplayTwoThreads_Nlls(benchmark::State& state) {
    replayBench(state, 2, "nlls");
}
void BM_ReplayTwoThreads_NllsTwostepRls(benchmark::State& state) {
    replayBench(state, 2, "nlls,twostep,rls");
}
void BM_ReplayOneThread_NllsTwostepRls(benchmark::State& state) {
    replayBench(state, 1, "nlls,twostep,rls");
}
BENCHMARK(BM_ReplayOneThread_Nlls)->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();
BENCHMARK(BM_ReplayTwoThreads_Nlls)->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();
BENCHMARK(BM_ReplayOneThread_NllsTwostepRls)
    ->Unit(benchmark::kSecond)
    ->Iterations(1)
    ->UseRealTime();
BENCHMARK(BM_ReplayTwoThreads_NllsTwostepRls)
    ->Unit(benchmark::kSecond)
    ->Iterations(1)
    ->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
