#pragma once
/// @file metrics.hpp
/// @brief The paper's figures: mean magnitude error (Table 2), angular change between vectors
/// calibrated by two sets (Fig. 11), and sun–mag angle error (Table 4).

#include <algorithm>
#include <array>
#include <cmath>
#include <span>

#include "calib/types.hpp"

namespace magcal::calib {

/// Magnitude error statistics of a set on data (Table 2 uses mean_abs_nT).
ResidualStats magnitudeError(std::span<const Observation> data,
                             const CalibrationParams& params) noexcept;

/// Statistics of an angle over samples (degrees: the paper's unit, named so).
struct AngleStats {
    std::size_t n{0};
    double mean_deg{0.0};
    double max_deg{0.0};
    double std_deg{0.0};  ///< population standard deviation
};

/// Running sums of angles [deg] → AngleStats (one definition for angularChange and the
/// replay's row store).
struct AngleAccumulator {
    std::size_t n{0};
    double sum{0.0}, sumSq{0.0}, maxDeg{0.0};
    void add(double deg) noexcept {
        ++n;
        sum += deg;
        sumSq += deg * deg;
        maxDeg = std::max(maxDeg, deg);
    }
    AngleStats stats() const noexcept {
        AngleStats s;
        s.n = n;
        if (n > 0) {
            const double nn = static_cast<double>(n);
            s.mean_deg = sum / nn;
            s.max_deg = maxDeg;
            s.std_deg = std::sqrt(std::max(0.0, sumSq / nn - s.mean_deg * s.mean_deg));
        }
        return s;
    }
};

/// Angle between apply(a, obs) and apply(b, obs), per sample. Samples where either vector is
/// zero are skipped.
AngleStats angularChange(std::span<const Observation> data, const CalibrationParams& a,
                         const CalibrationParams& b) noexcept;

/// A sample with a sun vector in the sensor frame and the reference sun–field angle.
struct SunMagSample {
    Observation obs{};
    std::array<double, 3> sun_S{};   ///< sun direction, sensor frame (any length > 0)
    double refSunMagAngle_rad{0.0};  ///< angle between sun and reference field, inertial frame
};

/// |angle(sun_S, B_C) − refSunMagAngle| statistics (the paper's sun–mag angle error).
AngleStats sunMagAngleError(std::span<const SunMagSample> data,
                            const CalibrationParams& params) noexcept;

}  // namespace magcal::calib
