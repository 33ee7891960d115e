#include "geo/geodetic.hpp"

#include <cmath>

#include <GeographicLib/Geocentric.hpp>

#include "core/units.hpp"

namespace magcal::geo {
namespace {

// Longitude into (-180, 180].
double wrapLongitude(double lon_deg) noexcept {
    double l = std::remainder(lon_deg, 360.0);
    if (l <= -180.0) {
        l += 360.0;
    }
    return l;
}

}  // namespace

tl::expected<Eigen::Vector3d, FrameFault> geodeticToItrs(const GeodeticPoint& p) noexcept {
    if (!std::isfinite(p.lat_deg) || !std::isfinite(p.lon_deg) || !std::isfinite(p.alt_m)) {
        return tl::unexpected(FrameFault::NON_FINITE_POSITION);
    }
    if (p.lat_deg < -90.0 || p.lat_deg > 90.0) {
        return tl::unexpected(FrameFault::LATITUDE_OUT_OF_RANGE);
    }
    Eigen::Vector3d r;
    GeographicLib::Geocentric::WGS84().Forward(p.lat_deg, p.lon_deg, p.alt_m, r.x(), r.y(), r.z());
    return r;
}

tl::expected<GeodeticPoint, FrameFault> itrsToGeodetic(const Eigen::Vector3d& pos_itrs_m) noexcept {
    if (!pos_itrs_m.allFinite()) {
        return tl::unexpected(FrameFault::NON_FINITE_POSITION);
    }
    if (pos_itrs_m.norm() < MIN_GEODETIC_RADIUS_M) {
        return tl::unexpected(FrameFault::AT_EARTH_CENTRE);
    }
    GeodeticPoint p;
    GeographicLib::Geocentric::WGS84().Reverse(pos_itrs_m.x(), pos_itrs_m.y(), pos_itrs_m.z(),
                                               p.lat_deg, p.lon_deg, p.alt_m);
    if (pos_itrs_m.x() == 0.0 && pos_itrs_m.y() == 0.0) {
        p.lon_deg = 0.0;  // on the axis: atan2(±0, ±0) would give 0 or ±180 by sign of zero
    } else {
        p.lon_deg = wrapLongitude(p.lon_deg);
    }
    return p;
}

Eigen::Matrix3d dcmItrsNed(const GeodeticPoint& p) noexcept {
    const double lat = p.lat_deg * units::RAD_PER_DEG;
    const double lon = p.lon_deg * units::RAD_PER_DEG;
    const double sLat = std::sin(lat);
    const double cLat = std::cos(lat);
    const double sLon = std::sin(lon);
    const double cLon = std::cos(lon);
    Eigen::Matrix3d m;
    // Columns: north, east, down unit vectors expressed in ITRS.
    m << -sLat * cLon, -sLon, -cLat * cLon,  //
        -sLat * sLon, cLon, -cLat * sLon,    //
        cLat, 0.0, -sLat;
    return m;
}

}  // namespace magcal::geo
