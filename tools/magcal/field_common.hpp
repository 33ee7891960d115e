#pragma once
/// @file field_common.hpp
/// @brief Shared pieces of `magcal field`: options, model loading from the search path
/// (flag, environment, build tree, install tree), number parsing and output formatting.

#include <array>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/result.hpp"
#include "field/model_catalogue.hpp"
#include "geo/frames.hpp"

namespace magcal::cli::field_cmd {

/// Everything the `field` sub-command and its modes take.
struct FieldOptions {
    std::string time;                    ///< --time TIME
    std::string frame;                   ///< --frame NAME
    std::string pos;                     ///< --pos A,B,C
    std::string model{"auto"};           ///< --model auto|NAME
    bool json{false};                    ///< --json
    std::string csv;                     ///< --csv FILE|-
    std::vector<std::string> modelDirs;  ///< --model-dir DIR (repeatable)
    bool allowExtrapolation{false};      ///< --allow-extrapolation
    bool holdLeapSeconds{false};         ///< --hold-leap-seconds
    double dut1_s{0.0};                  ///< --dut1 S
    bool strict{false};                  ///< --strict (CSV)
    std::string out;                     ///< --out FILE (CSV output; default stdout)
    // import-cof
    std::string importFile;  ///< positional FILE
    std::string importOut;   ///< --out DIR
    std::string importName;  ///< --name NAME
    std::string importId;    ///< --id ID
    bool force{false};       ///< --force
};

/// The search path of model_catalogue.hpp: --model-dir flags, the installed data directory,
/// MAGCAL_MODEL_PATH, GeographicLib's magnetic directory (and the source tree from the build tree).
std::vector<std::filesystem::path> searchPath(const FieldOptions& opts);

/// Parses a finite decimal number; the message names `what` and the text.
Result<double> parseNumber(std::string_view text, std::string_view what);

/// Parses "A,B,C" into three finite numbers.
Result<std::array<double, 3>> parseTriple(std::string_view text, std::string_view what);

/// The largest coefficient file `import-cof` reads [bytes]; WMMHR.COF (degree 133) is 0.6 MB.
inline constexpr std::uint64_t MAX_COEFFICIENT_FILE_BYTES = 64U << 20;
/// The longest CSV row `--csv` reads [bytes] (lib/telemetry's chunk size, as `replay`).
inline constexpr std::size_t MAX_CSV_LINE_BYTES = 1U << 20;

/// Checks a geodetic position: latitude in [-90, 90] deg and longitude in [-180, 360] deg
/// (east-positive, either convention). Anything else is refused rather than wrapped: lon 400 or
/// 1e9 is a unit or column mistake, not a place.
/// @param[in] lat_deg, lon_deg [deg]
/// @param[in] what  the source for the message, e.g. "--pos" or "lon_deg"
Result<void> checkLatLon(double lat_deg, double lon_deg, std::string_view what);

/// The frame configuration from the options (DUT1, leap-second policy).
geo::FrameConfig frameConfig(const FieldOptions& opts);

/// Prints "magcal field: MESSAGE" to stderr.
void reportError(const Error& e);

/// Runs the CSV stream mode. Returns the exit code.
int runCsv(const FieldOptions& opts, const field::ModelSet& models);

}  // namespace magcal::cli::field_cmd
