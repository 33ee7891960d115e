#pragma once
// Test/benchmark helper: a simulated telemetry CSV from a data/scenarios/ file, through lib/sim
// and the telemetry writer (the same columns `magcal simulate` writes: time, position in the
// scenario's output frame, mag_x..z in nT, and the housekeeping columns the scenario asks for).
#include <cmath>
#include <filesystem>
#include <fstream>
#include <optional>
#include <random>
#include <sstream>
#include <string>

#include "core/result.hpp"
#include "replay/sim_frames.hpp"
#include "sim/scenario.hpp"
#include "sim/simulator.hpp"
#include "sim/truth_field.hpp"
#include "telemetry/telemetry_csv.hpp"

namespace magcal::replay_test {

inline std::filesystem::path sourceDir() {
    return std::filesystem::path(MAGCAL_SOURCE_DIR);
}

inline Result<sim::Scenario> loadScenario(const std::string& name) {
    const auto path = sourceDir() / "data/scenarios" / (name + ".toml");
    std::ifstream in(path);
    if (!in) {
        return fail(ErrorCode::NOT_FOUND, path.string() + ": cannot open");
    }
    std::stringstream ss;
    ss << in.rdbuf();
    return sim::parseScenario(ss.str(), path.string());
}

struct SimOutput {
    sim::TruthParams truth;
    std::uint64_t rows{0};
};

/// Simulate `sc` into `csv`; `maxRows` > 0 stops early. With `truthJson`, also the truth files
/// the replay's empirical floor reads, as magcal simulate --truth writes them (the JSON's
/// sensor figures and field_csv, and TRUTH.field.csv with t_unix_s,true_F_nT per sample).
inline Result<SimOutput> writeSimCsv(const sim::Scenario& sc, const std::filesystem::path& csv,
                                     std::uint64_t maxRows = 0,
                                     const std::filesystem::path& truthJson = {}) {
    const std::vector<std::filesystem::path> dirs{sourceDir() / "data/wmm"};
    auto fields = sim::loadTruthFields(sc.field, dirs);
    if (!fields) {
        return tl::unexpected(fields.error());
    }
    std::mt19937_64 rng(sc.seed);
    auto simr = sim::Simulator::create(sc, *fields->main, fields->crustal.get(), rng);
    if (!simr) {
        return tl::unexpected(simr.error());
    }
    telemetry::Columns cols;
    cols.frame = replay::csvFrameOf(sc.output.frame);
    cols.hasPayloadCurrent = sc.output.payloadCurrent;
    cols.hasEclipse = sc.output.eclipse;
    cols.hasTemp = sc.output.temp;
    if (sc.output.arrayCurrent) {
        cols.hk.push_back("hk_array_current_a");
    }
    auto w = telemetry::CsvWriter::create(csv, cols);
    if (!w) {
        return tl::unexpected(w.error());
    }
    sim::SimSample s;
    telemetry::Sample row;
    std::array<double, 1> hk{};
    SimOutput out;
    out.truth = simr->truth();
    std::ostringstream field;
    field.precision(17);
    field << "t_unix_s,true_F_nT\n";
    while (simr->next(s) == sim::SimStatus::OK) {
        if (!truthJson.empty()) {
            field << s.t_unix_s << ',' << s.fieldTrue_S_nT.norm() << '\n';
        }
        row.t_unix_s = s.t_unix_s;
        row.pos = {s.pos_out.x(), s.pos_out.y(), s.pos_out.z()};
        row.mag_nT = {s.fieldDownlink_S_nT.x(), s.fieldDownlink_S_nT.y(), s.fieldDownlink_S_nT.z()};
        row.payloadCurrent_A = s.payloadCurrent_A;
        row.eclipse = s.eclipse ? 1 : 0;
        row.temp_C = s.temp_C;
        hk[0] = s.arrayCurrent_A;
        row.hk = std::span<const double>(hk.data(), cols.hk.size());
        row.extra = {};
        if (auto r = w->write(row); !r) {
            return tl::unexpected(r.error());
        }
        ++out.rows;
        if (maxRows > 0 && out.rows >= maxRows) {
            break;
        }
    }
    if (auto r = w->commit(); !r) {
        return tl::unexpected(r.error());
    }
    if (!truthJson.empty()) {
        const std::string name = truthJson.filename().string() + ".field.csv";
        std::ofstream(truthJson.parent_path() / name) << field.str();
        std::ofstream(truthJson) << "{\"field_csv\": \"" << name
                                 << "\", \"sensor\": {\"sigma_nT\": " << out.truth.sensorSigma_nT
                                 << ", \"quantum_nT\": " << out.truth.quantum_nT << "}}\n";
    }
    return out;
}

}  // namespace magcal::replay_test
