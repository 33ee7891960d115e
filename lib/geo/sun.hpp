// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file sun.hpp
/// @brief The Sun's direction for the daemon's sun–mag angle: ERFA's Earth ephemeris (eraEpv00,
/// geocentric position of the Sun in GCRS axes) and a cached ephemeris that returns the unit
/// direction from a spacecraft in GCRS or ITRS. Pure, allocation-free.

#include <Eigen/Core>

#include "geo/transformer.hpp"

namespace magcal::geo {

/// [m] IAU 2012 astronomical unit.
inline constexpr double AU_M = 149597870700.0;

/// The Sun's geocentric position [m, GCRS axes] at `t_unix_s` (UTC). TT − UTC is taken as
/// 69.184 s (37 leap seconds + 32.184 s): one second off moves the Sun by 0.04", far below what
/// a sun–mag angle can resolve.
Eigen::Vector3d sunPositionGcrs_m(double t_unix_s) noexcept;

/// The unit Sun direction from a spacecraft, cached: the Sun moves ~1°/day, so its geocentric
/// position is recomputed only when the sample time is more than REFRESH_S from the cached one.
class SunEphemeris {
public:
    static constexpr double REFRESH_S = 60.0;

    explicit SunEphemeris(FrameTransformer frames) noexcept : m_frames(frames) {}
    /// The unit Sun direction from the spacecraft in GCRS.
    /// @param[in] pos_gcrs_m [m] spacecraft position (parallax: 0.003° at 7000 km)
    Eigen::Vector3d sunGcrs(double t_unix_s, const Eigen::Vector3d& pos_gcrs_m) noexcept;
    /// The unit Sun direction from the spacecraft in ITRS.
    /// @return false when the frames fail (leap table, NaN); `sun_itrs` is then unspecified
    bool sunItrs(double t_unix_s, const Eigen::Vector3d& pos_gcrs_m,
                 Eigen::Vector3d& sun_itrs) noexcept;

private:
    FrameTransformer m_frames;
    Eigen::Vector3d m_sun_gcrs_m{Eigen::Vector3d::UnitX()};
    double m_sunT_unix_s{-1e300};
};

}  // namespace magcal::geo
