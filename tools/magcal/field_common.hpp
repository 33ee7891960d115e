#pragma once
/// @file field_common.hpp
/// @brief Shared pieces of `magcal field`: options, model loading from the search path
/// (flag, environment, build tree, install tree), number parsing and output formatting.

#include <array>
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

/// The frame configuration from the options (DUT1, leap-second policy).
geo::FrameConfig frameConfig(const FieldOptions& opts);

/// Prints "magcal field: MESSAGE" to stderr.
void reportError(const Error& e);

/// Runs the CSV stream mode. Returns the exit code.
int runCsv(const FieldOptions& opts, const field::ModelSet& models);

}  // namespace magcal::cli::field_cmd
