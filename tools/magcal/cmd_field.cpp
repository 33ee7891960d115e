/// @file cmd_field.cpp
/// @brief `magcal field`: the reference field at one point (any frame, text or JSON), along a
/// telemetry CSV stream, and `import-cof` (NOAA .COF / IAGA .SHC → GeographicLib files).

#include <unistd.h>
#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <system_error>

#include <nlohmann/json.hpp>

#include "bounded_read.hpp"
#include "command_registry.hpp"
#include "core/number_text.hpp"
#include "core/time.hpp"
#include "core/units.hpp"
#include "field/coefficient_import.hpp"
#include "field/model_catalogue.hpp"
#include "field_common.hpp"
#include "geo/transformer.hpp"

namespace magcal::cli::field_cmd {

namespace fs = std::filesystem;

std::vector<fs::path> searchPath(const FieldOptions& opts) {
    std::vector<fs::path> overrides(opts.modelDirs.begin(), opts.modelDirs.end());
    return field::modelSearchPath(overrides, field::SearchEnvironment::from(std::getenv),
                                  field::runningFromBuildTree());
}

Result<double> parseNumber(std::string_view text, std::string_view what) {
    std::string_view s = text;
    while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) {
        s.remove_prefix(1);
    }
    while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) {
        s.remove_suffix(1);
    }
    if (!s.empty() && s.front() == '+') {
        s.remove_prefix(1);
    }
    double v = 0.0;
    const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
    if (s.empty() || ec != std::errc() || ptr != s.data() + s.size()) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    std::string(what) + " '" + std::string(text) + "' is not a number");
    }
    if (!std::isfinite(v)) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    std::string(what) + " '" + std::string(text) + "' is not finite");
    }
    return v;
}

Result<std::array<double, 3>> parseTriple(std::string_view text, std::string_view what) {
    std::array<double, 3> out{};
    std::size_t start = 0;
    for (std::size_t k = 0; k < 3; ++k) {
        const std::size_t comma = text.find(',', start);
        if ((k < 2) == (comma == std::string_view::npos)) {
            return fail(ErrorCode::INVALID_ARGUMENT, std::string(what) + " '" + std::string(text) +
                                                         "' must be three numbers A,B,C");
        }
        const std::string_view part = text.substr(
            start, comma == std::string_view::npos ? std::string_view::npos : comma - start);
        auto v = parseNumber(part, std::string(what) + " component " + std::to_string(k + 1));
        if (!v) {
            return tl::unexpected<Error>(
                Error{v.error().code, v.error().message + " (in '" + std::string(text) + "')"});
        }
        out[k] = *v;
        start = comma + 1;
    }
    return out;
}

Result<void> checkLatLon(double lat_deg, double lon_deg, std::string_view what) {
    if (!(lat_deg >= -90.0 && lat_deg <= 90.0)) {
        return fail(
            ErrorCode::INVALID_ARGUMENT,
            std::string(what) + ": latitude " + numberText(lat_deg) + " deg is outside [-90, 90]");
    }
    if (!(lon_deg >= -180.0 && lon_deg <= 360.0)) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    std::string(what) + ": longitude " + numberText(lon_deg) +
                        " deg is outside [-180, 360] (east-positive degrees, not wrapped)");
    }
    return {};
}

geo::FrameConfig frameConfig(const FieldOptions& opts) {
    geo::FrameConfig cfg;
    cfg.time.dut1_s = opts.dut1_s;
    cfg.time.allowLeapTableExtrapolation = opts.holdLeapSeconds;
    return cfg;
}

void reportError(const Error& e) {
    std::fprintf(stderr, "magcal field: %s\n", e.message.c_str());
}

namespace {

field::ExtrapolationPolicy policyOf(const FieldOptions& opts) {
    return {opts.allowExtrapolation, opts.allowExtrapolation};
}

Result<field::ModelSet> loadModels(const FieldOptions& opts) {
    if (opts.model != "auto" && !field::isValidModelName(opts.model)) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    "--model '" + opts.model + "' is not a model name");
    }
    return field::ModelSet::load(opts.model, searchPath(opts));
}

std::string warningsText(std::uint8_t w) {
    std::string s;
    if ((w & field::WARN_TIME_EXTRAPOLATED) != 0) {
        s += "time_extrapolated";
    }
    if ((w & field::WARN_HEIGHT_EXTRAPOLATED) != 0) {
        s += s.empty() ? "height_extrapolated" : ";height_extrapolated";
    }
    return s;
}

/// One point: parse, transform to geodetic, evaluate, print.
int runPoint(const FieldOptions& opts) {
    if (opts.time.empty() || opts.frame.empty() || opts.pos.empty()) {
        throw CLI::ValidationError(
            "field", "give --time, --frame and --pos (one point), or --csv FILE (a stream)");
    }
    auto t = time::parseTime(opts.time);
    if (!t) {
        reportError(Error{t.error().code, "--time: " + t.error().message});
        return EXIT_BAD_INPUT;
    }
    auto frame = geo::parsePositionFrame(opts.frame);
    if (!frame) {
        reportError(Error{frame.error().code, "--frame: " + frame.error().message});
        return EXIT_BAD_INPUT;
    }
    auto pos = parseTriple(opts.pos, "--pos");
    if (!pos) {
        reportError(pos.error());
        return EXIT_BAD_INPUT;
    }
    if (*frame == geo::PositionFrame::GEODETIC) {
        if (auto ll = checkLatLon((*pos)[0], (*pos)[1], "--pos"); !ll) {
            reportError(ll.error());
            return EXIT_BAD_INPUT;
        }
    }
    auto year = time::explain(time::decimalYear(*t), *t);
    if (!year) {
        reportError(year.error());
        return EXIT_BAD_INPUT;
    }
    auto transformer = geo::FrameTransformer::create(frameConfig(opts));
    if (!transformer) {
        reportError(transformer.error());
        return EXIT_BAD_INPUT;
    }
    const Eigen::Vector3d p((*pos)[0], (*pos)[1], (*pos)[2]);
    auto point = geo::explain(transformer->toGeodetic(*frame, *t, p), *frame, *t, p);
    if (!point) {
        reportError(point.error());
        return EXIT_BAD_INPUT;
    }
    auto models = loadModels(opts);
    if (!models) {
        reportError(models.error());
        return EXIT_BAD_INPUT;
    }
    const field::FieldQuery q{*year, *point};
    field::FieldSample s;
    const field::FieldStatus st = models->at(q, s, policyOf(opts));
    if (st != field::FieldStatus::OK) {
        const Error e = models->describe(st, q);
        const auto when = time::formatIso8601(*t, 3);
        reportError(Error{e.code, e.message + " (at " + (when ? *when : opts.time) + ")"});
        return EXIT_BAD_INPUT;
    }
    // A model file with absurd coefficients (hand-edited, or imported before the import
    // bounded them) overflows; print nothing rather than inf with exit 0.
    const double outputs[] = {s.field_ned_nT[0],
                              s.field_ned_nT[1],
                              s.field_ned_nT[2],
                              s.H_nT,
                              s.F_nT,
                              s.I_rad,
                              s.D_rad,
                              s.sv_ned_nT_per_yr[0],
                              s.sv_ned_nT_per_yr[1],
                              s.sv_ned_nT_per_yr[2],
                              s.dF_nT_per_yr};
    if (!std::all_of(std::begin(outputs), std::end(outputs),
                     [](double v) { return std::isfinite(v); })) {
        reportError(Error{ErrorCode::CORRUPT, "model " + s.model->name + " (" +
                                                  s.model->file.string() +
                                                  ") gives a non-finite field or secular "
                                                  "variation here: its coefficients are corrupt"});
        return EXIT_BAD_INPUT;
    }
    const auto iso = time::formatIso8601(*t, 3);
    const double I_deg = s.I_rad * units::DEG_PER_RAD;
    const double D_deg = s.D_rad * units::DEG_PER_RAD;
    if (opts.json) {
        nlohmann::ordered_json j;
        j["model"] = s.model->name;
        j["lat_deg"] = point->lat_deg;
        j["lon_deg"] = point->lon_deg;
        j["alt_m"] = point->alt_m;
        j["north_nT"] = s.field_ned_nT[0];
        j["east_nT"] = s.field_ned_nT[1];
        j["down_nT"] = s.field_ned_nT[2];
        j["H_nT"] = s.H_nT;
        j["F_nT"] = s.F_nT;
        j["I_deg"] = I_deg;
        j["D_deg"] = D_deg;
        // Extensions (interfaces.md allows added keys).
        j["time_utc"] = iso ? *iso : opts.time;
        j["t_unix_s"] = *t;
        j["decimal_year"] = *year;
        j["frame_in"] = std::string(geo::toString(*frame));
        j["itrs_nT"] = s.field_itrs_nT;
        j["sv_ned_nT_per_yr"] = s.sv_ned_nT_per_yr;
        j["dF_nT_per_yr"] = s.dF_nT_per_yr;
        j["sigma_F_nT"] = s.sigmaF_nT;
        nlohmann::json w = nlohmann::json::array();
        if ((s.warnings & field::WARN_TIME_EXTRAPOLATED) != 0) {
            w.push_back("time_extrapolated");
        }
        if ((s.warnings & field::WARN_HEIGHT_EXTRAPOLATED) != 0) {
            w.push_back("height_extrapolated");
        }
        j["warnings"] = w;
        std::printf("%s\n", j.dump(2).c_str());
        return EXIT_OK;
    }
    const field::ModelInfo& m = *s.model;
    std::printf("model     %s (%s; valid %s .. %s, %s .. %s m)\n", m.name.c_str(),
                m.description.c_str(), numberText(m.minTime_year).c_str(),
                numberText(m.maxTime_year).c_str(), numberText(m.minHeight_m).c_str(),
                numberText(m.maxHeight_m).c_str());
    std::printf("time      %s  (decimal year %.6f)\n", iso ? iso->c_str() : opts.time.c_str(),
                *year);
    std::printf("point     lat %.6f deg, lon %.6f deg, alt %.3f m (WGS84; input frame %s)\n",
                point->lat_deg, point->lon_deg, point->alt_m,
                std::string(geo::toString(*frame)).c_str());
    std::printf("field     north %11.1f nT   east %11.1f nT   down %11.1f nT\n", s.field_ned_nT[0],
                s.field_ned_nT[1], s.field_ned_nT[2]);
    std::printf("          H %.1f nT   F %.1f nT   I %.2f deg   D %.2f deg\n", s.H_nT, s.F_nT,
                I_deg, D_deg);
    std::printf("itrs      x %11.1f nT   y %11.1f nT   z %11.1f nT\n", s.field_itrs_nT[0],
                s.field_itrs_nT[1], s.field_itrs_nT[2]);
    std::printf("sv        north %.1f nT/yr   east %.1f nT/yr   down %.1f nT/yr   F %.1f nT/yr\n",
                s.sv_ned_nT_per_yr[0], s.sv_ned_nT_per_yr[1], s.sv_ned_nT_per_yr[2],
                s.dF_nT_per_yr);
    std::printf("sigma_F   %.1f nT (1 sigma of |B_ref|)\n", s.sigmaF_nT);
    if (s.warnings != field::WARN_NONE) {
        std::printf("WARNING   %s: outside the model's validity, extrapolated on request\n",
                    warningsText(s.warnings).c_str());
    }
    return EXIT_OK;
}

std::string todayUtc() {
    const std::time_t now = std::time(nullptr);
    std::tm tm{};
    gmtime_r(&now, &tm);
    char buf[16];
    std::strftime(buf, sizeof buf, "%Y-%m-%d", &tm);
    return buf;
}

/// Writes `bytes` to `target` atomically: a temp file in the same directory, then rename.
Result<void> writeAtomically(const fs::path& target, const std::string& bytes) {
    const fs::path tmp = target.string() + ".tmp." + std::to_string(::getpid());
    {
        std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
        if (!out) {
            return fail(ErrorCode::IO_ERROR, "cannot create " + tmp.string());
        }
        out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
        out.flush();
        if (!out) {
            std::error_code ec;
            fs::remove(tmp, ec);
            return fail(ErrorCode::IO_ERROR, "cannot write " + tmp.string());
        }
    }
    std::error_code ec;
    fs::rename(tmp, target, ec);
    if (ec) {
        fs::remove(tmp, ec);
        return fail(ErrorCode::IO_ERROR,
                    "cannot rename to " + target.string() + ": " + ec.message());
    }
    return {};
}

int runImport(const FieldOptions& opts) {
    auto text = readBoundedFile(opts.importFile, MAX_COEFFICIENT_FILE_BYTES, "coefficient file");
    if (!text) {
        reportError(Error{text.error().code, "import-cof: " + text.error().message});
        return EXIT_BAD_INPUT;
    }
    auto model = field::parseCoefficientFile(*text, opts.importFile);
    if (!model) {
        reportError(model.error());
        return EXIT_BAD_INPUT;
    }
    if (!opts.importName.empty()) {
        model->name = opts.importName;
    }
    if (!opts.importId.empty()) {
        model->id = opts.importId;
    }
    if (auto v = field::validate(*model); !v) {
        reportError(v.error());
        return EXIT_BAD_INPUT;
    }
    const fs::path dir(opts.importOut);
    std::error_code ec;
    fs::create_directories(dir, ec);
    if (ec) {
        reportError(Error{ErrorCode::IO_ERROR,
                          "import-cof: cannot create " + dir.string() + ": " + ec.message()});
        return EXIT_BAD_INPUT;
    }
    const fs::path meta = dir / (model->name + ".wmm");
    const fs::path cof = dir / (model->name + ".wmm.cof");
    if (!opts.force && (fs::exists(meta) || fs::exists(cof))) {
        reportError(Error{ErrorCode::INVALID_ARGUMENT,
                          "import-cof: " + meta.string() + " exists (use --force to replace it)"});
        return EXIT_BAD_INPUT;
    }
    // Coefficients first: the metadata file is what makes a model visible to the search.
    for (const auto& [path, bytes] : {std::pair{cof, field::toWmmCof(*model)},
                                      std::pair{meta, field::toWmmMetadata(*model, todayUtc())}}) {
        if (auto w = writeAtomically(path, bytes); !w) {
            reportError(w.error());
            return EXIT_BAD_INPUT;
        }
    }
    // Read the result back through GeographicLib, so a bad conversion fails here, not later.
    auto check = field::ReferenceField::load(dir, model->name);
    if (!check) {
        reportError(check.error());
        return EXIT_BAD_INPUT;
    }
    std::printf("wrote %s and %s\n", meta.string().c_str(), cof.string().c_str());
    std::printf("model %s (ID %s): %d epoch set(s) + SV, degree %d, valid %s .. %s\n",
                model->name.c_str(), model->id.c_str(), model->numModels, check->info().degree,
                numberText(check->info().minTime_year).c_str(),
                numberText(check->info().maxTime_year).c_str());
    std::printf("use it with: magcal field --model %s --model-dir %s ...\n", model->name.c_str(),
                dir.string().c_str());
    return EXIT_OK;
}

constexpr const char* MODEL_HELP =
    "Field model: 'auto' (default) picks the WMM valid at each sample time: wmm2015v2 for "
    "[2015.0, 2020.0), wmm2020 for [2020.0, 2025.0), wmm2025 for [2025.0, 2030.0] (a boundary "
    "belongs to the newer model). By name: wmm2015, wmm2015v2, wmm2020, wmm2025, wmmhr2025 "
    "(degree 133), igrf13 (1900-2025), igrf14 (1900-2030, heights to 600 km), or an imported "
    "model";

void setupField(CLI::App& sub, ExitCode& exitCode) {
    auto opts = std::make_shared<FieldOptions>();
    sub.footer(
        "Examples:\n"
        "  magcal field --time 2026-12-14T00:00:00Z --frame geodetic --pos 45,-100,400000\n"
        "  magcal field --time @1797206400.5 --frame gcrs --pos 6778137,0,0 --json\n"
        "  magcal field --csv telemetry.csv > with_field.csv\n"
        "  magcal field import-cof WMM.COF --out ~/.local/share/magcal/wmm\n"
        "Validity: the time must lie in the model's [MinTime, MaxTime] (5 years for a WMM) and "
        "the height in [MinHeight, MaxHeight] (-1000 .. 850000 m for WMM, up to 600000 m for "
        "IGRF) unless --allow-extrapolation is given.\n"
        "Model files (NAME.wmm + NAME.wmm.cof) are searched in: each --model-dir, then the "
        "installed share/magcal/wmm, then each directory of $MAGCAL_MODEL_PATH (':'-separated), "
        "then GeographicLib's magnetic directory ($GEOGRAPHICLIB_MAGNETIC_PATH, else "
        "/usr/share/GeographicLib/magnetic).\n"
        "Exit status: 0 ok, 1 bad input (the message names the value, file and line), 2 usage.");
    sub.add_option("--time", opts->time,
                   "Sample time, UTC: ISO 8601 (2026-12-14T00:00:00Z, fractional seconds and "
                   "+hh:mm offsets allowed) or Unix seconds (@1797206400.5)")
        ->type_name("TIME");
    sub.add_option("--frame", opts->frame,
                   "Frame of --pos: geodetic (WGS84 lat_deg,lon_deg,alt_m: degrees and metres "
                   "above the ellipsoid), itrs (ECEF x_m,y_m,z_m), gcrs (J2000/ECI x_m,y_m,z_m, "
                   "IAU 2006/2000A), teme (SGP4 output x_m,y_m,z_m); aliases eci, j2000, ecef, "
                   "lla, eme2000")
        ->type_name("FRAME");
    sub.add_option("--pos", opts->pos,
                   "Position A,B,C: lat_deg,lon_deg,alt_m for geodetic, x_m,y_m,z_m (metres) "
                   "for the Cartesian frames")
        ->type_name("A,B,C");
    sub.add_option("--model", opts->model, MODEL_HELP)
        ->type_name("auto|NAME")
        ->capture_default_str();
    sub.add_flag("--json", opts->json,
                 "Print one JSON object: model, lat_deg, lon_deg, alt_m (the geodetic point "
                 "used), north_nT, east_nT, down_nT, H_nT, F_nT (nT), I_deg, D_deg (degrees), "
                 "plus time_utc, decimal_year, itrs_nT, sv_ned_nT_per_yr, sigma_F_nT, warnings");
    sub.add_option("--csv", opts->csv,
                   "Telemetry CSV in (magcal telemetry CSV, as magcal simulate writes; '-' = "
                   "stdin): time column t_unix_s "
                   "(Unix s) or time_utc (ISO 8601), one position group eci_x_m.. (GCRS, m), "
                   "teme_x_m.. (m), ecef_x_m.. (ITRS, m) or lat_deg,lon_deg,alt_m. Writes the "
                   "rows with ref_* columns appended (nT, degrees, metres)")
        ->type_name("FILE|-");
    sub.add_option("--out", opts->out, "With --csv: write the CSV to FILE instead of stdout")
        ->type_name("FILE");
    sub.add_flag("--strict", opts->strict,
                 "With --csv: a malformed row or a sample outside the model's validity is fatal "
                 "(exit 1) instead of being reported on stderr and skipped/marked");
    sub.add_option("--model-dir", opts->modelDirs,
                   "Directory searched first for NAME.wmm + NAME.wmm.cof (repeatable)")
        ->type_name("DIR");
    sub.add_flag("--allow-extrapolation", opts->allowExtrapolation,
                 "Evaluate outside the model's time span (years) and height range (m); the "
                 "result is flagged (warnings / ref_status)");
    sub.add_option("--dut1", opts->dut1_s,
                   "UT1-UTC in seconds (IERS Bulletin A), |DUT1| <= 1 s; used for gcrs/teme")
        ->type_name("SECONDS")
        ->capture_default_str();
    sub.add_flag("--hold-leap-seconds", opts->holdLeapSeconds,
                 "For gcrs/teme after 2027-01-01 (end of ERFA's leap-second table): assume no "
                 "new leap second (TAI-UTC stays 37 s)");

    CLI::App* imp = sub.add_subcommand(
        "import-cof", "Convert NOAA WMM .COF or IAGA .SHC coefficients to GeographicLib files");
    imp->add_option("FILE", opts->importFile,
                    "NOAA WMM.COF (also WMMHR) or IAGA .SHC (e.g. IGRF14.SHC) coefficient text "
                    "(Gauss coefficients in nT, SV in nT/yr)")

        ->required();
    imp->add_option("--out", opts->importOut,
                    "Directory to write NAME.wmm and NAME.wmm.cof into (created if missing)")
        ->type_name("DIR")
        ->required();
    imp->add_option("--name", opts->importName,
                    "Model name (file stem); default from the file: WMM-2025 -> wmm2025, "
                    "IGRF14.SHC -> igrf14")
        ->type_name("NAME");
    imp->add_option("--id", opts->importId,
                    "8-character ID shared by both files; default e.g. WMM2025A, IGRF14-A")
        ->type_name("ID");
    imp->add_flag("--force", opts->force, "Replace existing files");
    imp->footer(
        "Heights: -1000 .. 850000 m for .COF, -1000 .. 600000 m for .SHC; validity epoch + 5 yr "
        "(.COF) or first .. last epoch (.SHC). The .SHC's last column is a prediction: the SV "
        "is (last - previous) / step, in exact decimal arithmetic.");
    imp->callback([opts, &exitCode] { exitCode = runImport(*opts); });

    sub.callback([opts, imp, &exitCode] {
        if (imp->parsed()) {
            return;
        }
        if (!opts->csv.empty()) {
            if (!opts->time.empty() || !opts->pos.empty() || opts->json) {
                throw CLI::ValidationError("field",
                                           "--csv cannot be combined with --time/--pos/--json");
            }
            auto models = loadModels(*opts);
            if (!models) {
                reportError(models.error());
                exitCode = EXIT_BAD_INPUT;
                return;
            }
            exitCode = runCsv(*opts, *models);
            return;
        }
        exitCode = runPoint(*opts);
    });
}

const bool registered = registerCommand(
    {"field", "Reference field (WMM/IGRF) at a point or along a telemetry CSV; import-cof",
     &setupField});

}  // namespace
}  // namespace magcal::cli::field_cmd
