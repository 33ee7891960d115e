/// @file truth.cpp
/// @brief The empirical floor from a simulation's truth (magcal simulate --truth): what the
/// calibration residual of the data really cannot go below.
///
/// The nominal floor sqrt(σ_s² + σ_ref²) takes σ_ref from the model's error figure (WMM2025:
/// ~138 nT for F, built for the whole globe and epoch range); the simulator's real reference
/// error, |B_true| − |B_ref| with B_ref evaluated exactly as the replay does, is several times
/// smaller. With a truth file the report gives both.

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "replay/replay.hpp"

namespace magcal::replay {

namespace {

Result<std::string> slurp(const std::filesystem::path& p) {
    std::ifstream in(p, std::ios::binary);
    if (!in) {
        return fail(ErrorCode::NOT_FOUND, p.string() + ": cannot open");
    }
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

}  // namespace

std::filesystem::path truthFileFor(const ReplayOptions& opts) {
    if (!opts.truth.empty()) {
        return opts.truth;
    }
    const auto sibling = opts.file.parent_path() / (opts.file.stem().string() + ".truth.json");
    std::error_code ec;
    return std::filesystem::exists(sibling, ec) ? sibling : std::filesystem::path{};
}

Result<void> applyTruth(ReplayResult& r, const std::filesystem::path& truthJson) {
    auto text = slurp(truthJson);
    if (!text) {
        return tl::unexpected(text.error());
    }
    nlohmann::json j;
    try {
        j = nlohmann::json::parse(*text);
    } catch (const std::exception& e) {
        return fail(ErrorCode::CORRUPT, truthJson.string() + ": not JSON: " + e.what());
    }
    if (!j.contains("field_csv") || !j["field_csv"].is_string() || !j.contains("sensor") ||
        !j["sensor"].contains("sigma_nT")) {
        return fail(ErrorCode::CORRUPT,
                    truthJson.string() +
                        ": no field_csv / sensor.sigma_nT (write it with magcal simulate --truth)");
    }
    const double sigma_nT = j["sensor"]["sigma_nT"].get<double>();
    const double quantum_nT =
        j["sensor"].contains("quantum_nT") ? j["sensor"]["quantum_nT"].get<double>() : 0.0;
    const auto fieldPath = truthJson.parent_path() / j["field_csv"].get<std::string>();
    auto csv = slurp(fieldPath);
    if (!csv) {
        return tl::unexpected(csv.error());
    }
    // Merge-join on time with the rows (both in time order, times written shortest-round-trip,
    // so equal samples have equal doubles).
    const std::vector<std::size_t>& rows = r.testRows.empty() ? r.trainValRows : r.testRows;
    std::vector<std::size_t> sorted = rows;  // trainValRows is train then val: sort
    std::sort(sorted.begin(), sorted.end());
    const char* p = csv->data();
    const char* const e = p + csv->size();
    std::uint64_t line = 0;
    std::size_t k = 0;
    double ss = 0.0;
    std::size_t matched = 0;
    while (p < e && k < sorted.size()) {
        const char* nl =
            static_cast<const char*>(std::memchr(p, '\n', static_cast<std::size_t>(e - p)));
        const char* le = nl != nullptr ? nl : e;
        ++line;
        if (line > 1 && le > p) {
            double t = 0.0, f = 0.0;
            auto a = std::from_chars(p, le, t);
            if (a.ec != std::errc() || a.ptr >= le || *a.ptr != ',' ||
                std::from_chars(a.ptr + 1, le, f).ec != std::errc()) {
                return fail(ErrorCode::CORRUPT, fieldPath.string() + ":" + std::to_string(line) +
                                                    ": expected t_unix_s,true_F_nT");
            }
            while (k < sorted.size() && r.data[sorted[k]].t_unix_s < t) {
                ++k;
            }
            if (k < sorted.size() && r.data[sorted[k]].t_unix_s == t) {
                const double d = f - r.data[sorted[k]].ref_nT;
                ss += d * d;
                ++matched;
                ++k;
            }
        }
        p = le + 1;
    }
    if (matched == 0) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    fieldPath.string() + ": no sample time matches the telemetry's " +
                        (r.testRows.empty() ? "training" : "test") + " samples (another run?)");
    }
    r.truthFile = truthJson.string();
    r.truthSamples = matched;
    r.truthRefErrorRms_nT = std::sqrt(ss / static_cast<double>(matched));
    r.truthSensor_nT = std::sqrt(sigma_nT * sigma_nT + quantum_nT * quantum_nT / 12.0);
    r.floorEmpirical_nT = std::sqrt(r.truthSensor_nT * r.truthSensor_nT +
                                    r.truthRefErrorRms_nT * r.truthRefErrorRms_nT);
    if (matched < rows.size()) {
        r.warnings.push_back("truth: " + std::to_string(rows.size() - matched) +
                             " samples have no truth row; the empirical floor uses " +
                             std::to_string(matched));
    }
    return {};
}

}  // namespace magcal::replay
