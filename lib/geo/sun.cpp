// SPDX-License-Identifier: Apache-2.0
#include "geo/sun.hpp"

#include <erfa.h>

#include <cmath>

namespace magcal::geo {

Eigen::Vector3d sunPositionGcrs_m(double t_unix_s) noexcept {
    const double ttFromUtc_s = 69.184;
    const double jd2 = (t_unix_s + ttFromUtc_s) / 86400.0 - 0.5;  // from JD 2440588.0
    double pvh[2][3];
    double pvb[2][3];
    (void)eraEpv00(2440588.0, jd2, pvh, pvb);  // the status only warns outside 1900-2100
    // pvh is the Earth's heliocentric position: the Sun's geocentric one is its negative.
    return Eigen::Vector3d(-pvh[0][0], -pvh[0][1], -pvh[0][2]) * AU_M;
}

Eigen::Vector3d SunEphemeris::sunGcrs(double t_unix_s, const Eigen::Vector3d& pos_gcrs_m) noexcept {
    if (std::abs(t_unix_s - m_sunT_unix_s) > REFRESH_S) {
        m_sun_gcrs_m = sunPositionGcrs_m(t_unix_s);
        m_sunT_unix_s = t_unix_s;
    }
    return (m_sun_gcrs_m - pos_gcrs_m).normalized();
}

bool SunEphemeris::sunItrs(double t_unix_s, const Eigen::Vector3d& pos_gcrs_m,
                           Eigen::Vector3d& sun_itrs) noexcept {
    const Eigen::Vector3d s = sunGcrs(t_unix_s, pos_gcrs_m);
    auto m = m_frames.gcrsToItrsMatrix(t_unix_s);
    if (!m) {
        return false;
    }
    sun_itrs = *m * s;
    return std::isfinite(sun_itrs.x()) && std::isfinite(sun_itrs.y()) &&
           std::isfinite(sun_itrs.z());
}

}  // namespace magcal::geo
