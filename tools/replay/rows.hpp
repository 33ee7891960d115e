#pragma once
/// @file rows.hpp
/// @brief Arithmetic on the replay's compact rows shared by the fit and report units: the
/// calibrated vector, the residual, Table 2's figures and the angle between two sets, each
/// with lib/calib's own expressions (so the same bits) but without building a 128-byte
/// calib::Observation per row. Internal to magcal_replay.

#include <cstddef>

#include <Eigen/Core>

#include "calib/metrics.hpp"
#include "calib/params.hpp"
#include "calib/types.hpp"
#include "replay/replay.hpp"

namespace magcal::replay {

/// calib::apply(p, makeObservation(r, row, ..)): the calibrated vector of a row [nT]. Inline:
/// it runs per row in the residual screen, the autocorrelation and the figures.
inline Eigen::Vector3d applyRow(const ReplayResult& r, std::size_t row,
                                const calib::CalibrationParams& p) {
    if (!r.hkNames.empty()) {
        return calib::apply(p, makeObservation(r, row, r.sensorSigma_nT));
    }
    const Row& d = r.data[row];
    Eigen::Vector3d u(d.mag_nT[0], d.mag_nT[1], d.mag_nT[2]);
    u -= p.offset_nT;
    return p.matrix * u;
}

/// r = |B_C| − |B_ref| of a row [nT].
inline double residualOf(const ReplayResult& r, std::size_t row,
                         const calib::CalibrationParams& p) {
    return applyRow(r, row, p).norm() - r.data[row].ref_nT;
}

/// calib::residualStats (what calib::magnitudeError returns) over rows, in their order.
calib::ResidualStats statsOf(const ObservationRows& data, const calib::CalibrationParams& p);

/// calib::angularChange over rows: atan2(|a × b|, a · b) between the two sets' calibrated
/// vectors [deg], accumulated as lib/calib/metrics.cpp does.
calib::AngleStats anglesOf(const ObservationRows& data, const calib::CalibrationParams& a,
                           const calib::CalibrationParams& b);

/// True when every off-diagonal element of `m` is exactly zero.
bool isDiagonal(const Eigen::Matrix3d& m) noexcept;

}  // namespace magcal::replay
