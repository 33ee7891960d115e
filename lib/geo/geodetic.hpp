#pragma once
/// @file geodetic.hpp
/// @brief ITRS (≈ WGS84 ECEF) ↔ WGS84 geodetic, and the local NED frame, through GeographicLib
/// `Geocentric::WGS84()` (exact to round-off for all inputs, including the poles).
///
/// All functions are `noexcept`, allocation-free and thread-safe; they run per sample.
/// Height limits (−1 km … 850 km for the WMM) are the field model's business, not checked here.

#include <Eigen/Core>
#include <tl/expected.hpp>

#include "geo/frames.hpp"

namespace magcal::geo {

/// Below this distance from the Earth's centre [m], `itrsToGeodetic` refuses: a zero vector is
/// almost always a missing-position sentinel, and the geodetic point is undefined at the origin.
inline constexpr double MIN_GEODETIC_RADIUS_M = 1.0;

/// WGS84 geodetic → ITRS position.
/// @param[in] p latitude −90..90 deg, any finite longitude [deg], finite height [m]
/// @return pos_itrs_m [m], or NON_FINITE_POSITION / LATITUDE_OUT_OF_RANGE
tl::expected<Eigen::Vector3d, FrameFault> geodeticToItrs(const GeodeticPoint& p) noexcept;

/// ITRS position → WGS84 geodetic (longitude in (−180, 180]; at a pole the longitude is 0).
/// @param[in] pos_itrs_m [m]
/// @return the point, or NON_FINITE_POSITION / AT_EARTH_CENTRE (|r| < MIN_GEODETIC_RADIUS_M)
tl::expected<GeodeticPoint, FrameFault> itrsToGeodetic(const Eigen::Vector3d& pos_itrs_m) noexcept;

/// The rotation from the local North-East-Down frame at `p` to ITRS:
/// `v_itrs = dcm_itrs_ned * v_ned`. Its transpose takes ITRS vectors (e.g. a field) to NED.
/// Only latitude and longitude matter (geodetic, i.e. normal to the ellipsoid). Inputs are not
/// checked: pass a point that `geodeticToItrs` accepted.
Eigen::Matrix3d dcmItrsNed(const GeodeticPoint& p) noexcept;

}  // namespace magcal::geo
