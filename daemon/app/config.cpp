// SPDX-License-Identifier: Apache-2.0
#include "app/config.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include <toml++/toml.h>

#include "app/orbit_buffer.hpp"

namespace magcal::daemon {
namespace {

std::string formatDouble(double v) {
    char buf[64];
    auto [end, ec] = std::to_chars(buf, buf + sizeof buf, v);
    std::string s(buf, end);
    if (ec != std::errc{}) {
        return "nan";
    }
    if (s.find_first_of(".eEn") == std::string::npos) {
        s += ".0";  // keep it a TOML float
    }
    return s;
}

std::string formatBound(const ParamSpec& spec, double v) {
    if (spec.type == ValueType::INT) {
        return std::to_string(static_cast<std::int64_t>(v));
    }
    return formatDouble(v);
}

std::string quoteToml(std::string_view s) {
    std::string out = "\"";
    for (char ch : s) {
        switch (ch) {
            case '"':
                out += "\\\"";
                break;
            case '\\':
                out += "\\\\";
                break;
            case '\n':
                out += "\\n";
                break;
            case '\t':
                out += "\\t";
                break;
            default:
                if (static_cast<unsigned char>(ch) < 0x20) {
                    char hex[8];
                    std::snprintf(hex, sizeof hex, "\\u%04x", static_cast<unsigned>(ch));
                    out += hex;
                } else {
                    out += ch;
                }
        }
    }
    return out + "\"";
}

std::string joinChoices(std::span<const std::string_view> choices) {
    std::string out;
    for (std::size_t i = 0; i < choices.size(); ++i) {
        out += (i ? ", " : "");
        out += choices[i];
    }
    return out;
}

std::string rangeText(const ParamSpec& spec) {
    if (!spec.choices.empty()) {
        return "one of: " + joinChoices(spec.choices);
    }
    if (spec.type == ValueType::INT || spec.type == ValueType::FLOAT) {
        std::string r =
            "[" + formatBound(spec, spec.min) + ", " + formatBound(spec, spec.max) + "]";
        if (spec.unit != "-") {
            r += " " + std::string(spec.unit);
        }
        return r;
    }
    if (spec.type == ValueType::BOOL) {
        return "true or false";
    }
    if (spec.type == ValueType::FLOAT_LIST) {
        return "numbers in [" + formatBound(spec, spec.min) + ", " + formatBound(spec, spec.max) +
               "]";
    }
    return "any string";
}

std::string defaultText(const ParamSpec& spec) {
    return std::visit(
        [](const auto& d) -> std::string {
            using D = std::decay_t<decltype(d)>;
            if constexpr (std::is_same_v<D, bool>) {
                return d ? "true" : "false";
            } else if constexpr (std::is_same_v<D, std::int64_t>) {
                return std::to_string(d);
            } else if constexpr (std::is_same_v<D, double>) {
                return formatDouble(d);
            } else if constexpr (std::is_same_v<D, std::string_view>) {
                return quoteToml(d);
            } else if constexpr (std::is_same_v<D, std::span<const double>>) {
                std::string a = "[";
                for (std::size_t i = 0; i < d.size(); ++i) {
                    a += (i ? ", " : "") + formatDouble(d[i]);
                }
                return a + "]";
            } else {
                std::string a = "[";
                for (std::size_t i = 0; i < d.size(); ++i) {
                    a += (i ? ", " : "") + quoteToml(d[i]);
                }
                return a + "]";
            }
        },
        spec.defaultValue);
}

bool isChoice(const ParamSpec& spec, std::string_view v) {
    return spec.choices.empty() ||
           std::find(spec.choices.begin(), spec.choices.end(), v) != spec.choices.end();
}

// Each returns an empty string when the value is acceptable, else why not.
std::string checkInt(const ParamSpec& spec, std::int64_t v) {
    const auto d = static_cast<double>(v);
    if (d < spec.min || d > spec.max || !isChoice(spec, std::to_string(v))) {
        return spec.key() + " = " + std::to_string(v) + " is outside the allowed range " +
               rangeText(spec);
    }
    return {};
}

std::string checkFloat(const ParamSpec& spec, double v) {
    if (!std::isfinite(v) || v < spec.min || v > spec.max) {
        return spec.key() + " = " + formatDouble(v) + " is outside the allowed range " +
               rangeText(spec);
    }
    return {};
}

std::string checkString(const ParamSpec& spec, const std::string& v) {
    if (!isChoice(spec, v)) {
        return spec.key() + " = " + quoteToml(v) + " is not allowed: " + rangeText(spec);
    }
    return {};
}

std::string checkList(const ParamSpec& spec, const std::vector<std::string>& v) {
    std::set<std::string> seen;
    for (const auto& e : v) {
        if (!isChoice(spec, e)) {
            return spec.key() + " contains " + quoteToml(e) +
                   ", which is not allowed: " + rangeText(spec);
        }
        if (!seen.insert(e).second) {
            return spec.key() + " contains " + quoteToml(e) + " twice";
        }
    }
    return {};
}

std::string checkSpec(const ParamSpec& spec, Config& cfg) {
    return std::visit(
        [&](auto bind) -> std::string {
            auto& v = bind(cfg);
            using V = std::decay_t<decltype(v)>;
            if constexpr (std::is_same_v<V, std::int64_t>) {
                return checkInt(spec, v);
            } else if constexpr (std::is_same_v<V, double>) {
                return checkFloat(spec, v);
            } else if constexpr (std::is_same_v<V, std::string>) {
                return checkString(spec, v);
            } else if constexpr (std::is_same_v<V, std::vector<std::string>>) {
                return checkList(spec, v);
            } else if constexpr (std::is_same_v<V, std::vector<double>>) {
                for (std::size_t i = 0; i < v.size(); ++i) {
                    if (!std::isfinite(v[i]) || v[i] < spec.min || v[i] > spec.max) {
                        return spec.key() + "[" + std::to_string(i) + "] = " + formatDouble(v[i]) +
                               " is outside the allowed range " + rangeText(spec);
                    }
                }
                return {};
            } else {
                return {};
            }
        },
        spec.binding);
}

std::string crossCheck(const Config& cfg) {
    if (cfg.policy.gainMin >= cfg.policy.gainMax) {
        return "policy.gain_min = " + formatDouble(cfg.policy.gainMin) +
               " must be below policy.gain_max = " + formatDouble(cfg.policy.gainMax);
    }
    if (cfg.policy.firstSetGainMin >= cfg.policy.firstSetGainMax) {
        return "policy.first_set_gain_min = " + formatDouble(cfg.policy.firstSetGainMin) +
               " must be below policy.first_set_gain_max = " +
               formatDouble(cfg.policy.firstSetGainMax);
    }
    if (cfg.sensor.driver == "rm3100" && cfg.sensor.spiDevice.empty()) {
        return "sensor.spi_device must be set when sensor.driver = \"rm3100\"";
    }
    if (cfg.sensor.driver == "rm3100" && cfg.sensor.drdyChip.empty()) {
        return "sensor.drdy_chip must be set when sensor.driver = \"rm3100\"";
    }
    if (cfg.field.model.empty()) {
        return "field.model must be \"auto\" or a model name, not empty";
    }
    if (cfg.calibration.estimators.empty()) {
        // [] would leave nothing learning: the daemon would run with its active set forever.
        return "calibration.estimators = [] is not allowed: name at least one of sgd, sgd-pre, "
               "rls, ekf (the first one feeds the policy)";
    }
    if (cfg.sensor.dcmBodySensor.size() != 9) {
        return "sensor.dcm_body_sensor must have 9 numbers (row-major 3x3), not " +
               std::to_string(cfg.sensor.dcmBodySensor.size());
    }
    for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) {
            double dot = 0.0;  // (D D^T)_rc must be the identity: rows orthonormal
            for (int k = 0; k < 3; ++k) {
                dot += cfg.sensor.dcmBodySensor[static_cast<std::size_t>(3 * r + k)] *
                       cfg.sensor.dcmBodySensor[static_cast<std::size_t>(3 * c + k)];
            }
            if (std::abs(dot - (r == c ? 1.0 : 0.0)) > 1e-6) {
                return "sensor.dcm_body_sensor is not orthonormal: row " + std::to_string(r + 1) +
                       " . row " + std::to_string(c + 1) + " = " + formatDouble(dot);
            }
        }
    }
    {
        // Orthonormal rows allow a reflection (det -1): it would mirror the sun vector into the
        // sensor frame. A rotation has det +1.
        const auto& d = cfg.sensor.dcmBodySensor;
        const double det = d[0] * (d[4] * d[8] - d[5] * d[7]) - d[1] * (d[3] * d[8] - d[5] * d[6]) +
                           d[2] * (d[3] * d[7] - d[4] * d[6]);
        if (det < 0.0) {
            return "sensor.dcm_body_sensor is a reflection (determinant " + formatDouble(det) +
                   "), not a rotation";
        }
    }
    if (cfg.calibration.hkChannels.size() > HK_MAX_REGRESSORS) {
        return "calibration.hk_channels has " + std::to_string(cfg.calibration.hkChannels.size()) +
               " channels, at most " + std::to_string(HK_MAX_REGRESSORS) +
               " (idl HK_MAX_TERMS: a set with more could not be published)";
    }
    if (cfg.orbit.maxGap_s < cfg.orbit.stalenessLimit_s) {
        return "orbit.max_gap_s = " + formatDouble(cfg.orbit.maxGap_s) +
               " must not be below orbit.staleness_limit_s = " +
               formatDouble(cfg.orbit.stalenessLimit_s);
    }
    return {};
}

std::string where(std::string_view source, const toml::source_region& region) {
    std::string s(source);
    if (region.begin.line > 0) {
        s += ":" + std::to_string(region.begin.line);
    }
    return s + ": ";
}

std::string_view tomlTypeName(const toml::node& n) {
    switch (n.type()) {
        case toml::node_type::table:
            return "a table";
        case toml::node_type::array:
            return "an array";
        case toml::node_type::string:
            return "a string";
        case toml::node_type::integer:
            return "an integer";
        case toml::node_type::floating_point:
            return "a float";
        case toml::node_type::boolean:
            return "a boolean";
        default:
            return "a date/time";
    }
}

// Assign one TOML node to the spec's member; returns why not, if it cannot.
std::string assignNode(const ParamSpec& spec, const toml::node& node, Config& cfg) {
    const std::string typeErr = spec.key() + " must be " + std::string(toString(spec.type)) +
                                ", not " + std::string(tomlTypeName(node));
    return std::visit(
        [&](auto bind) -> std::string {
            auto& v = bind(cfg);
            using V = std::decay_t<decltype(v)>;
            if constexpr (std::is_same_v<V, bool>) {
                const auto* b = node.as_boolean();
                if (!b) {
                    return typeErr;
                }
                v = b->get();
            } else if constexpr (std::is_same_v<V, std::int64_t>) {
                const auto* i = node.as_integer();
                if (!i) {
                    return typeErr;
                }
                v = i->get();
            } else if constexpr (std::is_same_v<V, double>) {
                if (const auto* f = node.as_floating_point()) {
                    v = f->get();
                } else if (const auto* i = node.as_integer()) {
                    v = static_cast<double>(i->get());
                } else {
                    return typeErr;
                }
            } else if constexpr (std::is_same_v<V, std::string>) {
                const auto* s = node.as_string();
                if (!s) {
                    return typeErr;
                }
                v = s->get();
            } else if constexpr (std::is_same_v<V, std::vector<double>>) {
                const auto* a = node.as_array();
                if (!a) {
                    return typeErr;
                }
                v.clear();
                for (const auto& e : *a) {
                    if (const auto* f = e.as_floating_point()) {
                        v.push_back(f->get());
                    } else if (const auto* i = e.as_integer()) {
                        v.push_back(static_cast<double>(i->get()));
                    } else {
                        return spec.key() + " must be an array of numbers, but has " +
                               std::string(tomlTypeName(e));
                    }
                }
            } else {
                const auto* a = node.as_array();
                if (!a) {
                    return typeErr;
                }
                v.clear();
                for (const auto& e : *a) {
                    const auto* s = e.as_string();
                    if (!s) {
                        return spec.key() + " must be an array of strings, but has " +
                               std::string(tomlTypeName(e));
                    }
                    v.push_back(s->get());
                }
            }
            return {};
        },
        spec.binding);
}

}  // namespace

bool payloadScreenOn(const CalibrationConfig& c) noexcept {
    if (c.payloadScreenKind != PayloadScreen::AUTO) {
        return c.payloadScreenKind == PayloadScreen::ON;
    }
    return std::find(c.hkChannelIds.begin(), c.hkChannelIds.end(), HK_PAYLOAD_CURRENT_A) ==
           c.hkChannelIds.end();
}

std::string_view toString(ValueType type) noexcept {
    switch (type) {
        case ValueType::BOOL:
            return "a boolean";
        case ValueType::INT:
            return "an integer";
        case ValueType::FLOAT:
            return "a number";
        case ValueType::STRING:
            return "a string";
        case ValueType::STRING_LIST:
            return "an array of strings";
        case ValueType::FLOAT_LIST:
            return "an array of numbers";
    }
    return "?";
}

std::string ParamSpec::key() const {
    return std::string(section) + "." + std::string(name);
}

const ParamSpec* findParam(std::string_view key) noexcept {
    for (const auto& spec : configSchema()) {
        if (key.size() == spec.section.size() + 1 + spec.name.size() &&
            key.substr(0, spec.section.size()) == spec.section && key[spec.section.size()] == '.' &&
            key.substr(spec.section.size() + 1) == spec.name) {
            return &spec;
        }
    }
    return nullptr;
}

Config defaultConfig() {
    Config cfg;
    for (const auto& spec : configSchema()) {
        std::visit(
            [&](auto bind) {
                auto& v = bind(cfg);
                using V = std::decay_t<decltype(v)>;
                if constexpr (std::is_same_v<V, bool>) {
                    v = std::get<bool>(spec.defaultValue);
                } else if constexpr (std::is_same_v<V, std::int64_t>) {
                    v = std::get<std::int64_t>(spec.defaultValue);
                } else if constexpr (std::is_same_v<V, double>) {
                    v = std::get<double>(spec.defaultValue);
                } else if constexpr (std::is_same_v<V, std::string>) {
                    v = std::string(std::get<std::string_view>(spec.defaultValue));
                } else if constexpr (std::is_same_v<V, std::vector<double>>) {
                    const auto d = std::get<std::span<const double>>(spec.defaultValue);
                    v.assign(d.begin(), d.end());
                } else {
                    v.clear();
                    for (auto e : std::get<std::span<const std::string_view>>(spec.defaultValue)) {
                        v.emplace_back(e);
                    }
                }
            },
            spec.binding);
    }
    resolveChoices(cfg);
    return cfg;
}

Result<void> validateConfig(const Config& cfgIn) {
    Config cfg = cfgIn;  // the bindings take a mutable reference
    for (const auto& spec : configSchema()) {
        if (auto why = checkSpec(spec, cfg); !why.empty()) {
            return fail(ErrorCode::INVALID_ARGUMENT, why);
        }
    }
    if (auto why = crossCheck(cfg); !why.empty()) {
        return fail(ErrorCode::INVALID_ARGUMENT, why);
    }
    return {};
}

Result<Config> parseConfig(std::string_view text, std::string_view sourceName) {
    toml::table root;
    try {
        root = toml::parse(text, sourceName);
    } catch (const toml::parse_error& e) {
        return fail(ErrorCode::CORRUPT, where(sourceName, e.source()) +
                                            "TOML syntax error: " + std::string(e.description()));
    }
    Config cfg = defaultConfig();
    for (const auto& [sectionKey, sectionNode] : root) {
        const std::string section(sectionKey.str());
        const auto* table = sectionNode.as_table();
        const bool known = std::any_of(configSchema().begin(), configSchema().end(),
                                       [&](const ParamSpec& s) { return s.section == section; });
        if (!known) {
            return fail(ErrorCode::INVALID_ARGUMENT, where(sourceName, sectionKey.source()) +
                                                         "unknown section [" + section + "]");
        }
        if (!table) {
            return fail(ErrorCode::INVALID_ARGUMENT,
                        where(sourceName, sectionNode.source()) + section + " must be a table [" +
                            section + "], not " + std::string(tomlTypeName(sectionNode)));
        }
        for (const auto& [key, node] : *table) {
            const std::string full = section + "." + std::string(key.str());
            const ParamSpec* spec = findParam(full);
            if (!spec) {
                return fail(ErrorCode::INVALID_ARGUMENT,
                            where(sourceName, key.source()) + "unknown key " + full);
            }
            std::string why = assignNode(*spec, node, cfg);
            if (why.empty()) {
                why = checkSpec(*spec, cfg);
            }
            if (!why.empty()) {
                return fail(ErrorCode::INVALID_ARGUMENT, where(sourceName, node.source()) + why);
            }
        }
    }
    if (auto why = crossCheck(cfg); !why.empty()) {
        return fail(ErrorCode::INVALID_ARGUMENT, std::string(sourceName) + ": " + why);
    }
    resolveChoices(cfg);
    return cfg;
}

Result<Config> loadConfigFile(const std::string& path) {
    // A directory opens and reads as empty (the defaults would run silently), and a device such
    // as /dev/zero never ends: only a regular file is read, and at most CONFIG_FILE_MAX_BYTES.
    std::error_code ec;
    const auto status = std::filesystem::status(path, ec);
    if (ec || !std::filesystem::exists(status)) {
        return fail(ErrorCode::NOT_FOUND, "cannot open config file " + path);
    }
    if (std::filesystem::is_directory(status)) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    "config file " + path + " is a directory, not a TOML file");
    }
    std::ifstream in(path, std::ios::binary);
    if (!in) {
        return fail(ErrorCode::NOT_FOUND, "cannot open config file " + path);
    }
    std::string text;
    char buf[8192];
    while (in.read(buf, sizeof buf) || in.gcount() > 0) {
        text.append(buf, static_cast<std::size_t>(in.gcount()));
        if (text.size() > CONFIG_FILE_MAX_BYTES) {
            return fail(ErrorCode::INVALID_ARGUMENT, "config file " + path + " is longer than " +
                                                         std::to_string(CONFIG_FILE_MAX_BYTES) +
                                                         " bytes (the limit)");
        }
    }
    if (in.bad()) {
        return fail(ErrorCode::IO_ERROR, "cannot read config file " + path);
    }
    return parseConfig(text, path);
}

Result<void> setConfigValue(Config& cfg, std::string_view key, std::string_view value) {
    const ParamSpec* spec = findParam(key);
    if (!spec) {
        return fail(ErrorCode::INVALID_ARGUMENT, "unknown key " + std::string(key));
    }
    const std::string bad = std::string(key) + " = \"" + std::string(value) + "\" is not " +
                            std::string(toString(spec->type));
    Config next = cfg;
    std::string why = std::visit(
        [&](auto bind) -> std::string {
            auto& v = bind(next);
            using V = std::decay_t<decltype(v)>;
            if constexpr (std::is_same_v<V, bool>) {
                if (value == "true") {
                    v = true;
                } else if (value == "false") {
                    v = false;
                } else {
                    return bad;
                }
            } else if constexpr (std::is_same_v<V, std::int64_t> || std::is_same_v<V, double>) {
                V parsed{};
                const char* first = value.data();
                const char* last = value.data() + value.size();
                auto [ptr, ec] = std::from_chars(first, last, parsed);
                if (ec != std::errc{} || ptr != last || value.empty()) {
                    return bad;
                }
                v = parsed;
            } else if constexpr (std::is_same_v<V, std::string>) {
                v = std::string(value);
            } else if constexpr (std::is_same_v<V, std::vector<double>>) {
                v.clear();
                std::string_view rest = value;
                while (!rest.empty()) {
                    const auto comma = rest.find(',');
                    std::string_view item = rest.substr(0, comma);
                    while (!item.empty() && item.front() == ' ') {
                        item.remove_prefix(1);
                    }
                    double parsed = 0.0;
                    auto [ptr, ec] =
                        std::from_chars(item.data(), item.data() + item.size(), parsed);
                    if (ec != std::errc{} || ptr != item.data() + item.size() || item.empty()) {
                        return bad;
                    }
                    v.push_back(parsed);
                    rest = comma == std::string_view::npos ? std::string_view{}
                                                           : rest.substr(comma + 1);
                }
            } else {
                v.clear();
                std::string_view rest = value;
                while (!rest.empty()) {
                    const auto comma = rest.find(',');
                    v.emplace_back(rest.substr(0, comma));
                    rest = comma == std::string_view::npos ? std::string_view{}
                                                           : rest.substr(comma + 1);
                }
            }
            return {};
        },
        spec->binding);
    if (why.empty()) {
        why = checkSpec(*spec, next);
    }
    if (why.empty()) {
        why = crossCheck(next);
    }
    if (!why.empty()) {
        return fail(ErrorCode::INVALID_ARGUMENT, why);
    }
    resolveChoices(next);
    cfg = std::move(next);
    return {};
}

std::string dumpConfig(const Config& cfgIn) {
    Config cfg = cfgIn;
    std::string out =
        "# magcald configuration (magcald --dump-config). Every key is optional; a key that is\n"
        "# left out takes the default shown. Unknown keys are errors.\n";
    std::string_view section;
    for (const auto& spec : configSchema()) {
        if (spec.section != section) {
            section = spec.section;
            out += "\n[" + std::string(section) + "]\n";
        }
        out += "# " + std::string(spec.description) + "\n";
        out += "# unit: " + std::string(spec.unit) + "; allowed: " + rangeText(spec) +
               "; default: " + defaultText(spec);
        out += spec.reloadable ? "; reloadable on SIGHUP\n" : "; needs a restart\n";
        out += std::string(spec.name) + " = ";
        out += std::visit(
            [&](auto bind) -> std::string {
                auto& v = bind(cfg);
                using V = std::decay_t<decltype(v)>;
                if constexpr (std::is_same_v<V, bool>) {
                    return v ? "true" : "false";
                } else if constexpr (std::is_same_v<V, std::int64_t>) {
                    return std::to_string(v);
                } else if constexpr (std::is_same_v<V, double>) {
                    return formatDouble(v);
                } else if constexpr (std::is_same_v<V, std::string>) {
                    return quoteToml(v);
                } else if constexpr (std::is_same_v<V, std::vector<double>>) {
                    std::string a = "[";
                    for (std::size_t i = 0; i < v.size(); ++i) {
                        a += (i ? ", " : "") + formatDouble(v[i]);
                    }
                    return a + "]";
                } else {
                    std::string a = "[";
                    for (std::size_t i = 0; i < v.size(); ++i) {
                        a += (i ? ", " : "") + quoteToml(v[i]);
                    }
                    return a + "]";
                }
            },
            spec.binding);
        out += "\n";
    }
    return out;
}

std::string resolveStateDir(const Config& cfg, const char* stateDirectoryEnv) {
    if (!cfg.state.dir.empty()) {
        return cfg.state.dir;
    }
    if (stateDirectoryEnv != nullptr && stateDirectoryEnv[0] != '\0') {
        const std::string_view env(stateDirectoryEnv);
        return std::string(env.substr(0, env.find(':')));
    }
    return "/var/lib/magcald";
}

ConfigDiff diffConfig(const Config& beforeIn, const Config& afterIn) {
    Config before = beforeIn;
    Config after = afterIn;
    ConfigDiff diff;
    for (const auto& spec : configSchema()) {
        const bool same =
            std::visit([&](auto bind) { return bind(before) == bind(after); }, spec.binding);
        if (!same) {
            diff.changed.push_back(spec.key());
            if (!spec.reloadable) {
                diff.needRestart.push_back(spec.key());
            }
        }
    }
    return diff;
}

}  // namespace magcal::daemon
