#pragma once
/// @file screening.hpp
/// @brief Sample screening with a reason code for every rejection and a count per reason
/// (design.md list), including the paper's two rules and a robust-residual outlier test.

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "calib/types.hpp"

namespace magcal::calib {

enum class RejectReason : std::uint8_t {
    ACCEPTED = 0,
    NON_FINITE,              ///< a field, reference, sigma or regressor is NaN/inf
    SATURATED,               ///< the sensor flagged saturation, or |raw axis| >= saturation limit
    POSITION_MISSING,        ///< no position for this sample
    POSITION_STALE,          ///< position older than maxPositionAge_s
    TIME_OUTSIDE_MODEL,      ///< sample time outside the reference model's validity
    ALTITUDE_OUTSIDE_MODEL,  ///< height outside the reference model's validity
    PAYLOAD_CURRENT_ON,      ///< the paper's rule: payload current != 0 (optional with +hk)
    REFERENCE_MISMATCH,      ///< the paper's rule: |raw|·gain guess more than 25% from |B_ref|
    ROBUST_OUTLIER,          ///< calibrated residual beyond k robust sigmas
    COUNT_,                  ///< number of codes (not a reason)
};
inline constexpr std::size_t REJECT_REASON_COUNT = static_cast<std::size_t>(RejectReason::COUNT_);

/// Upper-snake name, e.g. "REFERENCE_MISMATCH" (used as JSON keys by replay).
const char* toString(RejectReason reason) noexcept;

/// What the screen needs beside the observation. The caller (replay, daemon) fills the flags.
struct ScreenInput {
    Observation obs{};
    bool positionValid{true};
    double positionAge_s{0.0};  ///< [s] age of the position used for the reference
    bool timeInModel{true};
    bool altitudeInModel{true};
    bool saturated{false};         ///< the driver's own saturation flag
    double payloadCurrent_A{0.0};  ///< [A]
};

struct ScreeningConfig {
    double maxRelativeMismatch{0.25};  ///< the paper's 25% rule on | |B_C| − |B_ref| | / |B_ref|
    bool rejectPayloadCurrent{true};   ///< the paper's rule; turn off when fitting +hk
    double payloadCurrentEpsilon_A{0.0};  ///< |I| > epsilon counts as "on"
    double maxPositionAge_s{60.0};
    double saturation_nT{800000.0};  ///< |axis| at or beyond this is saturated (RM3100: ±800 µT)
    double outlierK{5.0};            ///< robust outlier threshold, in robust sigmas; 0 = off
};

/// Per-sample screen (streaming). The 25% rule and the outlier test use `current` (the active
/// set) to calibrate; the outlier scale is a running robust estimate (median-like EWMA of |r|,
/// floored at the sample's own σ_r) so one bad burst cannot widen it much.
class Screening {
public:
    explicit Screening(const ScreeningConfig& config = {}) noexcept : m_cfg(config) {}

    /// Classify one sample and count it. Real-time safe (no allocation).
    RejectReason check(const ScreenInput& in, const CalibrationParams& current) noexcept;

    const std::array<std::uint64_t, REJECT_REASON_COUNT>& counts() const noexcept {
        return m_counts;
    }
    std::uint64_t count(RejectReason r) const noexcept {
        return m_counts[static_cast<std::size_t>(r)];
    }
    void resetCounts() noexcept { m_counts.fill(0); }
    const ScreeningConfig& config() const noexcept { return m_cfg; }

private:
    ScreeningConfig m_cfg;
    std::array<std::uint64_t, REJECT_REASON_COUNT> m_counts{};
    double m_robustScale_nT{0.0};
    std::uint64_t m_scaleCount{0};
};

/// Batch robust-outlier flags: |r_k − median| > k · 1.4826·MAD (MAD floored at the sample's
/// σ_r). Returns one flag per observation (true = outlier).
std::vector<bool> robustOutliers(std::span<const Observation> data, const CalibrationParams& params,
                                 double k = 5.0);

}  // namespace magcal::calib
