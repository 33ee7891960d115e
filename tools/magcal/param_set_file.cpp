/// @file param_set_file.cpp
#include "param_set_file.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "bounded_read.hpp"
#include "dds/names.hpp"
#include "dds_cli.hpp"

namespace magcal::cli {

namespace {

using nlohmann::json;

std::string at(std::string_view where, const std::string& key) {
    return std::string(where) + ": " + key;
}

/// A value for a message: its JSON text, cut after 60 characters (a bad value may be a
/// megabyte-long array); invalid UTF-8 is replaced rather than thrown on.
std::string brief(const json& v) {
    constexpr std::size_t MAX_CHARS = 60;
    std::string text = v.dump(-1, ' ', false, json::error_handler_t::replace);
    if (text.size() > MAX_CHARS) {
        text.resize(MAX_CHARS);
        text += "... (" + std::string(v.type_name()) + ")";
    }
    return text;
}

/// The optional unsigned 32-bit `key` of `obj` (a sensor id): nullopt when absent, an error
/// naming the key and value when it is not an integer in [0, 2^32 - 1].
Result<std::optional<std::uint32_t>> optionalU32(const json& obj, const char* key,
                                                 std::string_view where, const std::string& path) {
    const auto it = obj.find(key);
    if (it == obj.end()) {
        return std::optional<std::uint32_t>{};
    }
    const bool integral = it->is_number_unsigned() || (it->is_number_integer() && *it >= 0);
    if (!integral || it->get<std::uint64_t>() > std::numeric_limits<std::uint32_t>::max()) {
        return fail(ErrorCode::INVALID_ARGUMENT, at(where, path + key) + " = " + brief(*it) +
                                                     " is not an integer in [0, 4294967295]");
    }
    return std::optional<std::uint32_t>(static_cast<std::uint32_t>(it->get<std::uint64_t>()));
}

/// Read exactly N finite numbers from doc[key].
template <std::size_t N>
Result<void> numbers(const json& obj, const char* key, double (&out)[N], std::string_view where,
                     const std::string& path) {
    const auto it = obj.find(key);
    if (it == obj.end()) {
        return fail(ErrorCode::INVALID_ARGUMENT, at(where, path + key) + " is missing");
    }
    if (!it->is_array() || it->size() != N) {
        return fail(ErrorCode::INVALID_ARGUMENT, at(where, path + key) + " must be an array of " +
                                                     std::to_string(N) + " numbers, got " +
                                                     brief(*it));
    }
    for (std::size_t i = 0; i < N; ++i) {
        const auto& v = (*it)[i];
        if (!v.is_number() || !std::isfinite(v.get<double>())) {
            return fail(ErrorCode::INVALID_ARGUMENT, at(where, path + key) + "[" +
                                                         std::to_string(i) + "] = " + brief(v) +
                                                         " is not a finite number");
        }
        out[i] = v.get<double>();
    }
    return {};
}

Result<magcal_ModelKind> modelFrom(const json& obj, std::string_view where,
                                   const std::string& path) {
    const auto it = obj.find("model");
    if (it == obj.end() || !it->is_string()) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    at(where, path + "model") + " is missing (bias, diag or sym)");
    }
    const auto name = it->get<std::string>();
    for (auto k : {magcal_MODEL_BIAS, magcal_MODEL_DIAG, magcal_MODEL_SYM}) {
        if (magcal::dds::toString(k) == name) {
            return k;
        }
    }
    return fail(ErrorCode::INVALID_ARGUMENT,
                at(where, path + "model") + " = '" + name + "' (expected bias, diag or sym)");
}

/// A housekeeping channel by its IDL name ("payload-current-a") or its replay CSV column
/// ("payload_current_a", "temp_c").
Result<magcal_HkChannel> channelFrom(const std::string& name, std::string_view where,
                                     const std::string& path) {
    std::string norm = name;
    for (auto& ch : norm) {
        ch = ch == '_' ? '-' : ch;
    }
    if (norm == "temp-c") {
        return magcal_HK_CHANNEL_TEMPERATURE_C;
    }
    for (int v = magcal_HK_CHANNEL_PAYLOAD_CURRENT_A; v <= magcal_HK_CHANNEL_AUX_3; ++v) {
        if (magcal::dds::toString(static_cast<magcal_HkChannel>(v)) == norm) {
            return static_cast<magcal_HkChannel>(v);
        }
    }
    return fail(ErrorCode::INVALID_ARGUMENT,
                at(where, path) + ": housekeeping channel '" + name +
                    "' has no daemon input (payload_current_a, array_current_a, temp_c, "
                    "mtq-x-am2.., aux-0..)");
}

Result<void> addHk(magcal_ParamSet& out, unsigned& used, magcal_HkChannel ch, const json& coeff,
                   std::string_view where, const std::string& path) {
    if (used >= magcal_HK_MAX_TERMS) {
        return fail(ErrorCode::INVALID_ARGUMENT, at(where, path) + ": more than " +
                                                     std::to_string(magcal_HK_MAX_TERMS) +
                                                     " housekeeping terms");
    }
    json wrap = {{"c", coeff}};
    double c[3] = {};
    if (auto r = numbers(wrap, "c", c, where, path); !r) {
        return r;
    }
    if (c[0] == 0.0 && c[1] == 0.0 && c[2] == 0.0) {
        return {};  // replay writes unused terms as zeros
    }
    out.hk_channel[used] = ch;
    for (unsigned i = 0; i < 3; ++i) {
        out.hk_coeff_S_nT_per_unit[3 * used + i] = c[i];
    }
    ++used;
    return {};
}

/// A bare ParamSet as `magcal params --json` prints it inside "set".
Result<magcal_ParamSet> fromParamSetJson(const json& s, std::string_view where,
                                         const std::string& path) {
    magcal_ParamSet out{};
    auto model = modelFrom(s, where, path);
    if (!model) {
        return tl::unexpected(model.error());
    }
    out.model = *model;
    if (auto r = numbers(s, "matrix", out.matrix, where, path); !r) {
        return tl::unexpected(r.error());
    }
    if (auto r = numbers(s, "offset_S_nT", out.offset_S_nT, where, path); !r) {
        return tl::unexpected(r.error());
    }
    unsigned used = 0;
    if (const auto hk = s.find("hk"); hk != s.end() && !hk->is_array()) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    at(where, path + "hk") + " must be an array, got " + brief(*hk));
    }
    if (const auto hk = s.find("hk"); hk != s.end()) {
        for (std::size_t k = 0; k < hk->size(); ++k) {
            const auto& term = (*hk)[k];
            const std::string p = path + "hk[" + std::to_string(k) + "]";
            if (!term.is_object() || !term.contains("channel") || !term["channel"].is_string() ||
                !term.contains("coeff_S_nT_per_unit")) {
                return fail(ErrorCode::INVALID_ARGUMENT,
                            at(where, p) + " needs \"channel\" and \"coeff_S_nT_per_unit\"");
            }
            auto ch = channelFrom(term["channel"].get<std::string>(), where, p);
            if (!ch) {
                return tl::unexpected(ch.error());
            }
            if (auto r = addHk(out, used, *ch, term["coeff_S_nT_per_unit"], where, p); !r) {
                return tl::unexpected(r.error());
            }
        }
    }
    return out;
}

/// One entry of a replay report's "sets".
Result<magcal_ParamSet> fromReplaySet(const json& s, std::string_view where,
                                      const std::string& path) {
    magcal_ParamSet out{};
    auto model = modelFrom(s, where, path);
    if (!model) {
        return tl::unexpected(model.error());
    }
    out.model = *model;
    const auto params = s.find("params");
    if (params == s.end() || !params->is_object()) {
        return fail(ErrorCode::INVALID_ARGUMENT, at(where, path + "params") + " is missing");
    }
    const std::string pp = path + "params.";
    if (auto r = numbers(*params, "matrix", out.matrix, where, pp); !r) {
        return tl::unexpected(r.error());
    }
    if (auto r = numbers(*params, "offset_nT", out.offset_S_nT, where, pp); !r) {
        return tl::unexpected(r.error());
    }
    unsigned used = 0;
    if (const auto hk = params->find("hk_nT_per_unit"); hk != params->end() && !hk->is_object()) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    at(where, pp + "hk_nT_per_unit") + " must be an object, got " + brief(*hk));
    }
    if (const auto hk = params->find("hk_nT_per_unit"); hk != params->end()) {
        for (const auto& [col, coeff] : hk->items()) {
            const std::string p = pp + "hk_nT_per_unit." + col;
            auto ch = channelFrom(col, where, p);
            if (!ch) {
                return tl::unexpected(ch.error());
            }
            if (auto r = addHk(out, used, *ch, coeff, where, p); !r) {
                return tl::unexpected(r.error());
            }
        }
    }
    return out;
}

Result<magcal_ParamSet> fromReplayReport(const json& doc, std::string_view selector,
                                         std::string_view where) {
    const auto& sets = doc["sets"];
    std::string names;
    for (std::size_t i = 0; i < sets.size(); ++i) {
        const std::string p = "sets[" + std::to_string(i) + "]";
        if (!sets[i].is_object()) {
            return fail(ErrorCode::INVALID_ARGUMENT,
                        at(where, p) + " must be an object, got " + brief(sets[i]));
        }
        std::string name;
        if (const auto n = sets[i].find("name"); n != sets[i].end()) {
            if (!n->is_string()) {
                return fail(ErrorCode::INVALID_ARGUMENT,
                            at(where, p + ".name") + " must be a string, got " + brief(*n));
            }
            name = n->get<std::string>();
        }
        names += (names.empty() ? "" : ", ") + name;
        if (!selector.empty() && name == selector) {
            return fromReplaySet(sets[i], where, "sets[" + std::to_string(i) + "].");
        }
    }
    if (selector.empty() && sets.size() == 1) {
        return fromReplaySet(sets[0], where, "sets[0].");
    }
    if (selector.empty()) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    std::string(where) + " is a replay report with " + std::to_string(sets.size()) +
                        " sets: choose one with " + std::string(where) + "#NAME (" + names + ")");
    }
    return fail(ErrorCode::NOT_FOUND, std::string(where) + ": no set named '" +
                                          std::string(selector) + "' (" + names + ")");
}

Result<magcal_ParamSet> fromParamsArray(const json& doc, std::string_view selector,
                                        std::optional<std::uint32_t> sensor,
                                        std::string_view where) {
    std::optional<std::uint32_t> want = sensor;
    if (!selector.empty()) {
        try {
            std::size_t used = 0;
            want = static_cast<std::uint32_t>(std::stoul(std::string(selector), &used));
            if (used != selector.size()) {
                throw std::invalid_argument("trailing");
            }
        } catch (const std::exception&) {
            return fail(ErrorCode::INVALID_ARGUMENT, std::string(where) + "#" +
                                                         std::string(selector) +
                                                         ": a params array is chosen from by "
                                                         "sensor id (a number)");
        }
    }
    if (!want && doc.size() != 1) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    std::string(where) + " holds " + std::to_string(doc.size()) +
                        " sensors' sets: choose one with --sensor ID or " + std::string(where) +
                        "#ID");
    }
    for (std::size_t i = 0; i < doc.size(); ++i) {
        const auto& e = doc[i];
        if (!e.is_object() || !e.contains("set")) {
            return fail(ErrorCode::INVALID_ARGUMENT,
                        at(where, "[" + std::to_string(i) + "].set") + " is missing");
        }
        auto id = optionalU32(e, "sensor_id", where, "[" + std::to_string(i) + "].");
        if (!id) {
            return tl::unexpected(id.error());
        }
        if (!want || id->value_or(0U) == *want) {
            return fromParamSetJson(e["set"], where, "[" + std::to_string(i) + "].set.");
        }
    }
    return fail(ErrorCode::NOT_FOUND,
                std::string(where) + ": no set for sensor " + std::to_string(*want));
}

}  // namespace

Result<magcal_ParamSet> paramSetFromJson(const json& doc, std::string_view selector,
                                         std::optional<std::uint32_t> sensor,
                                         std::string_view where) {
    if (doc.is_array()) {
        return fromParamsArray(doc, selector, sensor, where);
    }
    if (!doc.is_object()) {
        return fail(ErrorCode::INVALID_ARGUMENT, std::string(where) +
                                                     ": expected a JSON object or array, got " +
                                                     std::string(doc.type_name()));
    }
    if (doc.contains("sets") && doc["sets"].is_array()) {
        return fromReplayReport(doc, selector, where);
    }
    if (doc.contains("set") && doc["set"].is_object()) {
        auto id = optionalU32(doc, "sensor_id", where, "");
        if (!id) {
            return tl::unexpected(id.error());
        }
        if (!selector.empty() && *id && std::to_string(**id) != selector) {
            return fail(ErrorCode::NOT_FOUND, std::string(where) + ": holds sensor " +
                                                  std::to_string(**id) + ", not " +
                                                  std::string(selector));
        }
        return fromParamSetJson(doc["set"], where, "set.");
    }
    if (doc.contains("matrix")) {
        return fromParamSetJson(doc, where, "");
    }
    return fail(ErrorCode::INVALID_ARGUMENT,
                std::string(where) +
                    ": not a parameter-set document (no \"sets\", \"set\" or \"matrix\" key)");
}

std::optional<std::size_t> jsonTooDeep(std::string_view text, std::size_t maxDepth) {
    std::size_t depth = 0;
    bool inString = false;
    for (std::size_t i = 0; i < text.size(); ++i) {
        const char c = text[i];
        if (inString) {
            if (c == '\\') {
                ++i;  // the escaped character cannot end the string
            } else if (c == '"') {
                inString = false;
            }
        } else if (c == '"') {
            inString = true;
        } else if (c == '[' || c == '{') {
            if (++depth > maxDepth) {
                return i;
            }
        } else if ((c == ']' || c == '}') && depth > 0) {
            --depth;
        }
    }
    return std::nullopt;
}

Result<magcal_ParamSet> paramSetFromText(std::string_view body, std::string_view selector,
                                         std::optional<std::uint32_t> sensor,
                                         std::string_view where) {
    const std::string path(where);
    const auto first = body.find_first_not_of(" \t\r\n");
    if (first != std::string::npos && (body[first] == '{' || body[first] == '[')) {
        // nlohmann's parser is iterative, but dump() and the destructor of older releases
        // recurse: a document of 80 000 nested arrays overflowed the stack. No valid parameter
        // set nests deeper than a few levels.
        if (const auto deep = jsonTooDeep(body, MAX_PARAM_SET_JSON_DEPTH)) {
            const auto line = 1 + std::count(body.begin(), body.begin() + *deep, '\n');
            return fail(ErrorCode::INVALID_ARGUMENT,
                        path + ":" + std::to_string(line) + ": JSON nested deeper than " +
                            std::to_string(MAX_PARAM_SET_JSON_DEPTH) + " levels");
        }
        const json doc = json::parse(body, nullptr, /*allow_exceptions=*/false);
        if (doc.is_discarded()) {
            return fail(ErrorCode::INVALID_ARGUMENT, path + ": not valid JSON");
        }
        return paramSetFromJson(doc, selector, sensor, path);
    }
    if (!selector.empty()) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    path + "#" + std::string(selector) + ": only JSON files have named sets");
    }
    const auto last = body.find_last_not_of(" \t\r\n");
    const std::string set =
        first == std::string::npos ? "" : std::string(body.substr(first, last - first + 1));
    auto parsed = dds::parseParamSet(set);
    if (!parsed) {
        return fail(parsed.error().code, path + ": " + parsed.error().message);
    }
    return parsed;
}

Result<magcal_ParamSet> loadParamSetFile(std::string_view spec,
                                         std::optional<std::uint32_t> sensor) {
    std::string path(spec);
    std::string selector;
    if (const auto hash = path.rfind('#'); hash != std::string::npos) {
        selector = path.substr(hash + 1);
        path.resize(hash);
    }
    auto body = readBoundedFile(path, MAX_PARAM_SET_FILE_BYTES, "parameter-set file");
    if (!body) {
        if (body.error().code == ErrorCode::NOT_FOUND) {
            return fail(ErrorCode::NOT_FOUND,
                        "SET '" + std::string(spec) +
                            "' is neither a SET string (g=..;b=.. or M=..;o=..), a word (active, "
                            "candidate, factory) nor a readable file (" +
                            body.error().message + ")");
        }
        return tl::unexpected(body.error());
    }
    try {
        return paramSetFromText(*body, selector, sensor, path);
    } catch (const std::exception& e) {
        // Every JSON access above checks the type first; this only keeps a missed case an
        // error naming the file instead of "internal error".
        return fail(ErrorCode::INVALID_ARGUMENT, path + ": " + e.what());
    }
}

}  // namespace magcal::cli
