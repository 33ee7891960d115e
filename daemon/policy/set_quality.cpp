// SPDX-License-Identifier: Apache-2.0
/// @file set_quality.cpp
/// @brief The quality a learned set carries (σ, covariance, statistics): its estimator names
/// and attaching the daemon's figures to the policy's copies of a set.
#include "policy/policy.hpp"

namespace magcal::policy {

const char* toString(Estimator e) noexcept {
    switch (e) {
        case Estimator::NONE:
            return "none";
        case Estimator::SGD:
            return "sgd";
        case Estimator::SGD_PRE:
            return "sgd-pre";
        case Estimator::NLLS:
            return "nlls";
        case Estimator::TWOSTEP:
            return "twostep";
        case Estimator::RLS:
            return "rls";
        case Estimator::EKF:
            return "ekf";
    }
    return "unknown";
}

bool Policy::attachQuality(std::uint64_t version, const SetQuality& q) noexcept {
    bool found = false;
    if (m_active.version == version) {
        m_active.quality = q;
        found = true;
    }
    if (m_hasCandidate && m_candidate.version == version) {
        m_candidate.quality = q;
        found = true;
    }
    return found;
}

bool Policy::setChallengerQuality(const calib::CalibrationParams& params,
                                  const SetQuality& q) noexcept {
    const calib::CalibrationParams& c = m_window.challenger;
    const bool same = m_window.active && c.matrix == params.matrix &&
                      c.offset_nT == params.offset_nT && c.hkCount == params.hkCount &&
                      c.hk_nT_per_unit == params.hk_nT_per_unit;
    if (same) {
        m_window.quality = q;
    }
    return same;
}

}  // namespace magcal::policy
