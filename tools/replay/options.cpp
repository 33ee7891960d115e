/// @file options.cpp
/// @brief The replay's option strings parsed into values once; `checkOptions` (usage errors,
/// exit 2) and `runPipeline` (also the checks that need a value, exit 1) share the parsers.

#include "replay/options.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>

#include <Eigen/LU>  // determinant of the --uncalibrate matrix

#include "calib/params.hpp"
#include "core/text.hpp"
#include "replay/fit.hpp"

namespace magcal::replay {

namespace {

/// `NAME=SET` of --compare.
Result<std::pair<std::string, calib::CalibrationParams>> parseCompare(const std::string& c) {
    const std::size_t eq = c.find('=');
    if (eq == std::string::npos || eq == 0) {
        return fail(ErrorCode::INVALID_ARGUMENT, "--compare '" + c + "': expected NAME=SET");
    }
    auto p = calib::parseSet(c.substr(eq + 1));
    if (!p) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    "--compare '" + c.substr(0, eq) + "': " + p.error().message);
    }
    return std::make_pair(c.substr(0, eq), *p);
}

}  // namespace

std::vector<std::string_view> splitList(std::string_view s, char sep) {
    std::vector<std::string_view> out;
    std::size_t start = 0;
    while (start <= s.size()) {
        const std::size_t p = s.find(sep, start);
        const std::size_t end = p == std::string_view::npos ? s.size() : p;
        out.push_back(text::trim(s.substr(start, end - start), text::SPACE_TAB));
        if (p == std::string_view::npos) {
            break;
        }
        start = p + 1;
    }
    return out;
}

Result<double> parseNumber(std::string_view text, const std::string& what) {
    double v = 0.0;
    const auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
    if (text.empty() || ec != std::errc() || ptr != text.data() + text.size() ||
        !std::isfinite(v)) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    what + ": '" + std::string(text) + "' is not a finite number");
    }
    return v;
}

Result<calib::ModelKind> parseModel(const std::string& m) {
    if (m == "bias") {
        return calib::ModelKind::BIAS;
    }
    if (m == "diag") {
        return calib::ModelKind::DIAG;
    }
    if (m == "sym") {
        return calib::ModelKind::SYM;
    }
    return fail(ErrorCode::INVALID_ARGUMENT, "--model '" + m + "': expected bias, diag or sym");
}

Result<std::vector<std::string>> parseMethods(const std::string& text) {
    const std::vector<std::string>& known = knownMethods();
    std::vector<std::string> out;
    for (auto p : splitList(text, ',')) {
        if (p.empty()) {
            continue;
        }
        const std::string s(p);
        if (s == "all") {
            for (const auto& m : known) {
                if (std::find(out.begin(), out.end(), m) == out.end()) {
                    out.push_back(m);
                }
            }
            continue;
        }
        if (std::find(known.begin(), known.end(), s) == known.end()) {
            std::string list;
            for (const auto& m : known) {
                list += m + ", ";
            }
            return fail(ErrorCode::INVALID_ARGUMENT,
                        "--methods: unknown method '" + s + "' (" + list + "all)");
        }
        if (std::find(out.begin(), out.end(), s) == out.end()) {
            out.push_back(s);
        }
    }
    return out;
}

Result<void> checkOptions(const ReplayOptions& opts) {
    if (auto u = telemetry::parseMagUnit(opts.magUnit); !u) {
        return fail(ErrorCode::INVALID_ARGUMENT, "--mag-unit: " + u.error().message);
    }
    if (auto k = parseModel(opts.model); !k) {
        return tl::unexpected(k.error());
    }
    if (auto m = parseMethods(opts.methods); !m) {
        return tl::unexpected(m.error());
    }
    if (auto s = parseSplit(opts.split); !s) {
        return tl::unexpected(s.error());
    }
    if (opts.uncalibrate) {
        if (auto p = calib::parseSet(*opts.uncalibrate); !p) {
            return fail(ErrorCode::INVALID_ARGUMENT, "--uncalibrate: " + p.error().message);
        }
    }
    for (const auto& c : opts.compare) {
        if (auto p = parseCompare(c); !p) {
            return tl::unexpected(p.error());
        }
    }
    if (opts.hk.size() > calib::MAX_HK) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    "--hk: at most " + std::to_string(calib::MAX_HK) + " columns");
    }
    return {};
}

Result<ParsedOptions> parseOptions(const ReplayOptions& opts) {
    ParsedOptions p;
    auto unit = telemetry::parseMagUnit(opts.magUnit);
    if (!unit) {
        return fail(ErrorCode::INVALID_ARGUMENT, "--mag-unit: " + unit.error().message);
    }
    p.unit = *unit;
    auto kind = parseModel(opts.model);
    if (!kind) {
        return tl::unexpected(kind.error());
    }
    p.kind = *kind;
    auto methods = parseMethods(opts.methods);
    if (!methods) {
        return tl::unexpected(methods.error());
    }
    p.methods = std::move(*methods);
    auto split = parseSplit(opts.split);
    if (!split) {
        return tl::unexpected(split.error());
    }
    p.split = std::move(*split);
    if (opts.uncalibrate) {
        auto set = calib::parseSet(*opts.uncalibrate);
        if (!set) {
            return fail(ErrorCode::INVALID_ARGUMENT, "--uncalibrate: " + set.error().message);
        }
        // The downlink is inverted with this matrix: a singular one cannot be undone.
        if (std::abs(set->matrix.determinant()) < 1e-12) {
            return fail(ErrorCode::INVALID_ARGUMENT,
                        "--uncalibrate '" + *opts.uncalibrate + "': the matrix is singular");
        }
        p.existing = *set;
    }
    for (const auto& c : opts.compare) {
        auto named = parseCompare(c);
        if (!named) {
            return tl::unexpected(named.error());
        }
        p.compares.push_back(std::move(*named));
    }
    if (!(opts.sensorSigma_nT >= 0.0) || !std::isfinite(opts.sensorSigma_nT)) {
        return fail(ErrorCode::INVALID_ARGUMENT, "--sensor-sigma must be finite and >= 0");
    }
    p.threads = std::max(1U, std::min(opts.threads, 64U));
    return p;
}

}  // namespace magcal::replay
