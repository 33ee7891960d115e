// SPDX-License-Identifier: Apache-2.0
// Costs of the daemon foundations: the per-sample orbit query (must be small next to the
// ~2.4 µs WMM evaluation), the watchdog decision, CRC-32, a durable state-store write and a
// config parse (start-up/SIGHUP only).
#include <benchmark/benchmark.h>

#include <cmath>
#include <filesystem>
#include <vector>

#include "app/config.hpp"
#include "app/crc32.hpp"
#include "app/health.hpp"
#include "app/orbit_buffer.hpp"
#include "app/state_store.hpp"

namespace {

using namespace magcal::daemon;

constexpr double T0 = 1'797'206'400.0;

OrbitState circular(double t) {
    const double r = 6'878'137.0;
    const double n = std::sqrt(3.986004418e14 / (r * r * r));
    const double u = n * (t - T0);
    OrbitState s;
    s.t_unix_s = t;
    s.pos_m = {r * std::cos(u), r * std::sin(u) * 0.13, r * std::sin(u) * 0.99};
    s.vel_m_s = {-r * n * std::sin(u), r * n * std::cos(u) * 0.13, r * n * std::cos(u) * 0.99};
    return s;
}

OrbitBuffer filled() {
    OrbitBuffer buf(64, 10.0, 120.0);
    for (int k = 0; k < 64; ++k) {
        buf.push(circular(T0 + k));  // 1 Hz orbit topic
    }
    return buf;
}

void BM_OrbitBufferInterpolate(benchmark::State& state) {
    const OrbitBuffer buf = filled();
    double t = T0 + 0.5;
    OrbitState out;
    for (auto _ : state) {
        benchmark::DoNotOptimize(buf.at(t, out));
        benchmark::DoNotOptimize(out);
        t += 0.013;  // 75 Hz samples
        if (t > T0 + 62.0) {
            t = T0 + 0.5;
        }
    }
}
BENCHMARK(BM_OrbitBufferInterpolate);

void BM_OrbitBufferExtrapolate(benchmark::State& state) {
    const OrbitBuffer buf = filled();
    OrbitState out;
    double dt = 0.0;
    for (auto _ : state) {
        benchmark::DoNotOptimize(buf.at(T0 + 63.0 + dt, out));
        benchmark::DoNotOptimize(out);
        dt = dt > 9.0 ? 0.0 : dt + 0.013;
    }
}
BENCHMARK(BM_OrbitBufferExtrapolate);

void BM_OrbitBufferPush(benchmark::State& state) {
    OrbitBuffer buf(64, 10.0, 120.0);
    std::vector<OrbitState> states;
    for (int k = 0; k < 1024; ++k) {
        states.push_back(circular(T0 + k));
    }
    std::size_t i = 0;
    double offset = 0;
    for (auto _ : state) {
        OrbitState s = states[i];
        s.t_unix_s += offset;
        benchmark::DoNotOptimize(buf.push(s));
        if (++i == states.size()) {
            i = 0;
            offset += 2048.0;
        }
    }
}
BENCHMARK(BM_OrbitBufferPush);

void BM_WatchdogOnSample(benchmark::State& state) {
    WatchdogPolicy policy(2'000'000, 0.5);
    double t = 0;
    for (auto _ : state) {
        benchmark::DoNotOptimize(policy.onSample(t));
        t += 0.01;
    }
}
BENCHMARK(BM_WatchdogOnSample);

void BM_Crc32(benchmark::State& state) {
    std::vector<std::uint8_t> data(static_cast<std::size_t>(state.range(0)), 0x5A);
    for (auto _ : state) {
        benchmark::DoNotOptimize(crc32(data));
    }
    state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) * state.range(0));
}
BENCHMARK(BM_Crc32)->Arg(4096)->Arg(65536);

void BM_StateStoreActivateDurable(benchmark::State& state) {
    // temp file + fsync + 2 renames + directory fsync: the cost of one checkpoint
    const auto dir = std::filesystem::path(MAGCAL_BINARY_DIR) / "bench-tmp" / "state";
    std::filesystem::remove_all(dir);
    PosixFileSystem fs;
    // Inline writes: this measures the durable write itself (the I/O thread's work), not the
    // hand-over (bench_state_store measures that).
    StateStore store(fs, {.dir = dir.string(), .historyLen = 16, .backgroundWrites = false});
    store.open();
    StoredParameterSet set;
    set.model = "diag";
    set.reason = "benchmark";
    std::uint64_t v = 0;
    for (auto _ : state) {
        set.version = ++v;
        if (!store.activate(set, 0.0)) {
            state.SkipWithError("write failed");
            break;
        }
    }
    std::filesystem::remove_all(dir);
}
BENCHMARK(BM_StateStoreActivateDurable)->Unit(benchmark::kMicrosecond);

void BM_ConfigParseFullDump(benchmark::State& state) {
    const std::string text = dumpConfig(defaultConfig());
    for (auto _ : state) {
        auto r = parseConfig(text, "bench.toml");
        benchmark::DoNotOptimize(r);
    }
}
BENCHMARK(BM_ConfigParseFullDump)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
