// SPDX-License-Identifier: MIT
#include "calib/screening.hpp"

#include <algorithm>
#include <cmath>

#include "calib/fisher.hpp"
#include "calib/params.hpp"

namespace magcal::calib {

const char* toString(RejectReason reason) noexcept {
    switch (reason) {
        case RejectReason::ACCEPTED:
            return "ACCEPTED";
        case RejectReason::NON_FINITE:
            return "NON_FINITE";
        case RejectReason::SATURATED:
            return "SATURATED";
        case RejectReason::POSITION_MISSING:
            return "POSITION_MISSING";
        case RejectReason::POSITION_STALE:
            return "POSITION_STALE";
        case RejectReason::TIME_OUTSIDE_MODEL:
            return "TIME_OUTSIDE_MODEL";
        case RejectReason::ALTITUDE_OUTSIDE_MODEL:
            return "ALTITUDE_OUTSIDE_MODEL";
        case RejectReason::PAYLOAD_CURRENT_ON:
            return "PAYLOAD_CURRENT_ON";
        case RejectReason::REFERENCE_MISMATCH:
            return "REFERENCE_MISMATCH";
        case RejectReason::ROBUST_OUTLIER:
            return "ROBUST_OUTLIER";
        case RejectReason::COUNT_:
            break;
    }
    return "UNKNOWN";
}

namespace {
RejectReason classify(const ScreenInput& in, const ScreeningConfig& cfg,
                      const CalibrationParams& current, double& residual, double& sigma) {
    const Observation& o = in.obs;
    bool finite = std::isfinite(o.refMagnitude_nT) && std::isfinite(o.refSigma_nT) &&
                  std::isfinite(o.sensorSigma_nT) && std::isfinite(o.t_unix_s) &&
                  std::isfinite(in.payloadCurrent_A);
    for (double v : o.field_S_nT) {
        finite = finite && std::isfinite(v);
    }
    for (std::size_t i = 0; i < std::min<std::size_t>(o.hkCount, MAX_HK); ++i) {
        finite = finite && std::isfinite(o.hk[i]);
    }
    if (!finite) {
        return RejectReason::NON_FINITE;
    }
    if (in.saturated || std::abs(o.field_S_nT[0]) >= cfg.saturation_nT ||
        std::abs(o.field_S_nT[1]) >= cfg.saturation_nT ||
        std::abs(o.field_S_nT[2]) >= cfg.saturation_nT) {
        return RejectReason::SATURATED;
    }
    if (!in.positionValid) {
        return RejectReason::POSITION_MISSING;
    }
    if (!(in.positionAge_s <= cfg.maxPositionAge_s)) {
        return RejectReason::POSITION_STALE;
    }
    if (!in.timeInModel) {
        return RejectReason::TIME_OUTSIDE_MODEL;
    }
    if (!in.altitudeInModel) {
        return RejectReason::ALTITUDE_OUTSIDE_MODEL;
    }
    if (cfg.rejectPayloadCurrent && std::abs(in.payloadCurrent_A) > cfg.payloadCurrentEpsilon_A) {
        return RejectReason::PAYLOAD_CURRENT_ON;
    }
    if (!(o.refMagnitude_nT > 0.0)) {
        return RejectReason::REFERENCE_MISMATCH;
    }
    const double s = apply(current, o).norm();
    residual = s - o.refMagnitude_nT;
    if (!std::isfinite(s) || std::abs(residual) > cfg.maxRelativeMismatch * o.refMagnitude_nT) {
        return RejectReason::REFERENCE_MISMATCH;
    }
    sigma = std::sqrt(o.refSigma_nT * o.refSigma_nT + o.sensorSigma_nT * o.sensorSigma_nT);
    return RejectReason::ACCEPTED;
}
}  // namespace

RejectReason Screening::check(const ScreenInput& in, const CalibrationParams& current) noexcept {
    double r = 0.0, sigma = 0.0;
    RejectReason why = classify(in, m_cfg, current, r, sigma);
    if (why == RejectReason::ACCEPTED && m_cfg.outlierK > 0.0) {
        const double a = std::abs(r);
        // The running scale is a clipped EWMA of |r| (mean |r| of a Gaussian is 0.798 σ).
        constexpr std::uint64_t WARMUP = 50;
        const double robustSigma = 1.2533 * m_robustScale_nT;
        if (m_scaleCount >= WARMUP && a > m_cfg.outlierK * std::max(robustSigma, sigma)) {
            why = RejectReason::ROBUST_OUTLIER;
        } else {
            ++m_scaleCount;
            if (m_scaleCount == 1) {
                m_robustScale_nT = a;
            } else {
                const double alpha = std::max(0.01, 1.0 / static_cast<double>(m_scaleCount));
                const double clipped = std::min(a, 3.0 * std::max(m_robustScale_nT, sigma));
                m_robustScale_nT += alpha * (clipped - m_robustScale_nT);
            }
        }
    }
    ++m_counts[static_cast<std::size_t>(why)];
    return why;
}

std::vector<bool> robustOutliers(std::span<const Observation> data, const CalibrationParams& params,
                                 double k) {
    std::vector<bool> flags(data.size(), false);
    if (data.empty()) {
        return flags;
    }
    std::vector<double> r(data.size());
    for (std::size_t i = 0; i < data.size(); ++i) {
        r[i] = apply(params, data[i]).norm() - data[i].refMagnitude_nT;
    }
    std::vector<double> tmp = r;
    auto median = [](std::vector<double>& v) {
        const std::size_t m = v.size() / 2;
        std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(m), v.end());
        return v[m];
    };
    const double med = median(tmp);
    for (std::size_t i = 0; i < tmp.size(); ++i) {
        tmp[i] = std::abs(r[i] - med);
    }
    const double sigmaHat = 1.4826 * median(tmp);
    for (std::size_t i = 0; i < data.size(); ++i) {
        const Observation& o = data[i];
        const double floor =
            std::sqrt(o.refSigma_nT * o.refSigma_nT + o.sensorSigma_nT * o.sensorSigma_nT);
        flags[i] = !std::isfinite(r[i]) || std::abs(r[i] - med) > k * std::max(sigmaHat, floor);
    }
    return flags;
}

}  // namespace magcal::calib
