// SPDX-License-Identifier: MIT
/// @file cmd_simulate.cpp
/// @brief `magcal simulate SCENARIO|FILE.toml --out telemetry.csv [--truth truth.json]
/// [--seed N] [--orbits K]`: synthetic telemetry (design.md CSV format) with known truth.

#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "bounded_read.hpp"
#include "command_registry.hpp"
#include "core/time.hpp"
#include "field/model_catalogue.hpp"
#include "replay/sim_frames.hpp"
#include "sim/scenario.hpp"
#include "sim/simulator.hpp"
#include "sim/truth_field.hpp"
#include "telemetry/telemetry_csv.hpp"

namespace {

namespace fs = std::filesystem;
using magcal::cli::EXIT_BAD_INPUT;
using magcal::cli::EXIT_OK;
using magcal::cli::ExitCode;

struct SimulateOptions {
    std::string scenario;
    std::string out;
    std::string truth;
    std::optional<std::uint64_t> seed;
    std::optional<double> orbits;
    std::optional<double> duration_s;
    std::vector<std::string> modelDirs;
};

int bad(const std::string& msg) {
    std::fprintf(stderr, "magcal simulate: %s\n", msg.c_str());
    return EXIT_BAD_INPUT;
}

/// A name resolves to data/scenarios/NAME.toml in the source tree, then the installed data dir.
magcal::Result<fs::path> resolveScenario(const std::string& arg) {
    const bool looksLikeFile = arg.find('/') != std::string::npos ||
                               (arg.size() > 5 && arg.compare(arg.size() - 5, 5, ".toml") == 0);
    if (looksLikeFile) {
        if (!fs::exists(arg)) {
            return magcal::fail(magcal::ErrorCode::NOT_FOUND, "no scenario file " + arg);
        }
        return fs::path(arg);
    }
    std::string searched;
    // Installed scenarios first; the source tree's only from the build tree (as for models).
    std::vector<fs::path> dirs{MAGCAL_INSTALL_DATA_DIR};
    if (magcal::field::runningFromBuildTree() == magcal::field::ProgramLocation::BUILD_TREE) {
        dirs.emplace_back(MAGCAL_SOURCE_DATA_DIR);
    }
    for (const auto& dir : dirs) {
        const fs::path p = dir / "scenarios" / (arg + ".toml");
        if (fs::exists(p)) {
            return p;
        }
        searched += " " + p.string();
    }
    return magcal::fail(magcal::ErrorCode::NOT_FOUND,
                        "unknown scenario '" + arg + "' (looked for" + searched + ")");
}

nlohmann::json vec(const Eigen::Vector3d& v) {
    return {v.x(), v.y(), v.z()};
}

/// Write text to PATH via PATH.tmp + rename, so a failed run leaves no half-written file.
magcal::Result<void> writeAtomically(const fs::path& path, const std::string& text) {
    const std::string tmp = path.string() + ".tmp";
    {
        std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
        out << text;
        out.flush();
        if (!out) {
            std::remove(tmp.c_str());
            return magcal::fail(magcal::ErrorCode::IO_ERROR, "cannot write " + tmp);
        }
    }
    std::error_code ec;
    fs::rename(tmp, path, ec);
    if (ec) {
        std::remove(tmp.c_str());
        return magcal::fail(magcal::ErrorCode::IO_ERROR,
                            "cannot rename " + tmp + " to " + path.string() + ": " + ec.message());
    }
    return {};
}

ExitCode runSimulate(const SimulateOptions& o) {
    using namespace magcal;
    auto path = resolveScenario(o.scenario);
    if (!path) {
        return bad(path.error().message);
    }
    // A scenario is a few hundred bytes of TOML; 1 MiB bounds a device or a wrong file.
    auto text = cli::readBoundedFile(path->string(), 1U << 20, "scenario file");
    if (!text) {
        return bad(text.error().message);
    }
    auto parsed = sim::parseScenario(*text, path->string());
    if (!parsed) {
        return bad(parsed.error().message);
    }
    sim::Scenario sc = *parsed;
    if (o.seed) {
        sc.seed = *o.seed;
    }
    if (o.orbits) {
        sc.orbits = *o.orbits;
        sc.duration_s = 0.0;
    }
    if (o.duration_s) {
        sc.duration_s = *o.duration_s;
    }

    std::vector<fs::path> overrides(o.modelDirs.begin(), o.modelDirs.end());
    const auto dirs = field::modelSearchPath(overrides, field::SearchEnvironment::from(std::getenv),
                                             field::runningFromBuildTree());
    auto fields = sim::loadTruthFields(sc.field, dirs);
    if (!fields) {
        return bad(path->string() + ": field.truth_model: " + fields.error().message);
    }
    std::mt19937_64 rng(sc.seed);
    auto simulator = sim::Simulator::create(sc, *fields->main, fields->crustal.get(), rng);
    if (!simulator) {
        return bad(path->string() + ": " + simulator.error().message);
    }
    const sim::TruthParams& truth = simulator->truth();

    // Columns.
    telemetry::Columns cols;
    cols.time = sc.output.isoTime ? telemetry::TimeColumn::ISO_UTC : telemetry::TimeColumn::UNIX_S;
    cols.frame = replay::csvFrameOf(sc.output.frame);
    cols.magUnit = *telemetry::parseMagUnit(sc.output.magUnit);
    cols.hasPayloadCurrent = sc.output.payloadCurrent;
    cols.hasEclipse = sc.output.eclipse;
    cols.hasTemp = sc.output.temp;
    if (sc.output.arrayCurrent) {
        cols.hk.push_back("hk_array_current_a");
    }
    if (sc.output.counts) {
        cols.extra = {"rm3100_x_counts", "rm3100_y_counts", "rm3100_z_counts"};
    }
    auto writer = telemetry::CsvWriter::create(o.out, cols);
    if (!writer) {
        return bad(writer.error().message);
    }

    std::vector<double> hk(cols.hk.size());
    std::array<std::array<char, 16>, 3> countText{};
    std::vector<std::string_view> extra(cols.extra.size());
    sim::SimSample s;
    telemetry::Sample row;
    std::uint64_t n = 0;
    std::uint64_t eclipse = 0;
    std::uint64_t payloadOn = 0;
    std::uint64_t outliers = 0;
    std::uint64_t saturated = 0;
    double extSq = 0.0;
    double dstMin = 1e300;
    // With --truth, the true |B| at the sensor per sample (TRUTH.field.csv): the replay's
    // empirical floor compares it with its own |B_ref| (tools/replay/README.md).
    std::string fieldCsv;
    if (!o.truth.empty()) {
        fieldCsv = "t_unix_s,true_F_nT\n";
    }
    for (;;) {
        const sim::SimStatus st = simulator->next(s);
        if (st == sim::SimStatus::END) {
            break;
        }
        if (st != sim::SimStatus::OK) {
            auto iso = time::formatIso8601(s.t_unix_s);
            return bad(path->string() + ": sample " + std::to_string(s.index) + " at " +
                       (iso ? *iso : std::to_string(s.t_unix_s)) + ": " +
                       std::string(sim::toString(st)) +
                       (st == sim::SimStatus::FIELD_OUT_OF_RANGE
                            ? " (the truth model cannot evaluate there; check epoch and altitude)"
                            : ""));
        }
        row.t_unix_s = s.t_unix_s;
        row.pos = {s.pos_out.x(), s.pos_out.y(), s.pos_out.z()};
        row.mag_nT = {s.fieldDownlink_S_nT.x(), s.fieldDownlink_S_nT.y(), s.fieldDownlink_S_nT.z()};
        row.payloadCurrent_A = s.payloadCurrent_A;
        row.eclipse = s.eclipse ? 1 : 0;
        row.temp_C = s.temp_C;
        if (!hk.empty()) {
            hk[0] = s.arrayCurrent_A;
        }
        if (!extra.empty()) {
            for (std::size_t i = 0; i < 3; ++i) {
                const int len = std::snprintf(countText[i].data(), countText[i].size(), "%d",
                                              static_cast<int>(s.counts[i]));
                extra[i] = std::string_view(countText[i].data(), static_cast<std::size_t>(len));
            }
        }
        row.hk = hk;
        row.extra = extra;
        if (auto w = writer->write(row); !w) {
            return bad(w.error().message);
        }
        if (!o.truth.empty()) {
            char buf[64];
            auto r1 = std::to_chars(buf, buf + 30, s.t_unix_s);
            *r1.ptr = ',';
            auto r2 = std::to_chars(r1.ptr + 1, buf + 62, s.fieldTrue_S_nT.norm());
            *r2.ptr = '\n';
            fieldCsv.append(buf, static_cast<std::size_t>(r2.ptr + 1 - buf));
        }
        ++n;
        eclipse += s.eclipse ? 1 : 0;
        payloadOn += s.payloadCurrent_A > 0.0 ? 1 : 0;
        outliers += s.outlier ? 1 : 0;
        saturated += s.saturated ? 1 : 0;
        const double dF = s.fieldTrue_itrs_nT.norm() - s.fieldMain_itrs_nT.norm();
        extSq += dF * dF;
        dstMin = std::min(dstMin, s.dst_nT);
    }
    if (auto c = writer->commit(); !c) {
        return bad(c.error().message);
    }

    if (!o.truth.empty()) {
        // matrix, offset_nT and the paper form of one truth (the epoch's, or around an event).
        auto setJson = [](const sim::TruthParams& tp) {
            nlohmann::json js;
            std::vector<double> m(9);
            for (int r = 0; r < 3; ++r) {
                for (int c = 0; c < 3; ++c) {
                    m[static_cast<std::size_t>(r * 3 + c)] = tp.matrix(r, c);
                }
            }
            js["matrix"] = m;
            js["offset_nT"] = vec(tp.offset_nT);
            if (tp.diagonal) {
                js["paper"] = {
                    {"g", vec(tp.gain)}, {"b_nT", vec(tp.bias_nT)}, {"b_nn_nT", vec(tp.biasNn_nT)}};
            }
            return js;
        };
        nlohmann::json params = setJson(truth);
        nlohmann::json hkj = nlohmann::json::object();
        nlohmann::json unobservable = nlohmann::json::array();
        auto addHk = [&](const char* col, const Eigen::Vector3d& c, bool written) {
            if (c.isZero(0.0)) {
                return;
            }
            hkj[col] = vec(c);
            if (!written) {
                unobservable.push_back(col);
            }
        };
        addHk("payload_current_a", truth.payload_nT_per_A, cols.hasPayloadCurrent);
        addHk("hk_array_current_a", truth.array_nT_per_A, sc.output.arrayCurrent);
        addHk("temp_c", truth.temp_nT_per_C, cols.hasTemp);
        params["hk_nT_per_unit"] = hkj;
        const auto& el = simulator->orbit().elements();
        nlohmann::json j;
        j["scenario"] = sc.name;
        j["description"] = sc.description;
        j["source"] = path->string();
        j["seed"] = sc.seed;
        j["telemetry"] = o.out;
        j["samples"] = n;
        j["epoch_utc"] = time::formatIso8601(sc.epoch_unix_s).value_or("");
        j["sample_interval_s"] = sc.sampleInterval_s;
        j["model"] = truth.diagonal ? "diag" : "sym";
        j["params"] = params;
        j["params_note"] =
            "B_C = M*(B_M - o - sum c_COL*h_COL) with B_M the raw sensor field in nT; when "
            "'onboard' is set the telemetry carries g∘(B_M + b) and must be uncalibrated first";
        if (sc.output.onboardCalibration) {
            const auto& g = sc.output.onboardGain;
            const auto& b = sc.output.onboardBias_nT;
            char set[256];
            std::snprintf(set, sizeof set, "g=%.10g,%.10g,%.10g;b=%.10g,%.10g,%.10g", g[0], g[1],
                          g[2], b[0], b[1], b[2]);
            j["onboard"] = {{"g", {g[0], g[1], g[2]}}, {"b_nT", {b[0], b[1], b[2]}}, {"set", set}};
        } else {
            j["onboard"] = nullptr;
        }
        j["hk_not_in_telemetry"] = unobservable;
        // Calibration events (lib/sim/README.md): `params` is the truth at the epoch; each
        // event carries the truth at the last sample before it and after it.
        nlohmann::json events = nlohmann::json::array();
        for (const sim::EventTruth& et : simulator->eventTruths()) {
            const sim::ScenarioEvent& e = et.event;
            nlohmann::json ej;
            ej["type"] = std::string(sim::toString(e.kind));
            ej["t_unix_s"] = et.t_unix_s;
            ej["t_utc"] = time::formatIso8601(et.t_unix_s).value_or("");
            ej["start_s"] = e.start_s;
            ej["start_orbit"] = e.start_s / simulator->orbit().period_s();
            ej["first_sample"] = et.firstSample;
            if (e.kind == sim::EventKind::OFFSET_STEP) {
                ej["offset_nT"] = {e.offset_nT[0], e.offset_nT[1], e.offset_nT[2]};
            } else if (e.kind == sim::EventKind::OFFSET_DRIFT) {
                ej["rate_nT_per_s"] = {e.rate_nT_per_s[0], e.rate_nT_per_s[1], e.rate_nT_per_s[2]};
                ej["end_s"] = e.end_s < 1e299 ? nlohmann::json(e.end_s) : nlohmann::json(nullptr);
            } else {
                ej["gain_delta"] = {e.gainDelta[0], e.gainDelta[1], e.gainDelta[2]};
            }
            ej["before"] = setJson(et.before);
            ej["after"] = setJson(et.after);
            events.push_back(ej);
        }
        j["events"] = events;
        j["params_end"] = setJson(simulator->truthAt(
            sc.epoch_unix_s + static_cast<double>(n > 0 ? n - 1 : 0) * sc.sampleInterval_s));
        j["sensor"] = {{"sigma_nT", truth.sensorSigma_nT},
                       {"quantum_nT", truth.quantum_nT},
                       {"saturation_nT", sc.sensor.saturation_uT * 1000.0},
                       {"counts_per_uT", sc.sensor.countsPerUt}};
        j["truth_field"] = {{"model", sc.field.truthModel},
                            {"crustal", sc.field.crustal},
                            {"ring_current", sc.field.ringCurrent},
                            {"auroral", sc.field.auroral}};
        j["orbit"] = {{"semi_major_axis_m", el.semiMajorAxis_m},
                      {"eccentricity", el.eccentricity},
                      {"inclination_deg", el.inclination_rad * 180.0 / 3.14159265358979323846},
                      {"raan_deg", el.raan_rad * 180.0 / 3.14159265358979323846},
                      {"period_s", simulator->orbit().period_s()},
                      {"attitude", std::string(sim::toString(sc.attitude.mode))}};
        const double dn = n > 0 ? static_cast<double>(n) : 1.0;
        j["stats"] = {{"eclipse_fraction", static_cast<double>(eclipse) / dn},
                      {"payload_on_fraction", static_cast<double>(payloadOn) / dn},
                      {"outliers", outliers},
                      {"saturated", saturated},
                      {"external_F_rms_nT", std::sqrt(extSq / dn)},
                      {"dst_min_nT", n > 0 ? dstMin : 0.0}};
        const std::string fieldName = fs::path(o.truth).filename().string() + ".field.csv";
        j["field_csv"] = fieldName;
        j["field_csv_note"] =
            "per sample: t_unix_s and |B_true| at the sensor [nT] (main + external + crustal "
            "field, before spacecraft fields and sensor errors), relative to this file";
        if (auto w = writeAtomically(fs::path(o.truth).parent_path() / fieldName, fieldCsv); !w) {
            return bad(w.error().message);
        }
        if (auto w = writeAtomically(o.truth, j.dump(2) + "\n"); !w) {
            return bad(w.error().message);
        }
    }
    std::printf("magcal simulate: %s seed %llu: %llu samples -> %s%s%s\n", sc.name.c_str(),
                static_cast<unsigned long long>(sc.seed), static_cast<unsigned long long>(n),
                o.out.c_str(), o.truth.empty() ? "" : ", truth -> ", o.truth.c_str());
    return EXIT_OK;
}

void setupSimulate(CLI::App& sub, ExitCode& exitCode) {
    auto opts = std::make_shared<SimulateOptions>();
    sub.description(
        "Simulate a spacecraft magnetometer with known truth and write telemetry in the\n"
        "magcal telemetry CSV format (time t_unix_s [s, UTC] or time_utc; position eci_*_m [m, "
        "GCRS] |\n"
        "ecef_*_m [m, ITRS] | teme_*_m [m] | lat_deg,lon_deg,alt_m; mag_x,mag_y,mag_z in the\n"
        "scenario's output.mag_unit (default nT); payload_current_a [A], eclipse (0/1),\n"
        "temp_c [degC], hk_array_current_a [A]). Deterministic: the same scenario and seed give\n"
        "identical bytes. Scenario keys, units and defaults: the shipped scenario files.");
    sub.add_option("scenario", opts->scenario,
                   "scenario name (" + std::string(magcal::sim::SHIPPED_SCENARIOS) +
                       ": share/magcal/scenarios/NAME.toml) or a path to a .toml file")
        ->required();
    sub.add_option("--out", opts->out, "telemetry CSV to write (written to FILE.tmp, then renamed)")
        ->required();
    sub.add_option("--truth", opts->truth,
                   "write the truth as JSON: params (matrix, offset_nT, paper g/b_nT/b_nn_nT when "
                   "diagonal, hk_nT_per_unit) at the epoch, events (each with the truth before and "
                   "after it), params_end, sensor sigma_nT, scenario, seed, onboard set, stats");
    sub.add_option_function<std::uint64_t>(
        "--seed", [opts](std::uint64_t v) { opts->seed = v; },
        "random seed (integer >= 0; default: the scenario's scenario.seed)");
    sub.add_option_function<double>(
           "--orbits", [opts](double v) { opts->orbits = v; },
           "length in orbits (Keplerian periods), overriding scenario.orbits/duration_s")
        ->check(CLI::PositiveNumber);
    sub.add_option_function<double>(
           "--duration", [opts](double v) { opts->duration_s = v; },
           "length in seconds [s], overriding scenario.duration_s and --orbits")
        ->check(CLI::PositiveNumber);
    sub.add_option("--model-dir", opts->modelDirs,
                   "extra directory holding NAME.wmm model files (searched first; then "
                   "the installed data, $MAGCAL_MODEL_PATH and GeographicLib's directory)");
    sub.callback([opts, &exitCode] { exitCode = runSimulate(*opts); });
}

const bool registered = magcal::cli::registerCommand(
    {"simulate", "Synthetic telemetry with known truth from a scenario (TOML)", &setupSimulate});

}  // namespace
