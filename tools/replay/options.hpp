#pragma once
/// @file options.hpp
/// @brief The replay's option strings parsed once into values (unit, model, methods, split,
/// the existing and compared sets), shared by `checkOptions` and `runPipeline`. Internal to
/// magcal_replay (tests include it; `magcal` does not).

#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "calib/types.hpp"
#include "core/result.hpp"
#include "replay/replay.hpp"
#include "replay/split.hpp"
#include "telemetry/telemetry_csv.hpp"

namespace magcal::replay {

/// `s` cut at every `sep`, each item trimmed of spaces and tabs (empty items kept).
std::vector<std::string_view> splitList(std::string_view s, char sep);

/// A finite number that fills all of `text`. The error names `what` and the text.
Result<double> parseNumber(std::string_view text, const std::string& what);

/// `--model bias|diag|sym`.
Result<calib::ModelKind> parseModel(const std::string& m);

/// `--methods LIST`: known names (replay::knownMethods()) and `all`, each once, in order.
Result<std::vector<std::string>> parseMethods(const std::string& text);

/// Every option of ReplayOptions that is a string to parse or a number to check.
struct ParsedOptions {
    telemetry::MagUnit unit{telemetry::MagUnit::NT};
    calib::ModelKind kind{calib::ModelKind::DIAG};
    std::vector<std::string> methods;                  ///< --methods, expanded, each once
    SplitSpec split;                                   ///< --split
    std::optional<calib::CalibrationParams> existing;  ///< --uncalibrate (non-singular)
    std::vector<std::pair<std::string, calib::CalibrationParams>> compares;  ///< --compare
    unsigned threads{1};  ///< --threads clamped to 1..64
};

/// Parses and checks everything runPipeline needs before it reads the file: what checkOptions
/// checks, plus a singular --uncalibrate matrix and --sensor-sigma. Errors name the flag.
Result<ParsedOptions> parseOptions(const ReplayOptions& opts);

}  // namespace magcal::replay
