#pragma once
/// @file ingest.hpp
/// @brief The replay's ingest unit: read the CSV, undo the onboard calibration, evaluate the
/// reference field and screen, in one streaming pass over blocks of rows. Internal to
/// magcal_replay.
///
/// Per row only a compact `Row` is kept (ReplayResult::data); positions live in a block
/// buffer. The reference of a block runs on `threads` contiguous parts (one
/// geo::FrameTransformer per thread, kept across blocks); the block is then screened in time
/// order on the calling thread (the robust scale is a running estimate).
///
/// The set the screen calibrates with is an input (`IngestConfig::screenSet`), so a step that
/// estimates a starting set before screening (a cold start without `--uncalibrate`) supplies
/// it here without touching the pass.

#include <cstddef>
#include <optional>
#include <vector>

#include "calib/types.hpp"
#include "core/result.hpp"
#include "replay/replay.hpp"
#include "telemetry/telemetry_csv.hpp"

namespace magcal::replay {

/// What the ingest pass needs besides ReplayOptions.
struct IngestConfig {
    telemetry::MagUnit magUnit{telemetry::MagUnit::NT};  ///< unit of plain mag_* columns
    /// The onboard set to undo (B_M = M⁻¹·B_C + o); none: the field is taken as raw.
    std::optional<calib::CalibrationParams> existing;
    /// The set the screening's 25 % rule and running outlier test calibrate with.
    calib::CalibrationParams screenSet{};
    bool keepLatitude{false};  ///< keep the latitude's sign carrier per row (orbit split)
    unsigned threads{1};       ///< threads of the reference evaluation (1..64)
    /// false: a pass in which no row is accepted is not an error (the caller screens again,
    /// e.g. the cold start against a first set, and reports it).
    bool requireAccepted{true};
};

/// What the pass leaves besides the rows, counts and floors it writes into ReplayResult.
struct Ingested {
    std::vector<std::size_t> acceptedRow;  ///< index into data of each accepted row, in order
    /// Per row (keepLatitude only, else empty): z_itrs [m] for Cartesian input, lat_deg for
    /// geodetic input; both have the sign of the geodetic latitude.
    std::vector<double> lat;
};

/// Runs the pass. Fills res.data, hkValues, hkNames, modelNames, modelSigma_nT, rows,
/// skippedRows/Messages, rejects, accepted, sensorSigma_nT, refSigmaRms_nT, floor_nT and the
/// read/reference seconds. `res.rejects` must hold REJECT_REASON_COUNT zeros.
/// @return the accepted rows, or an error naming the file (and line): model files not found,
/// a header error, a fatal row, no data rows, no sample that passed screening
Result<Ingested> ingest(const ReplayOptions& opts, const IngestConfig& cfg, ReplayResult& res,
                        const Progress& progress = {});

}  // namespace magcal::replay
