// SPDX-License-Identifier: MIT
// Telemetry CSV throughput (rows/s) on 1-million-row simulated files, and the simulator's cost per
// sample. Run with tools/bench.sh telemetry (Release, medians).
//
// Two kinds of file, because the reader's number parsing is judged on both: the shortest round-trip
// text `magcal simulate` writes (CsvWriter: up to 17 significant digits, so many mantissas exceed
// 2^53), and fixed-decimal telemetry as a ground segment exports it (time to ms, position to mm,
// field to 0.01 nT: short plain decimals).
#include <benchmark/benchmark.h>

#include <charconv>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <map>
#include <random>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "sim/scenario.hpp"
#include "sim/simulator.hpp"
#include "telemetry/number_parse.hpp"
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

/// The same simulated rows as benchFile(UNIX_S), written in fixed decimals (%.3f time and position,
/// %.2f field, %.3f payload current), once per process.
fs::path fixedDecimalFile() {
    const fs::path dir = fs::path(MAGCAL_BINARY_DIR) / "bench-data";
    const fs::path p = dir / "telemetry-1M-fixed.csv";
    if (fs::exists(p)) {
        return p;
    }
    fs::create_directories(dir);
    auto sc = sim::parseScenario(SCENARIO, "bench");
    sim::DipoleField dip(80.8, -72.6, 29733.0);
    std::mt19937_64 rng(1);
    auto sim = sim::Simulator::create(*sc, dip, nullptr, rng);
    const fs::path tmp = p.string() + ".tmp";
    std::FILE* f = std::fopen(tmp.c_str(), "wb");
    if (f == nullptr) {
        return {};
    }
    std::fputs("t_unix_s,eci_x_m,eci_y_m,eci_z_m,mag_x,mag_y,mag_z,payload_current_a,eclipse\n", f);
    sim::SimSample s;
    while (sim->next(s) == sim::SimStatus::OK) {
        std::fprintf(f, "%.3f,%.3f,%.3f,%.3f,%.2f,%.2f,%.2f,%.3f,%d\n", s.t_unix_s, s.pos_out.x(),
                     s.pos_out.y(), s.pos_out.z(), s.fieldDownlink_S_nT.x(),
                     s.fieldDownlink_S_nT.y(), s.fieldDownlink_S_nT.z(), s.payloadCurrent_A,
                     s.eclipse ? 1 : 0);
    }
    const bool ok = std::fclose(f) == 0;
    if (!ok) {
        return {};
    }
    fs::rename(tmp, p);
    return p;
}

void parsePath(benchmark::State& state, const fs::path& p) {
    if (p.empty()) {
        state.SkipWithError("could not write the bench file");
        return;
    }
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

void parseFile(benchmark::State& state, telemetry::TimeColumn time) {
    parsePath(state, benchFile(time));
}

void BM_TelemetryParseUnixTime(benchmark::State& state) {
    parseFile(state, telemetry::TimeColumn::UNIX_S);
}
BENCHMARK(BM_TelemetryParseUnixTime)->Unit(benchmark::kMillisecond)->Iterations(3);

void BM_TelemetryParseIsoTime(benchmark::State& state) {
    parseFile(state, telemetry::TimeColumn::ISO_UTC);
}
BENCHMARK(BM_TelemetryParseIsoTime)->Unit(benchmark::kMillisecond)->Iterations(3);

void BM_TelemetryParseFixedDecimal(benchmark::State& state) {
    parsePath(state, fixedDecimalFile());
}
BENCHMARK(BM_TelemetryParseFixedDecimal)->Unit(benchmark::kMillisecond)->Iterations(3);

/// The numeric fields (time, position, field: the reader's fast-path columns) of the first 200 000
/// rows of a file, concatenated, with each field's [begin, end).
struct NumericFields {
    std::string text;
    std::vector<std::pair<std::size_t, std::size_t>> spans;
};

NumericFields numericFields(const fs::path& p) {
    NumericFields out;
    std::FILE* f = std::fopen(p.c_str(), "rb");
    if (f == nullptr) {
        return out;
    }
    char line[512];
    bool header = true;
    for (int rows = 0; rows < 200000 && std::fgets(line, sizeof line, f) != nullptr;) {
        if (header) {
            header = false;
            continue;
        }
        std::string_view l(line);
        for (int col = 0; col < 7 && !l.empty(); ++col) {
            const std::size_t c = l.find_first_of(",\n");
            const std::string_view field = l.substr(0, c);
            out.spans.emplace_back(out.text.size(), out.text.size() + field.size());
            out.text += field;
            out.text += ',';
            l.remove_prefix(c == std::string_view::npos ? l.size() : c + 1);
        }
        ++rows;
    }
    std::fclose(f);
    return out;
}

/// The plain-decimal fast path the reader had before fast_float (Clinger's fast path):
/// `-?[0-9]+(\.[0-9]+)?` with at most 19 digits whose integer mantissa m is at most 2^53 and with k
/// ≤ 22 fraction digits, ending at `e` or a ','. Then m and 10^k are exact doubles and m / 10^k is
/// one correctly rounded division: the double parseFloat returns. Anything else (exponent, more
/// digits, 'inf', a bad character) returns nullptr and the caller asks parseFloat. Kept here, not
/// in the reader, so that the decision to drop it (it pays on fixed decimals and costs on
/// shortest-form text) can be re-measured.
/// @return one past the number, or nullptr
inline const char* plainDecimal(const char* p, const char* e, double& v) noexcept {
    static constexpr double POW10[23] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,
                                         1e8,  1e9,  1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
                                         1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};
    const bool negative = p < e && *p == '-';
    p += negative ? 1 : 0;
    std::uint64_t m = 0;
    int digits = 0, fraction = 0;
    const char* q = p;
    for (; q < e && *q >= '0' && *q <= '9'; ++q, ++digits) {
        m = m * 10U + static_cast<std::uint64_t>(*q - '0');
        if (digits >= 19) {
            return nullptr;
        }
    }
    if (q == p) {
        return nullptr;
    }
    if (q < e && *q == '.') {
        const char* f = ++q;
        for (; q < e && *q >= '0' && *q <= '9'; ++q, ++digits) {
            m = m * 10U + static_cast<std::uint64_t>(*q - '0');
            if (digits >= 19) {
                return nullptr;
            }
        }
        fraction = static_cast<int>(q - f);
        if (fraction == 0) {
            return nullptr;
        }
    }
    if ((q < e && *q != ',') || m > (std::uint64_t{1} << 53) || fraction > 22) {
        return nullptr;
    }
    const double x = static_cast<double>(m) / POW10[fraction];
    v = negative ? -x : x;
    return q;
}

enum class NumberParser { FROM_CHARS, PARSE_FLOAT, PLAIN_THEN_PARSE_FLOAT };

/// The number parse alone, on the fields of one kind of file: std::from_chars (the reader's
/// fallback before fast_float), detail::parseFloat (fast_float, what the reader runs), and the
/// former plain-decimal fast path in front of parseFloat. Arg 0: the shortest-form file `magcal
/// simulate` writes; arg 1: fixed decimals.
void BM_NumberParse(benchmark::State& state, NumberParser parser) {
    const fs::path p =
        state.range(0) == 0 ? benchFile(telemetry::TimeColumn::UNIX_S) : fixedDecimalFile();
    static std::map<std::string, NumericFields> cache;
    NumericFields& nf = cache[p.string()];
    if (nf.spans.empty()) {
        nf = numericFields(p);
    }
    if (nf.spans.empty()) {
        state.SkipWithError("no numeric fields read");
        return;
    }
    double sum = 0.0;
    std::int64_t bad = 0;
    for (auto _ : state) {
        for (const auto& [b, e] : nf.spans) {
            const char* first = nf.text.data() + b;
            const char* last = nf.text.data() + e;
            double v = 0.0;
            const char* end = nullptr;
            switch (parser) {
                case NumberParser::FROM_CHARS:
                    end = std::from_chars(first, last, v).ptr;
                    break;
                case NumberParser::PARSE_FLOAT:
                    end = telemetry::detail::parseFloat(first, last, v).ptr;
                    break;
                case NumberParser::PLAIN_THEN_PARSE_FLOAT:
                    end = plainDecimal(first, last, v);
                    if (end == nullptr) {
                        end = telemetry::detail::parseFloat(first, last, v).ptr;
                    }
                    break;
            }
            bad += end != last ? 1 : 0;
            sum += v;
        }
    }
    benchmark::DoNotOptimize(sum);
    if (bad != 0) {
        state.SkipWithError("a field did not parse whole");
        return;
    }
    state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()) *
                            static_cast<std::int64_t>(nf.spans.size()));
}
BENCHMARK_CAPTURE(BM_NumberParse, FromChars, NumberParser::FROM_CHARS)->Arg(0)->Arg(1);
BENCHMARK_CAPTURE(BM_NumberParse, FastFloat, NumberParser::PARSE_FLOAT)->Arg(0)->Arg(1);
BENCHMARK_CAPTURE(BM_NumberParse, PlainDecimalThenFastFloat, NumberParser::PLAIN_THEN_PARSE_FLOAT)
    ->Arg(0)
    ->Arg(1);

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
