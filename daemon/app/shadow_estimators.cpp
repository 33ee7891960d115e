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

}  // namespace magcal::daemon
