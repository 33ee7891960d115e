// SPDX-License-Identifier: Apache-2.0
#include "app/shadow_estimators.hpp"

namespace magcal::daemon {

ShadowRls::ShadowRls(calib::ModelSpec spec, bool enabled)
    : m_rls(spec, Eigen::Matrix3d::Identity(), calib::RlsHk::ESTIMATE), m_enabled(enabled) {}

void ShadowRls::update(const calib::Observation& obs) noexcept {
    if (!m_enabled) {
        return;
    }
    (void)m_rls.update(obs);  // non-finite/bad-reference samples are ignored by RLS itself
}

bool ShadowRls::estimate(calib::CalibrationParams& out) const noexcept {
    return m_enabled && m_rls.estimate(out);
}

ShadowEkf::ShadowEkf(calib::ModelSpec spec, bool enabled, const calib::CalibrationParams& start)
    : m_ekf(spec, calib::EkfConfig{}, start), m_enabled(enabled) {}

void ShadowEkf::update(const calib::Observation& obs) noexcept {
    if (!m_enabled) {
        return;
    }
    (void)m_ekf.update(obs);  // non-finite/bad-reference samples leave the filter unchanged
}

void ShadowEkf::relearn() noexcept {
    // Offsets and gains: what the simulator's events and on-orbit changes move (a magnetised
    // part, a settled boom); soft iron and hk terms keep what they learned.
    m_ekf.inflate(1.0, calib::EKF_OFFSETS | calib::EKF_GAINS);
}

void ShadowEkf::reset(const calib::CalibrationParams& start) noexcept {
    m_ekf.reset(start);
}

}  // namespace magcal::daemon
