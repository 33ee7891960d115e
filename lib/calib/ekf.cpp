// SPDX-License-Identifier: MIT
#include "calib/ekf.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "calib/fisher.hpp"
#include "calib/params.hpp"
#include "calib/twostep.hpp"

namespace magcal::calib {

namespace {

ModelSpec clampSpec(ModelSpec spec) noexcept {
    spec.hkCount = static_cast<std::uint8_t>(std::min<std::size_t>(spec.hkCount, MAX_HK));
    return spec;
}

/// The group of state entry i (paramNames order: [diag M][off-diagonal M] o [c_k]).
EkfGroup groupOf(ModelSpec spec, int i) noexcept {
    const int gains = spec.kind == ModelKind::BIAS ? 0 : 3;
    const int soft = spec.kind == ModelKind::SYM ? 3 : 0;
    if (i < gains) {
        return EKF_GAINS;
    }
    if (i < gains + soft) {
        return EKF_SOFT_IRON;
    }
    if (i < gains + soft + 3) {
        return EKF_OFFSETS;
    }
    return EKF_HK;
}

double priorSigma(const EkfConfig& c, EkfGroup g) noexcept {
    switch (g) {
        case EKF_OFFSETS:
            return c.initialOffsetSigma_nT;
        case EKF_GAINS:
            return c.initialGainSigma;
        case EKF_SOFT_IRON:
            return c.initialSoftIronSigma;
        case EKF_HK:
            return c.initialHkSigma_nT_per_unit;
    }
    return 0.0;
}

double processSigma(const EkfProcessNoise& q, EkfGroup g) noexcept {
    switch (g) {
        case EKF_OFFSETS:
            return q.offset_nT_per_sqrt_s;
        case EKF_GAINS:
            return q.gain_per_sqrt_s;
        case EKF_SOFT_IRON:
            return q.softIron_per_sqrt_s;
        case EKF_HK:
            return q.hk_nT_per_unit_per_sqrt_s;
    }
    return 0.0;
}

bool finiteObservation(const Observation& obs, int hkChannels) noexcept {
    if (!std::isfinite(obs.field_S_nT[0]) || !std::isfinite(obs.field_S_nT[1]) ||
        !std::isfinite(obs.field_S_nT[2]) || !std::isfinite(obs.refMagnitude_nT) ||
        !std::isfinite(obs.refSigma_nT) || !std::isfinite(obs.sensorSigma_nT) ||
        !std::isfinite(obs.t_unix_s)) {
        return false;
    }
    const int k = std::min<int>(hkChannels, obs.hkCount);
    for (int i = 0; i < k; ++i) {
        if (!std::isfinite(obs.hk[static_cast<std::size_t>(i)])) {
            return false;
        }
    }
    return true;
}

}  // namespace

EkfEstimator::EkfEstimator(ModelSpec spec, const EkfConfig& config, const CalibrationParams& start)
    : m_spec(clampSpec(spec)), m_cfg(config), m_n(paramCount(m_spec)) {
    m_qDiag.setZero(m_n);
    for (int i = 0; i < m_n; ++i) {
        const double q = processSigma(m_cfg.q, groupOf(m_spec, i));
        m_qDiag(i) = std::isfinite(q) ? q * q : 0.0;
    }
    reset(start);
}

void EkfEstimator::reset(const CalibrationParams& start) noexcept {
    m_params = project(start, m_spec);
    m_params.hkCount = m_spec.hkCount;
    m_theta = pack(m_params, m_spec);
    m_p.setZero(m_n, m_n);
    for (int i = 0; i < m_n; ++i) {
        const double s = priorSigma(m_cfg, groupOf(m_spec, i));
        m_p(i, i) = s * s;
    }
    m_lastT = 0.0;
    m_count = 0;
    m_lastInnovation = 0.0;
    m_lastS = 0.0;
    m_lastR = 0.0;
}

void EkfEstimator::timeUpdate(double dt_s) noexcept {
    if (!(dt_s > 0.0)) {
        return;
    }
    for (int i = 0; i < m_n; ++i) {
        m_p(i, i) += m_qDiag(i) * dt_s;
    }
}

UpdateCode EkfEstimator::update(const Observation& obs) noexcept {
    if (!finiteObservation(obs, m_spec.hkCount)) {
        return UpdateCode::NON_FINITE;
    }
    if (!(obs.refMagnitude_nT > 0.0) || obs.refSigma_nT < 0.0 || obs.sensorSigma_nT < 0.0) {
        return UpdateCode::BAD_REFERENCE;
    }
    // The random walk leaves the mean where it is, so the prior state linearises the sample
    // before the time update: a rejected sample then changes nothing.
    Linearisation lin;
    if (!linearise(m_spec, m_params, obs, lin)) {
        return UpdateCode::DEGENERATE;
    }
    if (!(lin.variance_nT2 > 0.0) || !std::isfinite(lin.variance_nT2)) {
        return UpdateCode::BAD_REFERENCE;
    }
    // Out-of-order or repeated times add no process noise; a gap adds at most maxStep_s.
    const double dt = m_count == 0 ? 0.0 : std::clamp(obs.t_unix_s - m_lastT, 0.0, m_cfg.maxStep_s);
    timeUpdate(dt);

    // g = P Hᵀ, S = H P Hᵀ + R. Iterated EKF (iterations > 1): re-linearise at the updated
    // state θ_i and take θ_{i+1} = θ_0 + K_i (−r_i − H_i (θ_0 − θ_i)), a Gauss–Newton step on
    // the prior plus this sample; P is updated once, with the last gain.
    const ParamVec theta0 = m_theta;
    ParamVec g(m_n);
    double s = 0.0;
    const int iterations = std::max(1, m_cfg.iterations);
    const double innovation = lin.residual_nT;
    const double measurementVariance = lin.variance_nT2;
    double innovationVariance = 0.0;
    CalibrationParams at = m_params;
    ParamVec theta = theta0;
    for (int it = 0; it < iterations; ++it) {
        if (it > 0 && !linearise(m_spec, at, obs, lin)) {
            break;  // keep the previous iterate
        }
        g.noalias() = m_p * lin.jacobian;
        s = lin.jacobian.dot(g) + lin.variance_nT2;
        if (!(s > 0.0) || !std::isfinite(s)) {
            if (it == 0) {
                return UpdateCode::DEGENERATE;
            }
            break;
        }
        if (it == 0) {
            innovationVariance = s;
        }
        const double lever = -lin.residual_nT - lin.jacobian.dot(theta0 - theta);
        theta = theta0 + g * (lever / s);
        unpack(theta, m_spec, at);
    }
    if (!theta.allFinite()) {
        return UpdateCode::DEGENERATE;
    }
    // P ← P − g gᵀ / S, one value per pair so P stays exactly symmetric.
    for (int j = 0; j < m_n; ++j) {
        const double gj = g(j) / s;
        for (int i = j; i < m_n; ++i) {
            const double v = m_p(i, j) - g(i) * gj;
            m_p(i, j) = v;
            m_p(j, i) = v;
        }
    }
    m_lastInnovation = innovation;
    m_lastR = measurementVariance;
    m_lastS = innovationVariance;
    m_theta = theta;
    m_params = at;
    m_params.hkCount = m_spec.hkCount;
    m_lastT = obs.t_unix_s;
    ++m_count;
    return UpdateCode::ACCEPTED;
}

void EkfEstimator::inflate(double factor, unsigned groups) noexcept {
    if (std::isfinite(factor) && factor > 1.0) {
        m_p *= factor;
    }
    for (int i = 0; i < m_n; ++i) {
        const EkfGroup grp = groupOf(m_spec, i);
        if ((groups & grp) != 0U) {
            const double s = priorSigma(m_cfg, grp);
            m_p(i, i) += s * s;
        }
    }
}

EkfState EkfEstimator::state() const noexcept {
    EkfState s;
    s.spec = m_spec;
    s.theta = m_theta;
    s.covariance = m_p;
    s.baseMatrix = m_params.matrix;
    s.lastT_unix_s = m_lastT;
    s.count = m_count;
    return s;
}

bool EkfEstimator::restore(const EkfState& s) noexcept {
    if (s.spec.kind != m_spec.kind || s.spec.hkCount != m_spec.hkCount || s.theta.size() != m_n ||
        s.covariance.rows() != m_n || s.covariance.cols() != m_n) {
        return false;
    }
    if (!s.theta.allFinite() || !s.covariance.allFinite() || !s.baseMatrix.allFinite() ||
        !std::isfinite(s.lastT_unix_s)) {
        return false;
    }
    CalibrationParams p;
    p.matrix = s.baseMatrix;
    unpack(s.theta, m_spec, p);
    p.hkCount = m_spec.hkCount;
    m_params = p;
    m_theta = s.theta;
    m_p = s.covariance;
    m_lastT = s.lastT_unix_s;
    m_count = s.count;
    return true;
}

Result<FitReport> fitEkf(const DataSplit& split, ModelSpec spec, const EkfConfig& config,
                         const CalibrationParams* start) {
    if (auto v = validateObservations(split.train, spec, "train"); !v) {
        return tl::unexpected(v.error());
    }
    CalibrationParams from;
    if (start != nullptr) {
        from = *start;
    } else if (auto lin = centredLinearEstimate(split.train, spec.kind); lin) {
        from = *lin;
    }
    EkfEstimator ekf(spec, config, from);
    std::size_t used = 0;
    for (const Observation& o : split.train) {
        used += ekf.update(o) == UpdateCode::ACCEPTED ? 1U : 0U;
    }
    FitReport rep;
    rep.method = "ekf";
    rep.iterations = 1;
    rep.converged = used > static_cast<std::size_t>(paramCount(ekf.spec()));
    rep.reason =
        "one sequential pass over " + std::to_string(used) + " of " +
        std::to_string(split.train.size()) + " samples (EKF" +
        (config.q.offset_nT_per_sqrt_s == 0.0 && config.q.gain_per_sqrt_s == 0.0 &&
                 config.q.softIron_per_sqrt_s == 0.0 && config.q.hk_nT_per_unit_per_sqrt_s == 0.0
             ? ", Q = 0)"
             : ", random-walk Q)");
    if (!rep.converged) {
        rep.reason += "; fewer accepted samples than parameters";
    }
    finishReport(split, spec, ekf.params(), rep);
    return rep;
}

}  // namespace magcal::calib
