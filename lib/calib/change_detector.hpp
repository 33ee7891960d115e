#pragma once
/// @file change_detector.hpp
/// @brief Sequential detection of a calibration change from the stream of normalised magnitude
/// residuals u_k = (|B_C| − |B_ref|)/σ_r,k (or EKF innovations over √S_k): pure maths, for the
/// daemon's hot path (no allocation, O(1) per sample).
///
/// The residuals are pooled into blocks of m samples. Per block, two statistics that are
/// standard normal while the calibration is right (u_k ~ N(0, 1), independent):
///   a = Σu/√m                                       (the mean; a step seen from a fixed
///                                                    attitude shifts it),
///   w = ((Σu²/m)^(1/3) − (1 − 2/(9m))) / √(2/(9m))  (Wilson–Hilferty transform of χ²_m/m: the
///                                                    spread; a step seen from a tumbling
///                                                    attitude averages out of the mean but not
///                                                    out of the spread).
/// One-sided CUSUMs run on them: C^σ on w always, and, when meanShift_sigma > 0, C⁺ on a and
/// C⁻ on −a; each C_j = max(0, C_{j−1} + x_j − k) with reference value k = δ/2 for the
/// smallest shift δ (in block σ) to be detected, and an alarm when C > h. Σu² is the raw
/// second moment, so w also rises for a mean shift (Σu²/m ≈ 1 + μ²): the spread test alone
/// detects a large change from any attitude. The mean tests are off by default because the
/// residual mean along an orbit is where the reference error's correlation shows most (an
/// external field held for minutes shifts every block mean of an auroral pass; on the
/// step-change scenario they raised 6–24 false alarms in 8 orbits at a design rate of one per
/// 100 orbits, while the spread test raised none): enable them for white residuals (e.g.
/// innovations of a filter that models the correlation).
///
/// Threshold from the false-alarm rate (Siegmund 1985, corrected diffusion approximation of the
/// CUSUM's average run length for N(0,1) increments, b = h + 1.166):
///   ARL₀(h, k) = (exp(2kb) − 2kb − 1) / (2k²)   [blocks].
/// The configured false-alarm interval T_FA (e.g. 100 orbits) gives the run length of the
/// combined test in blocks, T_FA/(m·Δt); the c active CUSUMs (1 or 3) alarm (nearly)
/// independently, so their rates add: each gets ARL₀ = c·T_FA/(m·Δt), and h solves
/// Siegmund's equation for it (bisection; monotone in h). The derivation is checked by Monte-Carlo
/// in tests/unit/calib/change_detector_test.cpp.
///
/// Limits: u must be normalised by a realistic σ_r (sensor and reference error); a σ_r that is
/// too small for the data (an unmodelled external field) makes C^σ alarm, one that is too large
/// delays detection. Correlated residuals (the reference error along the orbit) shorten the
/// false-alarm interval compared with the white-noise design.

#include <cstdint>

namespace magcal::calib {

struct ChangeDetectorConfig {
    double sampleInterval_s{1.0};  ///< [s] nominal Δt of the residual stream
    /// [s] mean time between false alarms with an unchanged calibration (default: 100 orbits
    /// of 5677 s, a 500 km LEO).
    double falseAlarmInterval_s{100.0 * 5677.0};
    std::uint32_t blockSamples{30};  ///< m residuals per block (≥ 10: Wilson–Hilferty holds)
    /// Smallest mean shift to detect, per sample, in σ_r units: the block mean shifts by
    /// meanShift_sigma·√m and the mean CUSUMs use k = meanShift_sigma·√m/2. 0 (default) = the
    /// mean tests are off (see the file comment).
    double meanShift_sigma{0.0};
    /// Smallest variance ratio to detect (σ²_after/σ²_before > 1): the spread statistic w
    /// shifts by about (ratio^(1/3) − 1)/√(2/(9m)), and its CUSUM uses half of that.
    double varianceRatio{1.5};
};

/// Which test alarmed.
enum class ChangeKind : std::uint8_t {
    NONE,       ///< no change detected at this sample
    MEAN_UP,    ///< the residual mean went up (|B_C| too large)
    MEAN_DOWN,  ///< the residual mean went down
    SPREAD_UP,  ///< the residual spread went up (a change seen from a varying attitude)
};
const char* toString(ChangeKind kind) noexcept;

/// A detection (kind NONE: nothing at this sample).
struct ChangeEvent {
    ChangeKind kind{ChangeKind::NONE};
    double t_unix_s{0.0};      ///< [s] time of the sample that completed the alarming block
    double onset_unix_s{0.0};  ///< [s] estimated change time: start of the CUSUM's last excursion
    double statistic{0.0};     ///< the CUSUM value at the alarm (block σ units)
    double threshold{0.0};     ///< its threshold h
    explicit operator bool() const noexcept { return kind != ChangeKind::NONE; }
};

class ChangeDetector {
public:
    /// Invalid values are clamped (m ≥ 10, variance ratio > 1, interval ≥ one block).
    explicit ChangeDetector(const ChangeDetectorConfig& config = {}) noexcept;

    /// Add one residual. residual_nT/sigma_nT is the normalised residual; a non-finite value or
    /// sigma ≤ 0 is ignored (NONE). After an alarm every statistic restarts from zero, so the
    /// next alarm needs new evidence. noexcept, no allocation.
    ChangeEvent update(double residual_nT, double sigma_nT, double t_unix_s) noexcept;

    /// Restart all statistics (e.g. after the caller re-learned the calibration).
    void reset() noexcept;

    /// The derived design (mean threshold and reference 0 when the mean tests are off).
    bool meanTestsOn() const noexcept { return m_meanOn; }
    double meanThreshold() const noexcept { return m_hMean; }
    double spreadThreshold() const noexcept { return m_hSpread; }
    double meanReference() const noexcept { return m_kMean; }
    double spreadReference() const noexcept { return m_kSpread; }
    std::uint32_t blockSamples() const noexcept { return m_m; }
    /// Current CUSUM values (C⁺, C⁻, C^σ) in block σ units.
    double cusumUp() const noexcept { return m_cUp; }
    double cusumDown() const noexcept { return m_cDown; }
    double cusumSpread() const noexcept { return m_cSpread; }

    /// Siegmund's approximation of the in-control average run length (in increments) of a
    /// one-sided CUSUM on N(0,1) increments with reference value k > 0 and threshold h.
    static double siegmundArl(double h, double k) noexcept;
    /// The threshold h whose siegmundArl(h, k) equals arl (bisection to 1e-10 relative).
    static double thresholdForArl(double arl, double k) noexcept;

private:
    ChangeDetectorConfig m_cfg;
    std::uint32_t m_m;
    bool m_meanOn;
    double m_kMean, m_kSpread, m_hMean, m_hSpread;
    // block accumulation
    std::uint32_t m_n{0};
    double m_sum{0.0}, m_sumSq{0.0}, m_blockStart_s{0.0};
    // CUSUMs and the start time of their current excursion
    double m_cUp{0.0}, m_cDown{0.0}, m_cSpread{0.0};
    double m_startUp_s{0.0}, m_startDown_s{0.0}, m_startSpread_s{0.0};
};

}  // namespace magcal::calib
