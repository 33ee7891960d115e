// SPDX-License-Identifier: Apache-2.0
// Costs of the daemon foundations: the per-sample orbit query (must be small next to the
// ~2.4 µs WMM evaluation), the watchdog decision, CRC-32, a durable state-store write and a
// config parse (start-up/SIGHUP only); and the timing side of the DRDY source's spin
// (realtime.spin_us): samples missed while spinning, beside the preemptions of the same run.
#include <benchmark/benchmark.h>

#include <sys/resource.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <vector>

#include "app/config.hpp"
#include "app/crc32.hpp"
#include "app/health.hpp"
#include "app/orbit_buffer.hpp"
#include "app/rm3100_source.hpp"
#include "app/state_store.hpp"
#include "rm3100/emulator_monotonic_line.hpp"
#include "rm3100/rm3100_emulator.hpp"

namespace {

using namespace magcal::daemon;
namespace rm3100 = magcal::rm3100;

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

/// 0.3 s of the emulated RM3100 at ~285 Hz (TMRC 0x93, CC 100) read through Rm3100Source with
/// a 0.3 ms spin before each expected edge. A sample is missed when the chip completes the next
/// conversion before the last one was read: spinning must not cause that, preemption (a busy
/// machine, a descheduled vCPU) can. Counters per run: samples, missed, involuntary context
/// switches of this thread (a descheduled vCPU does not show up there).
void BM_Rm3100SourceSpinMissedSamples(benchmark::State& state) {
    rm3100::Rm3100Config dc;
    dc.mode = rm3100::Mode::CONTINUOUS;
    dc.cycleCount = 100;
    dc.tmrc = 0x93;
    dc.maxConsecutiveFailures = 3;
    double samples = 0, missed = 0, preempted = 0;
    for (auto _ : state) {
        state.PauseTiming();
        rm3100::EmulatorConfig ec;
        ec.timeMode = rm3100::TimeMode::REAL_TIME;
        ec.noise_nT = 0.0;
        auto emu = rm3100::Rm3100Emulator::create(ec, [](double) -> rm3100::Field3 {
            return {20000.0, -5000.0, 30000.0};
        });
        if (!emu) {
            state.SkipWithError(emu.error().message.c_str());
            break;
        }
        auto line = rm3100::EmulatorMonotonicLine::create(**emu);
        if (!line) {
            state.SkipWithError(line.error().message.c_str());
            break;
        }
        auto src = Rm3100Source::create(**line, **line, dc, "bench emulator");
        if (!src) {
            state.SkipWithError(src.error().message.c_str());
            break;
        }
        (*src)->setSpin(static_cast<std::int64_t>(state.range(0)) * 1000);
        state.ResumeTiming();
        rusage before{};
        ::getrusage(RUSAGE_THREAD, &before);
        SampleInput in;
        const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(300);
        while (std::chrono::steady_clock::now() < end) {
            if ((*src)->nextWithin(in, 20'000'000, -1) == Rm3100Source::Next::SAMPLE) {
                samples += 1;
            }
        }
        rusage after{};
        ::getrusage(RUSAGE_THREAD, &after);
        missed += static_cast<double>((*src)->device().health().missedSamples);
        preempted += static_cast<double>(after.ru_nivcsw - before.ru_nivcsw);
    }
    state.counters["samples"] = benchmark::Counter(samples, benchmark::Counter::kAvgIterations);
    state.counters["missed"] = benchmark::Counter(missed, benchmark::Counter::kAvgIterations);
    state.counters["preempted"] = benchmark::Counter(preempted, benchmark::Counter::kAvgIterations);
}
BENCHMARK(BM_Rm3100SourceSpinMissedSamples)
    ->Arg(0)
    ->Arg(300)
    ->ArgName("spin_us")
    ->Iterations(3)
    ->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
