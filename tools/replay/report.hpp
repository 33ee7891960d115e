#pragma once
/// @file report.hpp
/// @brief The replay's report unit, first half: the sets compared and their figures (Table 2
/// per split, observability, the angular change against the baseline, the empirical floor),
/// which the Markdown and JSON writers (report.cpp, declared in replay.hpp) then print.
/// Internal to magcal_replay.

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "calib/types.hpp"
#include "core/result.hpp"
#include "replay/replay.hpp"

namespace magcal::replay {

/// Appends the fixed sets to res.sets: `default` (identity), `existing` (when given) and each
/// --compare set, in that order (origins "default", "existing", "compare").
void addFixedSets(ReplayResult& res, const std::optional<calib::CalibrationParams>& existing,
                  const std::vector<std::pair<std::string, calib::CalibrationParams>>& compares);

/// The figures of every set in res.sets that has no error: a fit's own train/val/test figures
/// and observability; for a fixed set its figures over the splits and the observability of
/// its Fisher matrix (model `kind`, no hk terms). Adds the weak-direction and did-not-converge
/// warnings of the fitted sets.
void computeFigures(ReplayResult& res, calib::ModelKind kind);

/// The angular change of every other set against res.baseline ("existing" when given, else
/// "default") over the test split (training when the test split is empty): res.angles.
void computeAngles(ReplayResult& res);

/// The last steps of the report: the truth file's empirical floor (when there is a truth file)
/// and the warning for skipped rows. @return the truth file's error
Result<void> finishReport(ReplayResult& res);

}  // namespace magcal::replay
