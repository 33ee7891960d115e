#pragma once
/// @file split.hpp
/// @brief The replay's split unit: `--split` parsed, and the accepted samples assigned to
/// train, validation and test. Internal to magcal_replay.
///
/// A new split kind is a `SplitSpec::Kind`, a branch in `parseSplit` and an `assign*` function
/// called from `assignParts`; nothing outside this unit changes.

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "calib/types.hpp"
#include "core/result.hpp"
#include "replay/replay.hpp"

namespace magcal::replay {

/// A parsed --split.
struct SplitSpec {
    enum class Kind { RANDOM, DATE, ORBIT, TIME } kind{Kind::RANDOM};
    double a{0.7}, b{0.1}, c{0.2};  ///< fractions (random, orbit, time) or orbit counts
    std::uint64_t seed{1};
    double date_unix_s{0.0};  ///< date: the first instant of the test part
    bool orbitCounts{false};  ///< orbit: a, b, c are whole-orbit counts, not fractions
    std::string text;         ///< the option as given
};

/// The name of a kind as the report prints it: "random", "date", "orbit", "time".
const char* toString(SplitSpec::Kind kind) noexcept;

/// Parses `date:YYYY-MM-DD[,val=F][,seed=N]`, `random:TRAIN,VAL,TEST[,seed=N]`,
/// `orbit:TRAIN,VAL,TEST` or `time:TRAIN,VAL,TEST`. Shares are normalised to fractions
/// (orbit: fractions when they add up to 1, whole-orbit counts otherwise).
/// @return the spec, or INVALID_ARGUMENT naming the option and the bad item
Result<SplitSpec> parseSplit(const std::string& text);

/// Part of each accepted sample.
enum Part : std::uint8_t { TRAIN = 0, VAL = 1, TEST = 2, UNUSED = 3 };

/// The part of every accepted sample.
/// @param[in] spec        the split
/// @param[in] data        every row (ReplayResult::data), in time order
/// @param[in] acceptedRow index into `data` of each accepted sample, in time order
/// @param[in] lat         per row of `data`: the sign carrier of the geodetic latitude
///                        (z_itrs or lat_deg); read only by the orbit split
/// @return one Part per accepted sample
std::vector<std::uint8_t> assignParts(const SplitSpec& spec, std::span<const Row> data,
                                      std::span<const std::size_t> acceptedRow,
                                      std::span<const double> lat);

/// Splits the accepted samples of `res` (its splitKind, trainValRows, trainCount, testRows)
/// and checks that the training part can carry `spec`'s parameters; an empty test part is a
/// warning. @return INVALID_ARGUMENT naming the file and the split when training is too small
Result<void> applySplit(const SplitSpec& split, const calib::ModelSpec& spec,
                        std::span<const std::size_t> acceptedRow, std::span<const double> lat,
                        ReplayResult& res);

}  // namespace magcal::replay
