/// @file param_set_file.cpp
#include "param_set_file.hpp"

#include <cmath>
#include <fstream>
#include <sstream>

#include "dds/names.hpp"
#include "dds_cli.hpp"

namespace magcal::cli {

namespace {

using nlohmann::json;

std::string at(std::string_view where, const std::string& key) {
    return std::string(where) + ": " + key;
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
                                                     it->dump());
    }
    for (std::size_t i = 0; i < N; ++i) {
        const auto& v = (*it)[i];
        if (!v.is_number() || !std::isfinite(v.get<double>())) {
            return fail(ErrorCode::INVALID_ARGUMENT, at(where, path + key) + "[" +
                                                         std::to_string(i) + "] = " + v.dump() +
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
    if (const auto hk = s.find("hk"); hk != s.end() && hk->is_array()) {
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
    if (const auto hk = params->find("hk_nT_per_unit"); hk != params->end() && hk->is_object()) {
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
        const auto name = sets[i].value("name", std::string());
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
        if (!want || e.value("sensor_id", 0U) == *want) {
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
        if (!selector.empty() && doc.contains("sensor_id") &&
            std::to_string(doc.value("sensor_id", 0U)) != selector) {
            return fail(ErrorCode::NOT_FOUND, std::string(where) + ": holds sensor " +
                                                  std::to_string(doc.value("sensor_id", 0U)) +
                                                  ", not " + std::string(selector));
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

Result<magcal_ParamSet> loadParamSetFile(std::string_view spec,
                                         std::optional<std::uint32_t> sensor) {
    std::string path(spec);
    std::string selector;
    if (const auto hash = path.rfind('#'); hash != std::string::npos) {
        selector = path.substr(hash + 1);
        path.resize(hash);
    }
    std::ifstream in(path);
    if (!in) {
        return fail(ErrorCode::NOT_FOUND,
                    "SET '" + std::string(spec) +
                        "' is neither a SET string (g=..;b=.. or M=..;o=..), a word (active, "
                        "candidate, factory) nor a readable file");
    }
    std::stringstream text;
    text << in.rdbuf();
    const std::string body = text.str();
    const auto first = body.find_first_not_of(" \t\r\n");
    if (first != std::string::npos && (body[first] == '{' || body[first] == '[')) {
        const json doc = json::parse(body, nullptr, /*allow_exceptions=*/false);
        if (doc.is_discarded()) {
            return fail(ErrorCode::INVALID_ARGUMENT, path + ": not valid JSON");
        }
        return paramSetFromJson(doc, selector, sensor, path);
    }
    if (!selector.empty()) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    path + "#" + selector + ": only JSON files have named sets");
    }
    const auto last = body.find_last_not_of(" \t\r\n");
    const std::string set = first == std::string::npos ? "" : body.substr(first, last - first + 1);
    auto parsed = dds::parseParamSet(set);
    if (!parsed) {
        return fail(parsed.error().code, path + ": " + parsed.error().message);
    }
    return parsed;
}

}  // namespace magcal::cli
