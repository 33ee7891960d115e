// SPDX-License-Identifier: MIT
// Telemetry CSV throughput (rows/s) on a 1-million-row simulated file, and the simulator's cost
// per sample. Run with tools/bench.sh telemetry (Release, medians).
#include <benchmark/benchmark.h>

#include <filesystem>
#include <random>
#include <string>

#include "sim/scenario.hpp"
#include "sim/simulator.hpp"
#include "telemetry/telemetry_csv.hpp"

namespace {

namespace fs = std::filesystem;
using namespace magcal;

constexpr std::uint64_t ROWS = 1000000;

const char* SCENARIO =
    "[scenario]\nname = \"bench\"\nepoch = \"2026-06-01T00:00:00Z\"\n"
    "duration_s = 1000000\nsample_interval_s = 1.0\n"
    "[orbit]\naltitude_km = 500\nsun_synchronous = true\n"
    "[field]\ntruth_model = \"dipole\"\n"
    "[spacecraft]\ngain = [0.8151, 0.8836, 0.8649]\nbias_nT = [34616.5, -5968.1, -133.0]\n"
    "[housekeeping.payload]\ncurrent_a = 0.6\nperiod_s = 17280\nduration_s = 900\n"
    "[output.onboard]\ngain = [0.84, 0.79, 0.81]\nbias_nT = [35766.7, -5601.3, 1037.5]\n";

/// Writes the simulated file once per process (brmm-like columns: t, eci, mag, payload, eclipse).
fs::path benchFile(telemetry::TimeColumn time) {
    const fs::path dir = fs::path(MAGCAL_BINARY_DIR) / "bench-data";
    const fs::path p =
        dir / (time == telemetry::TimeColumn::UNIX_S ? "telemetry-1M.csv" : "telemetry-1M-iso.csv");
    if (fs::exists(p)) {
        return p;
    }
    fs::create_directories(dir);
    auto sc = sim::parseScenario(SCENARIO, "bench");
    sim::DipoleField dip(80.8, -72.6, 29733.0);
    std::mt19937_64 rng(1);
    auto sim = sim::Simulator::create(*sc, dip, nullptr, rng);
    telemetry::Columns cols;
    cols.time = time;
    cols.hasPayloadCurrent = true;
    cols.hasEclipse = true;
    auto w = telemetry::CsvWriter::create(p, cols);
    sim::SimSample s;
    telemetry::Sample row;
    while (sim->next(s) == sim::SimStatus::OK) {
        row.t_unix_s = s.t_unix_s;
        row.pos = {s.pos_out.x(), s.pos_out.y(), s.pos_out.z()};
        row.mag_nT = {s.fieldDownlink_S_nT.x(), s.fieldDownlink_S_nT.y(), s.fieldDownlink_S_nT.z()};
        row.payloadCurrent_A = s.payloadCurrent_A;
        row.eclipse = s.eclipse ? 1 : 0;
        (void)w->write(row);
    }
    (void)w->commit();
    return p;
}

void parseFile(benchmark::State& state, telemetry::TimeColumn time) {
    const fs::path p = benchFile(time);
    std::uint64_t rows = 0;
    double checksum = 0.0;
    for (auto _ : state) {
        auto r = telemetry::CsvReader::open(p, {});
        if (!r) {
            state.SkipWithError(r.error().message.c_str());
            return;
        }
        telemetry::Sample s;
        std::uint64_t n = 0;
        while (true) {
            auto got = r->next(s);
            if (!got || !*got) {
                break;
            }
            checksum += s.mag_nT[0];
            ++n;
        }
        if (n != ROWS) {
            state.SkipWithError("wrong row count");
            return;
        }
        rows += n;
    }
    benchmark::DoNotOptimize(checksum);
    state.SetItemsProcessed(static_cast<std::int64_t>(rows));
    state.SetBytesProcessed(static_cast<std::int64_t>(rows / ROWS * fs::file_size(p)));
}

void BM_TelemetryParseUnixTime(benchmark::State& state) {
    parseFile(state, telemetry::TimeColumn::UNIX_S);
}
BENCHMARK(BM_TelemetryParseUnixTime)->Unit(benchmark::kMillisecond)->Iterations(3);

void BM_TelemetryParseIsoTime(benchmark::State& state) {
    parseFile(state, telemetry::TimeColumn::ISO_UTC);
}
BENCHMARK(BM_TelemetryParseIsoTime)->Unit(benchmark::kMillisecond)->Iterations(3);

void BM_TelemetryWrite(benchmark::State& state) {
    const fs::path p = fs::path(MAGCAL_BINARY_DIR) / "bench-data" / "write.csv";
    fs::create_directories(p.parent_path());
    telemetry::Columns cols;
    cols.hasPayloadCurrent = true;
    cols.hasEclipse = true;
    std::mt19937_64 g(3);
    std::normal_distribution<double> n(0.0, 30000.0);
    telemetry::Sample row;
    row.payloadCurrent_A = 0.0;
    row.eclipse = 0;
    std::int64_t rows = 0;
    for (auto _ : state) {
        auto w = telemetry::CsvWriter::create(p, cols);
        for (int i = 0; i < 100000; ++i) {
            row.t_unix_s = 1.78e9 + i;
            row.pos = {n(g) * 200.0, n(g) * 200.0, n(g) * 200.0};
            row.mag_nT = {n(g), n(g), n(g)};
            (void)w->write(row);
        }
        (void)w->commit();
        rows += 100000;
    }
    state.SetItemsProcessed(rows);
}
BENCHMARK(BM_TelemetryWrite)->Unit(benchmark::kMillisecond);

void BM_SimulatorNextDipole(benchmark::State& state) {
    auto sc = sim::parseScenario(SCENARIO, "bench");
    sim::DipoleField dip(80.8, -72.6, 29733.0);
    std::mt19937_64 rng(1);
    auto sim = sim::Simulator::create(*sc, dip, nullptr, rng);
    sim::SimSample s;
    for (auto _ : state) {
        if (sim->next(s) != sim::SimStatus::OK) {
            state.SkipWithError("simulator ended");
            return;
        }
        benchmark::DoNotOptimize(s.counts);
    }
    state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
}
BENCHMARK(BM_SimulatorNextDipole);

}  // namespace

BENCHMARK_MAIN();
