// SPDX-License-Identifier: MIT
#include "calib/metrics.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>

#include "calib/fisher.hpp"
#include "calib/params.hpp"
#include "core/units.hpp"

namespace magcal::calib {

namespace {
double angleBetween(const Eigen::Vector3d& a, const Eigen::Vector3d& b) noexcept {
    return std::atan2(a.cross(b).norm(), a.dot(b));
}

}  // namespace

ResidualStats magnitudeError(std::span<const Observation> data,
                             const CalibrationParams& params) noexcept {
    return residualStats(data, params);
}

AngleStats angularChange(std::span<const Observation> data, const CalibrationParams& a,
                         const CalibrationParams& b) noexcept {
    AngleAccumulator acc;
    for (const Observation& o : data) {
        const Eigen::Vector3d va = apply(a, o);
        const Eigen::Vector3d vb = apply(b, o);
        if (va.norm() > 0.0 && vb.norm() > 0.0 && va.allFinite() && vb.allFinite()) {
            acc.add(angleBetween(va, vb) * units::DEG_PER_RAD);
        }
    }
    return acc.stats();
}

AngleStats sunMagAngleError(std::span<const SunMagSample> data,
                            const CalibrationParams& params) noexcept {
    AngleAccumulator acc;
    for (const SunMagSample& s : data) {
        const Eigen::Vector3d sun(s.sun_S[0], s.sun_S[1], s.sun_S[2]);
        const Eigen::Vector3d b = apply(params, s.obs);
        if (sun.norm() > 0.0 && b.norm() > 0.0 && sun.allFinite() && b.allFinite() &&
            std::isfinite(s.refSunMagAngle_rad)) {
            acc.add(std::abs(angleBetween(sun, b) - s.refSunMagAngle_rad) * units::DEG_PER_RAD);
        }
    }
    return acc.stats();
}

}  // namespace magcal::calib
