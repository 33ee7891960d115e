// SPDX-License-Identifier: Apache-2.0
#include "app/shadow_estimators.hpp"

#include <algorithm>

namespace magcal::daemon {

ShadowRls::ShadowRls(calib::ModelSpec spec, bool enabled)
    : m_rls(calib::ModelSpec{spec.kind, 0}), m_enabled(enabled) {}

void ShadowRls::update(const calib::Observation& obs) noexcept {
    if (!m_enabled) {
        return;
    }
    const std::size_t k = std::min<std::size_t>(obs.hkCount, calib::MAX_HK);
    for (std::size_t i = 0; i < k; ++i) {
        if (obs.hk[i] != 0.0) {
            ++m_skippedHk;  // a bias the RLS model has no term for
            return;
        }
    }
    (void)m_rls.update(obs);  // non-finite/bad-reference samples are ignored by RLS itself
}

bool ShadowRls::estimate(calib::CalibrationParams& out) const noexcept {
    return m_enabled && m_rls.estimate(out);
}

}  // namespace magcal::daemon
