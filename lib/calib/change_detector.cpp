// SPDX-License-Identifier: MIT
#include "calib/change_detector.hpp"

#include <algorithm>
#include <cmath>

namespace magcal::calib {

namespace {
/// Siegmund's correction of the threshold for the overshoot of a Gaussian random walk:
/// −2·ζ(1/2)/√(2π) = 1.166.
constexpr double SIEGMUND_OVERSHOOT = 1.166;
}  // namespace

const char* toString(ChangeKind kind) noexcept {
    switch (kind) {
        case ChangeKind::NONE:
            return "none";
        case ChangeKind::MEAN_UP:
            return "mean-up";
        case ChangeKind::MEAN_DOWN:
            return "mean-down";
        case ChangeKind::SPREAD_UP:
            return "spread-up";
    }
    return "?";
}

double ChangeDetector::siegmundArl(double h, double k) noexcept {
    const double b = h + SIEGMUND_OVERSHOOT;
    const double x = 2.0 * k * b;
    // expm1 keeps the small-x case accurate: e^x − x − 1 = expm1(x) − x.
    return (std::expm1(x) - x) / (2.0 * k * k);
}

double ChangeDetector::thresholdForArl(double arl, double k) noexcept {
    // siegmundArl is increasing in h; h = 0 is the smallest meaningful threshold.
    double lo = 0.0;
    double hi = 1.0;
    while (siegmundArl(hi, k) < arl && hi < 1e6) {
        hi *= 2.0;
    }
    for (int i = 0; i < 200 && hi - lo > 1e-10 * hi; ++i) {
        const double mid = 0.5 * (lo + hi);
        (siegmundArl(mid, k) < arl ? lo : hi) = mid;
    }
    return 0.5 * (lo + hi);
}

ChangeDetector::ChangeDetector(const ChangeDetectorConfig& config) noexcept : m_cfg(config) {
    m_m = std::max<std::uint32_t>(10U, m_cfg.blockSamples);
    const double m = static_cast<double>(m_m);
    const double dt = std::isfinite(m_cfg.sampleInterval_s) && m_cfg.sampleInterval_s > 0.0
                          ? m_cfg.sampleInterval_s
                          : 1.0;
    m_meanOn = std::isfinite(m_cfg.meanShift_sigma) && m_cfg.meanShift_sigma > 0.0;
    const double ratio =
        std::isfinite(m_cfg.varianceRatio) && m_cfg.varianceRatio > 1.0 ? m_cfg.varianceRatio : 1.5;
    m_kSpread = 0.5 * (std::cbrt(ratio) - 1.0) / std::sqrt(2.0 / (9.0 * m));
    // Run length of the combined test in blocks; the active CUSUMs share the false-alarm
    // budget equally.
    const double blocks = std::max(1.0, m_cfg.falseAlarmInterval_s / (m * dt));
    const double tests = m_meanOn ? 3.0 : 1.0;
    m_hSpread = thresholdForArl(tests * blocks, m_kSpread);
    m_kMean = m_meanOn ? 0.5 * m_cfg.meanShift_sigma * std::sqrt(m) : 0.0;
    m_hMean = m_meanOn ? thresholdForArl(tests * blocks, m_kMean) : 0.0;
}

void ChangeDetector::reset() noexcept {
    m_n = 0;
    m_sum = m_sumSq = 0.0;
    m_cUp = m_cDown = m_cSpread = 0.0;
}

ChangeEvent ChangeDetector::update(double residual_nT, double sigma_nT, double t_unix_s) noexcept {
    ChangeEvent ev;
    if (!std::isfinite(residual_nT) || !std::isfinite(sigma_nT) || !(sigma_nT > 0.0) ||
        !std::isfinite(t_unix_s)) {
        return ev;
    }
    const double u = residual_nT / sigma_nT;
    if (m_n == 0) {
        m_blockStart_s = t_unix_s;
    }
    ++m_n;
    m_sum += u;
    m_sumSq += u * u;
    if (m_n < m_m) {
        return ev;
    }
    const double m = static_cast<double>(m_m);
    const double a = m_sum / std::sqrt(m);
    const double c = 2.0 / (9.0 * m);
    const double w = (std::cbrt(m_sumSq / m) - (1.0 - c)) / std::sqrt(c);
    const double blockStart = m_blockStart_s;
    m_n = 0;
    m_sum = m_sumSq = 0.0;
    // A CUSUM that leaves zero starts an excursion: its start is the change-time estimate.
    auto step = [blockStart](double& cusum, double& start, double x, double k) {
        if (cusum <= 0.0) {
            start = blockStart;
        }
        cusum = std::max(0.0, cusum + x - k);
    };
    if (m_meanOn) {
        step(m_cUp, m_startUp_s, a, m_kMean);
        step(m_cDown, m_startDown_s, -a, m_kMean);
    }
    step(m_cSpread, m_startSpread_s, w, m_kSpread);
    // The largest exceedance (relative to its threshold) names the change.
    const double rUp = m_meanOn ? m_cUp / m_hMean : 0.0;
    const double rDown = m_meanOn ? m_cDown / m_hMean : 0.0;
    const double rSpread = m_cSpread / m_hSpread;
    const double best = std::max({rUp, rDown, rSpread});
    if (best <= 1.0) {
        return ev;
    }
    ev.t_unix_s = t_unix_s;
    if (best == rSpread) {
        ev.kind = ChangeKind::SPREAD_UP;
        ev.statistic = m_cSpread;
        ev.threshold = m_hSpread;
        ev.onset_unix_s = m_startSpread_s;
    } else if (best == rUp) {
        ev.kind = ChangeKind::MEAN_UP;
        ev.statistic = m_cUp;
        ev.threshold = m_hMean;
        ev.onset_unix_s = m_startUp_s;
    } else {
        ev.kind = ChangeKind::MEAN_DOWN;
        ev.statistic = m_cDown;
        ev.threshold = m_hMean;
        ev.onset_unix_s = m_startDown_s;
    }
    reset();
    return ev;
}

}  // namespace magcal::calib
