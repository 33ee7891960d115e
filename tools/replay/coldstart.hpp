#pragma once
/// @file coldstart.hpp
/// @brief The replay's cold start: does the start set (the existing set, else the identity)
/// explain the data? When it does not, lib/calib's start-free bootstrap finds a first set on
/// the rows that passed the physical checks, and the paper's 25 % rule and the running outlier
/// screen are re-run against that set. Internal to magcal_replay.
///
/// Why: the ingest pass screens with the start set; a sensor whose offsets are comparable to
/// the field (a boom, biases moved in vibration testing) then has almost every row rejected as
/// REFERENCE_MISMATCH against the identity, and the fits see a biased few percent of the data.

#include <cstddef>
#include <vector>

#include "calib/types.hpp"
#include "core/result.hpp"
#include "replay/replay.hpp"

namespace magcal::replay {

/// The bootstrap's first set is fitted on at most this many rows (a strided subsample of the
/// rows that passed the physical checks, in time order): enough to screen by, at a fraction of
/// a full fit's cost on 1M rows.
inline constexpr std::size_t BOOTSTRAP_MAX_ROWS = 100000;

/// Runs after ingest, before the split. Fills res.start. On the bootstrap path it re-screens
/// every row that passed the physical checks (reason ACCEPTED, REFERENCE_MISMATCH or
/// ROBUST_OUTLIER) in time order against the first set, and rewrites their reasons,
/// res.rejects, res.accepted, res.refSigmaRms_nT, res.floor_nT and `accepted` (the accepted
/// rows, in time order).
/// @param[in] startSet the set the ingest screened with (the existing set, else the identity)
/// @param[in] startIsExisting true when startSet is the --uncalibrate set
/// @return an error naming the file when no row passed the physical checks, when the bootstrap
/// fails on degenerate data (lib/calib's message: too few rows, no attitude variation, an
/// implausible first set), or when no row passes the screen that follows
Result<void> coldStart(ReplayResult& res, const ReplayOptions& opts, calib::ModelSpec spec,
                       const calib::CalibrationParams& startSet, bool startIsExisting,
                       std::vector<std::size_t>& accepted);

/// On the bootstrap path, the first set as the fixed set `bootstrap` (origin "bootstrap"),
/// so Table 2 shows what the screen calibrated with; nothing otherwise.
void addBootstrapSet(ReplayResult& res);

}  // namespace magcal::replay
