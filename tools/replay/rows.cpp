/// @file rows.cpp
/// @brief The replay's rows as observations (makeObservation, ObservationRows) and the row
/// arithmetic of rows.hpp.

#include "replay/rows.hpp"

#include <cmath>

#include <Eigen/Geometry>

#include "calib/calib.hpp"
#include "core/units.hpp"

namespace magcal::replay {

calib::ResidualStats statsOf(const ObservationRows& data, const calib::CalibrationParams& p) {
    calib::ResidualAccumulator acc;
    for (std::size_t row : data.rows()) {
        acc.add(residualOf(data.result(), row, p));
    }
    return acc.stats();
}

calib::AngleStats anglesOf(const ObservationRows& data, const calib::CalibrationParams& a,
                           const calib::CalibrationParams& b) {
    calib::AngleAccumulator acc;
    for (std::size_t row : data.rows()) {
        const Eigen::Vector3d va = applyRow(data.result(), row, a);
        const Eigen::Vector3d vb = applyRow(data.result(), row, b);
        if (va.norm() > 0.0 && vb.norm() > 0.0 && va.allFinite() && vb.allFinite()) {
            acc.add(std::atan2(va.cross(vb).norm(), va.dot(vb)) * units::DEG_PER_RAD);
        }
    }
    return acc.stats();
}

bool isDiagonal(const Eigen::Matrix3d& m) noexcept {
    return m(0, 1) == 0.0 && m(0, 2) == 0.0 && m(1, 0) == 0.0 && m(1, 2) == 0.0 && m(2, 0) == 0.0 &&
           m(2, 1) == 0.0;
}

calib::Observation makeObservation(const ReplayResult& r, std::size_t row, double sensorSigma_nT) {
    const Row& d = r.data[row];
    calib::Observation o{};
    o.field_S_nT = d.mag_nT;
    o.refMagnitude_nT = d.ref_nT;
    o.refSigma_nT = r.refSigma_nT(d);
    o.sensorSigma_nT = sensorSigma_nT;
    o.t_unix_s = d.t_unix_s;
    const std::size_t nHk = r.hkNames.size();
    for (std::size_t k = 0; k < nHk; ++k) {
        o.hk[k] = r.hkValues[row * nHk + k];
    }
    o.hkCount = static_cast<std::uint8_t>(nHk);
    return o;
}

calib::Observation ObservationRows::operator[](std::size_t i) const noexcept {
    return makeObservation(*m_r, m_rows[i], m_r->sensorSigma_nT);
}

void ObservationRows::fill(std::size_t first, std::span<calib::Observation> out) const noexcept {
    // makeObservation's fields, written in place: no 128-byte temporary to zero and copy per
    // sample (this runs once per sample per NLLS pass). hk entries from hkCount on are left as
    // they were (unused by every estimator).
    const Row* rows = m_r->data.data();
    const std::size_t* idx = m_rows.data() + first;
    const std::size_t nHk = m_r->hkNames.size();
    const double* hk = m_r->hkValues.data();
    const double sensorSigma = m_r->sensorSigma_nT;
    for (std::size_t i = 0; i < out.size(); ++i) {
        const Row& d = rows[idx[i]];
        calib::Observation& o = out[i];
        o.field_S_nT = d.mag_nT;
        o.refMagnitude_nT = d.ref_nT;
        o.refSigma_nT = m_r->refSigma_nT(d);
        o.sensorSigma_nT = sensorSigma;
        o.t_unix_s = d.t_unix_s;
        for (std::size_t k = 0; k < nHk; ++k) {
            o.hk[k] = hk[idx[i] * nHk + k];
        }
        o.hkCount = static_cast<std::uint8_t>(nHk);
    }
}

std::vector<calib::Observation> ObservationRows::materialise() const {
    std::vector<calib::Observation> v(size());
    fill(0, v);
    return v;
}

}  // namespace magcal::replay
