// SPDX-License-Identifier: Apache-2.0
// The cost of magcald's checkpoint() to the thread that calls it (the sample thread): the
// learned set (StateStore::setLearned, the whole params record with a 16-set history) plus the
// estimator blobs (saveEstimators, ~4 KB), on the real file system in the build tree.
//   Inline:   the synchronous store (backgroundWrites = false: two durable writes: temp,
//             fsync, rename, dir fsync)
//   Handover: the background store (encode + swap into the I/O thread's slot), with the I/O
//             thread writing flat out behind it (every hand-over while one is pending coalesces)
//   HandoverNullFs: the hand-over with a file system that does nothing (no I/O behind it)
//   TailControlEncodeOnly: CPU work of the same duration, no store (what scheduling alone gives)
// Each reports the median per iteration from the benchmark and p50/p99/max per call as counters
// (steady_clock around the two calls only). Run: build/<dir>/bench/bench_state_store
// --benchmark_repetitions=5 --benchmark_report_aggregates_only=true (README "State store").
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <random>
#include <vector>

#include "app/bytes.hpp"
#include "app/state_store.hpp"

namespace {

using namespace magcal::daemon;

StoredParameterSet makeSet(std::uint64_t version) {
    StoredParameterSet s;
    s.version = version;
    s.sensorId = 1;
    s.model = "sym";
    s.sigma.assign(12, 0.01);
    s.origin = ParamOrigin::LEARNED;
    s.reason = "online sgd";
    s.activated_unix_s = 1.8e9;
    s.validationRms_nT = 33.0;
    s.created_unix_s = 1.8e9;
    return s;
}

std::vector<EstimatorBlob> blobs() {
    std::mt19937_64 rng(1);
    std::vector<std::uint8_t> sgd(2200);
    std::vector<std::uint8_t> rls(1800);
    for (auto& b : sgd) {
        b = static_cast<std::uint8_t>(rng());
    }
    for (auto& b : rls) {
        b = static_cast<std::uint8_t>(rng());
    }
    return {{"sgd", 2, sgd}, {"rls", 1, rls}};
}

/// Succeeds at everything and does nothing: the hand-over's cost without any I/O behind it.
class NullFileSystem final : public FileSystem {
public:
    magcal::Result<std::vector<std::uint8_t>> readFile(const std::string& path) override {
        return magcal::fail(magcal::ErrorCode::NOT_FOUND, path);
    }
    magcal::Result<void> writeFileSynced(const std::string&,
                                         std::span<const std::uint8_t>) override {
        return {};
    }
    magcal::Result<void> rename(const std::string&, const std::string&) override { return {}; }
    magcal::Result<void> syncDir(const std::string&) override { return {}; }
    magcal::Result<void> makeDirs(const std::string&) override { return {}; }
    magcal::Result<void> remove(const std::string&) override { return {}; }
};

/// p50/p99/max of the per-call times [µs] and the calls over 1 ms (sorts `perCall_us`).
void setPerCallCounters(benchmark::State& state, std::vector<double>& perCall_us) {
    if (perCall_us.empty()) {
        return;
    }
    std::sort(perCall_us.begin(), perCall_us.end());
    state.counters["p50_us"] = perCall_us[perCall_us.size() / 2];
    state.counters["p99_us"] = perCall_us[perCall_us.size() * 99 / 100];
    state.counters["max_us"] = perCall_us.back();
    state.counters["calls_over_1ms"] = static_cast<double>(
        perCall_us.end() - std::upper_bound(perCall_us.begin(), perCall_us.end(), 1000.0));
}

void checkpointCost(benchmark::State& state, bool background, bool nullFs = false) {
    const auto dir = std::filesystem::path(MAGCAL_BINARY_DIR) / "bench-tmp" /
                     (background ? "store-handover" : "store-inline");
    std::filesystem::remove_all(dir);
    PosixFileSystem posix;
    NullFileSystem null;
    FileSystem& fs = nullFs ? static_cast<FileSystem&>(null) : posix;
    StateStore store(fs, {.dir = dir.string(), .historyLen = 16, .backgroundWrites = background});
    store.open();
    StateStore::PolicySnapshot snap;  // a full params record: active + 16 history sets
    snap.active = makeSet(1);
    for (std::uint64_t v = 2; v < 18; ++v) {
        snap.history.push_back(makeSet(v));
    }
    (void)store.replacePolicyState(snap, 0.0);
    const std::vector<EstimatorBlob> est = blobs();
    std::vector<double> perCall_us;
    perCall_us.reserve(1 << 20);
    std::uint64_t v = 100;
    for (auto _ : state) {
        // As app.cpp's checkpoint(): the arguments are built by the caller, then the two calls.
        StoredParameterSet learned = makeSet(++v);
        std::vector<EstimatorBlob> e = est;
        const auto t0 = std::chrono::steady_clock::now();
        const auto a = store.setLearned(std::move(learned), 0.0);
        const auto b = store.saveEstimators(std::move(e), 0.0);
        const auto t1 = std::chrono::steady_clock::now();
        if (!a || !b) {
            state.SkipWithError("state write failed");
            break;
        }
        if (perCall_us.size() < perCall_us.capacity()) {
            perCall_us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
        }
    }
    store.waitForWrites(30.0);
    setPerCallCounters(state, perCall_us);
    if (!nullFs) {
        state.counters["params_bytes"] =
            static_cast<double>(std::filesystem::file_size(dir / "params.bin"));
        state.counters["estimators_bytes"] =
            static_cast<double>(std::filesystem::file_size(dir / "estimators.bin"));
    }
    const auto& p = store.status(RecordId::PARAMS);
    state.counters["params_written"] = static_cast<double>(p.generation);
    state.counters["calls"] = static_cast<double>(perCall_us.size());
    state.counters["params_coalesced"] = static_cast<double>(p.coalescedWrites);
    std::filesystem::remove_all(dir);
}

void BM_CheckpointInline(benchmark::State& state) {
    checkpointCost(state, false);
}
BENCHMARK(BM_CheckpointInline)->Unit(benchmark::kMicrosecond);

void BM_CheckpointHandover(benchmark::State& state) {
    checkpointCost(state, true);
}
BENCHMARK(BM_CheckpointHandover)->Unit(benchmark::kMicrosecond);

void BM_CheckpointHandoverNullFs(benchmark::State& state) {
    checkpointCost(state, true, true);
}
BENCHMARK(BM_CheckpointHandoverNullFs)->Unit(benchmark::kMicrosecond);

// Control for the tail: the same loop timing only CPU work (encode ~240 KB, no lock, no store,
// no I/O thread) that takes about as long as a hand-over, so preemption on the loaded machine
// lands in its timed window about as often. Its p99/max is what scheduling alone gives.
void BM_TailControlEncodeOnly(benchmark::State& state) {
    const std::vector<EstimatorBlob> est = blobs();
    std::vector<std::uint8_t> buf;
    std::vector<double> perCall_us;
    perCall_us.reserve(1 << 20);
    for (auto _ : state) {
        std::vector<EstimatorBlob> e = est;
        const auto t0 = std::chrono::steady_clock::now();
        ByteWriter w(std::move(buf));
        for (int k = 0; k < 60; ++k) {
            for (const auto& b : e) {
                w.str(b.name);
                w.bytes(b.data);
            }
        }
        buf = w.take();
        benchmark::DoNotOptimize(buf.data());
        const auto t1 = std::chrono::steady_clock::now();
        if (perCall_us.size() < perCall_us.capacity()) {
            perCall_us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
        }
    }
    setPerCallCounters(state, perCall_us);
    state.counters["calls"] = static_cast<double>(perCall_us.size());
}
BENCHMARK(BM_TailControlEncodeOnly)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
