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

namespace magcal::daemon {

policy::SetQuality setQuality(const calib::FitReport& report, policy::Estimator estimator,
                              double trainStart_unix_s, double trainEnd_unix_s) {
    policy::SetQuality q;
    q.estimator = estimator;
    q.spec = report.model;
    q.steps = report.steps;
    q.epochs = report.iterations > 0 ? static_cast<std::uint32_t>(report.iterations) : 0U;
    q.train = report.train;
    q.val = report.val;
    q.trainStart_unix_s = trainStart_unix_s;
    q.trainEnd_unix_s = trainEnd_unix_s;
    const auto p = static_cast<Eigen::Index>(calib::paramCount(report.model));
    if (p == 0 || report.covariance.rows() != p || report.covariance.cols() != p ||
        report.sigma.size() != p) {
        return q;  // too few samples: the estimator is known, its σ is not
    }
    q.sigma = report.sigma;
    q.covariance = report.covariance;
    q.conditionNumber = report.observability.conditionNumber;
    q.sigmaInflation = report.sigmaInflation;
    const auto& w = report.observability.weakestDirection;
    if (static_cast<Eigen::Index>(w.size()) == p) {
        q.weakestDirection = Eigen::Map<const Eigen::VectorXd>(w.data(), p);
    } else {
        q.weakestDirection = calib::ParamVec::Zero(p);
    }
    for (Eigen::Index i = 0; i < p && i < 64; ++i) {
        if (report.isUndetermined(static_cast<std::size_t>(i))) {
            q.undetermined |= std::uint64_t{1} << i;
        }
    }
    q.known = q.sigma.allFinite() && q.covariance.allFinite();
    return q;
}

policy::Estimator learnedEstimator(bool rlsFirst, bool sgdPre) noexcept {
    return rlsFirst ? policy::Estimator::RLS
                    : (sgdPre ? policy::Estimator::SGD_PRE : policy::Estimator::SGD);
}

}  // namespace magcal::daemon
