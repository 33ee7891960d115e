// bench_pipeline: `magcal replay` throughput on a 1-million-sample simulated file (tumbling-leo
// at 1 Hz, ~176 orbits), single-thread and two-thread, against the bare GeographicLib WMM2025
// evaluation rate measured in the same program. The file is written on first use to
// BUILD/bench/pipeline_1M.csv (not by ctest). Run: tools/bench.sh pipeline.
//
// Counters: vs_wmm_cpu / vs_wmm_wall = replay rows/s over bare GeographicLib::MagneticModel
// evaluations/s, both measured in the same iteration over the same file's points (the
// requirement for one thread: >= 0.70); speedup = 2-thread over 1-thread wall rate. Run with
//   build/DIR/bench/bench_pipeline --benchmark_repetitions=3 --benchmark_report_aggregates_only
// and quote the medians.
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>
#include <GeographicLib/MagneticModel.hpp>

#include "../../integration/replay/sim_csv.hpp"
#include "core/time.hpp"
#include "field/one_pass_sum.hpp"
#include "geo/geodetic.hpp"
#include "geo/transformer.hpp"
#include "replay/replay.hpp"
#include "telemetry/telemetry_csv.hpp"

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

double cpuNow_s() {
    timespec ts{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}
double wallNow_s() {
    return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch())
        .count();
}

/// The file's own points as the bare model takes them: (decimal year, lat, lon, height), from
/// its GCRS positions through the cached transformer. Computed once, never timed.
const std::vector<std::array<double, 4>>& filePoints() {
    static const std::vector<std::array<double, 4>> pts = [] {
        std::vector<std::array<double, 4>> out;
        auto reader = magcal::telemetry::CsvReader::open(inputFile(), {});
        if (!reader) {
            std::fprintf(stderr, "%s\n", reader.error().message.c_str());
            std::abort();
        }
        magcal::geo::FrameTransformer ft;
        magcal::telemetry::Sample s;
        out.reserve(ROWS);
        while (true) {
            auto got = reader->next(s);
            if (!got || !*got) {
                break;
            }
            auto g = ft.toGeodetic(magcal::geo::PositionFrame::GCRS, s.t_unix_s,
                                   Eigen::Vector3d(s.pos[0], s.pos[1], s.pos[2]));
            auto y = magcal::time::decimalYear(s.t_unix_s);
            if (g && y) {
                out.push_back({*y, g->lat_deg, g->lon_deg, g->alt_m});
            }
        }
        return out;
    }();
    return pts;
}

struct Rates {
    double cpu_per_s{0.0}, wall_per_s{0.0};
};

/// One pass of the bare GeographicLib::MagneticModel (WMM2025, the model the replay picks for
/// the file's dates) over every point of the file: the baseline of the 0.70 requirement.
Rates bareWmmPass() {
    static const GeographicLib::MagneticModel wmm(
        "wmm2025", (magcal::replay_test::sourceDir() / "data/wmm").string());
    const auto& pts = filePoints();
    double bx = 0, by = 0, bz = 0, sum = 0;
    const double c0 = cpuNow_s(), w0 = wallNow_s();
    for (const auto& p : pts) {
        wmm(p[0], p[1], p[2], p[3], bx, by, bz);
        sum += bx + by + bz;
    }
    const double c = cpuNow_s() - c0, w = wallNow_s() - w0;
    benchmark::DoNotOptimize(sum);
    const auto n = static_cast<double>(pts.size());
    return {n / c, n / w};
}

/// The same points in ITRS [m] (from the geodetic ones, never timed).
const std::vector<std::array<double, 4>>& fileItrsPoints() {
    static const std::vector<std::array<double, 4>> pts = [] {
        std::vector<std::array<double, 4>> out;
        out.reserve(filePoints().size());
        for (const auto& p : filePoints()) {
            const auto x = magcal::geo::geodeticToItrs({p[1], p[2], p[3]});
            if (x) {
                out.push_back({p[0], x->x(), x->y(), x->z()});
            }
        }
        return out;
    }();
    return pts;
}

/// The two other bare evaluations, over the ITRS points: MagneticModel::FieldGeocentric (two
/// sums, no geodetic conversion) and lib/field's OnePassSum (GeographicLib's SphericalEngine in
/// one pass over main + t·SV, what the replay's magnitudeAtItrs runs).
Rates geocentricPass(bool onePass) {
    static const auto dir = magcal::replay_test::sourceDir() / "data/wmm";
    static const GeographicLib::MagneticModel wmm("wmm2025", dir.string());
    static const auto sum = [] {
        auto s = magcal::field::OnePassSum::load(dir, "wmm2025");
        if (!s) {
            std::fprintf(stderr, "%s\n", s.error().message.c_str());
            std::abort();
        }
        return std::move(*s);
    }();
    const auto& pts = fileItrsPoints();
    double bx = 0, by = 0, bz = 0, bxt = 0, byt = 0, bzt = 0, acc = 0;
    const double c0 = cpuNow_s(), w0 = wallNow_s();
    if (onePass) {
        for (const auto& p : pts) {
            sum.fieldGeocentric(p[0], p[1], p[2], p[3], bx, by, bz);
            acc += bx + by + bz;
        }
    } else {
        for (const auto& p : pts) {
            wmm.FieldGeocentric(p[0], p[1], p[2], p[3], bx, by, bz, bxt, byt, bzt);
            acc += bx + by + bz;
        }
    }
    const double c = cpuNow_s() - c0, w = wallNow_s() - w0;
    benchmark::DoNotOptimize(acc);
    const auto n = static_cast<double>(pts.size());
    return {n / c, n / w};
}

/// One whole replay (read, reference, screen incl. the second pass, split, fit, figures).
Rates replayPass(unsigned threads, const char* methods, std::uint64_t& rows) {
    magcal::replay::ReplayOptions o;
    o.file = inputFile();
    o.model = "sym";
    o.methods = methods;
    o.threads = threads;
    const double c0 = cpuNow_s(), w0 = wallNow_s();
    auto r = magcal::replay::runPipeline(o);
    const double c = cpuNow_s() - c0, w = wallNow_s() - w0;
    if (!r) {
        std::fprintf(stderr, "%s\n", r.error().message.c_str());
        std::abort();
    }
    rows = r->rows;
    const auto n = static_cast<double>(r->rows);
    return {n / c, n / w};
}

/// The single-thread requirement: replay rows/s over bare WMM evaluations/s, both measured
/// in the same iteration on the same 1M-row file (so machine load hits both alike).
/// vs_wmm_cpu uses process CPU time (the meaningful figure on a shared machine), vs_wmm_wall
/// the wall time.
///
/// Two more baselines in the same iteration, so the share of the replay beyond the reference
/// evaluation stays visible: geocentric_cpu_per_s = MagneticModel::FieldGeocentric (two sums),
/// onepass_cpu_per_s = OnePassSum (the one-pass sum the replay uses); vs_onepass_cpu = replay
/// rows/s over one-pass evaluations/s, i.e. 1 − (everything but the sum's share of the time).
void BM_ReplayVsBareWmm_OneThread_Nlls(benchmark::State& state) {
    fileItrsPoints();
    double bareC = 0, bareW = 0, repC = 0, repW = 0, geoC = 0, oneC = 0;
    for (auto _ : state) {
        const Rates bare = bareWmmPass();
        geoC += geocentricPass(false).cpu_per_s;
        oneC += geocentricPass(true).cpu_per_s;
        std::uint64_t rows = 0;
        const Rates rep = replayPass(1, "nlls", rows);
        bareC += bare.cpu_per_s;
        bareW += bare.wall_per_s;
        repC += rep.cpu_per_s;
        repW += rep.wall_per_s;
    }
    state.counters["geocentric_cpu_per_s"] = geoC / static_cast<double>(state.iterations());
    state.counters["onepass_cpu_per_s"] = oneC / static_cast<double>(state.iterations());
    state.counters["vs_onepass_cpu"] = repC / oneC;
    const double it = static_cast<double>(state.iterations());
    state.counters["wmm_cpu_per_s"] = bareC / it;
    state.counters["replay_cpu_per_s"] = repC / it;
    state.counters["vs_wmm_cpu"] = repC / bareC;
    state.counters["wmm_wall_per_s"] = bareW / it;
    state.counters["replay_wall_per_s"] = repW / it;
    state.counters["vs_wmm_wall"] = repW / bareW;
}
BENCHMARK(BM_ReplayVsBareWmm_OneThread_Nlls)
    ->Unit(benchmark::kSecond)
    ->Iterations(1)
    ->UseRealTime();

/// The single-thread replay alone (no bare pass, no point conversion): the profile target,
/// e.g. `perf record -g build/DIR/bench/bench_pipeline --benchmark_filter=ReplayOnly`.
void BM_ReplayOnly_OneThread_Nlls(benchmark::State& state) {
    double repC = 0, readS = 0, refS = 0, fitS = 0, iters = 0, tau = 0;
    for (auto _ : state) {
        magcal::replay::ReplayOptions o;
        o.file = inputFile();
        o.model = "sym";
        o.methods = "nlls";
        o.threads = 1;
        const double c0 = cpuNow_s();
        auto r = magcal::replay::runPipeline(o);
        const double c = cpuNow_s() - c0;
        if (!r) {
            std::fprintf(stderr, "%s\n", r.error().message.c_str());
            std::abort();
        }
        repC += static_cast<double>(r->rows) / c;
        readS += r->readSeconds;
        refS += r->referenceSeconds;
        fitS += r->fitSeconds;
        for (const auto& set : r->sets) {
            if (set.fit) {
                iters += set.fit->iterations;
                tau += set.sigmaInflation * set.sigmaInflation;
            }
        }
    }
    const double it = static_cast<double>(state.iterations());
    state.counters["replay_cpu_per_s"] = repC / it;
    // wall seconds of the stages (ReplayResult): read+screen, reference, fits
    state.counters["read_screen_s"] = readS / it;
    state.counters["reference_s"] = refS / it;
    state.counters["fit_s"] = fitS / it;
    state.counters["nlls_iterations"] = iters / it;
    // autocorrelation time of the training residuals (the lags the replay sums)
    state.counters["nlls_tau"] = tau / it;
}
BENCHMARK(BM_ReplayOnly_OneThread_Nlls)->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();

/// "Both cores": the same replay with 1 and 2 threads in one iteration; speedup = wall(1) /
/// wall(2). The reference evaluation runs on the threads, and so do the fits (one method per
/// thread) when there are several.
void twoThreadBench(benchmark::State& state, const char* methods) {
    double w1 = 0, w2 = 0;
    for (auto _ : state) {
        std::uint64_t rows = 0;
        const Rates one = replayPass(1, methods, rows);
        const Rates two = replayPass(2, methods, rows);
        w1 += one.wall_per_s;
        w2 += two.wall_per_s;
    }
    const double it = static_cast<double>(state.iterations());
    state.counters["rows_per_s_1thread"] = w1 / it;
    state.counters["rows_per_s_2threads"] = w2 / it;
    state.counters["speedup"] = w2 / w1;
}
void BM_ReplayThreads_Nlls(benchmark::State& state) {
    twoThreadBench(state, "nlls");
}
void BM_ReplayThreads_NllsTwostepRls(benchmark::State& state) {
    twoThreadBench(state, "nlls,twostep,rls");
}
BENCHMARK(BM_ReplayThreads_Nlls)->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();
BENCHMARK(BM_ReplayThreads_NllsTwostepRls)->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
