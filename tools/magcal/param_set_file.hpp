#pragma once
/// @file param_set_file.hpp
/// @brief Parameter sets for `magcal command` from files: the JSON that `magcal replay --json`
/// writes, the JSON that `magcal params --json` prints, a bare ParamSet object, or a text file
/// holding a SET string. Pure (no DDS): the caller reads the file, this module interprets it.
///
/// Accepted shapes (every matrix is row-major, dimensionless; offsets in nT; B_C = M·(B_M − o)):
/// - replay report: `{"sets": [{"name": N, "model": "diag", "params": {"matrix": [9],
///   "offset_nT": [3], "hk_nT_per_unit": {"payload_current_a": [3], ...}}}, ...]}`; the set is
///   chosen by `FILE#NAME`, or is the only one;
/// - `magcal params --json`: one `{"sensor_id": S, "version": V, "set": PARAMSET, ...}` or an
///   array of them (chosen by `FILE#SENSOR_ID`, else by --sensor, else the only one);
/// - a bare PARAMSET: `{"model": "sym", "matrix": [9], "offset_S_nT": [3],
///   "hk": [{"channel": "payload-current-a", "coeff_S_nT_per_unit": [3]}]}` (hk optional);
/// - any other file: its text, trimmed, as a SET string (`g=..;b=..` or `M=..;o=..`).

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

#include "core/result.hpp"
#include "idl/magcal.h"

namespace magcal::cli {

/// Interpret a parsed JSON document as one parameter set.
/// @param[in] doc       the document (one of the shapes above)
/// @param[in] selector  text after '#' in `FILE#NAME` (replay set name or params sensor id);
///                      empty = none
/// @param[in] sensor    --sensor, used to pick from a params array when no selector is given
/// @param[in] where     file name, for messages
/// @return the set, or an error naming the missing key, bad value or ambiguous choice
Result<magcal_ParamSet> paramSetFromJson(const nlohmann::json& doc, std::string_view selector,
                                         std::optional<std::uint32_t> sensor,
                                         std::string_view where);

/// The largest parameter-set file read [bytes]: a replay report with every method's set is a
/// few tens of kB; anything near this is not a parameter set (and `/dev/zero` never ends).
inline constexpr std::uint64_t MAX_PARAM_SET_FILE_BYTES = 16U << 20;
/// The deepest JSON nesting accepted (a replay report nests 4 levels).
inline constexpr std::size_t MAX_PARAM_SET_JSON_DEPTH = 64;

/// The offset of the first '[' or '{' that opens level maxDepth + 1 of the JSON text (strings
/// skipped), or nullopt when the text nests at most maxDepth levels. No allocation, no recursion.
std::optional<std::size_t> jsonTooDeep(std::string_view text, std::size_t maxDepth);

/// Interpret the text of a file (JSON shapes above, else a SET string). Pure.
/// @param[in] body      the file's bytes
/// @param[in] selector  as in paramSetFromJson
/// @param[in] sensor    as in paramSetFromJson
/// @param[in] where     file name, for messages (with the line for a too-deep document)
Result<magcal_ParamSet> paramSetFromText(std::string_view body, std::string_view selector,
                                         std::optional<std::uint32_t> sensor,
                                         std::string_view where);

/// Read `FILE[#SELECTOR]` and interpret it (JSON shapes above, else a SET string). The file
/// must be a regular file of at most MAX_PARAM_SET_FILE_BYTES.
/// @param[in] spec    path, optionally followed by `#SELECTOR`
/// @param[in] sensor  as in paramSetFromJson
Result<magcal_ParamSet> loadParamSetFile(std::string_view spec,
                                         std::optional<std::uint32_t> sensor);

}  // namespace magcal::cli
