#pragma once
/// @file environment.hpp
/// @brief The simulator's environment models: Sun and cylindrical Earth shadow, a tilted
/// dipole (test truth and the geomagnetic axis), the Dst series, the ring-current field and the
/// auroral-zone weight. See lib/sim/README.md for the maths and defaults.

#include <utility>
#include <vector>

#include <Eigen/Core>

#include "geo/sun.hpp"

namespace magcal::sim {

/// The simulator's Sun is the daemon's: lib/geo's ephemeris (geo/sun.hpp: ERFA `eraEpv00`,
/// GCRS, metres), so simulated sun vectors and the ones magcald computes agree exactly.
using geo::AU_M;
using geo::sunPositionGcrs_m;

/// Cylindrical shadow: in eclipse when behind the Earth (r·ŝ < 0) and within one Earth radius
/// of the Earth–Sun line. @param[in] pos_gcrs_m spacecraft, @param[in] sun_gcrs_m Sun [m]
bool inCylindricalShadow(const Eigen::Vector3d& pos_gcrs_m,
                         const Eigen::Vector3d& sun_gcrs_m) noexcept;

/// Unit vector (ITRS) towards the geomagnetic north pole at `lat_deg`, `lon_deg` (geocentric).
/// The main field at the geomagnetic equator points along it.
Eigen::Vector3d geomagneticNorthItrs(double poleLat_deg, double poleLon_deg) noexcept;

/// Centred dipole field [nT, ITRS] at `pos_itrs_m`: B = B0 (R/r)³ [3(m̂·r̂)r̂ − m̂] with the moment
/// m̂ = −north (pointing to the geomagnetic south pole). B0 = 29733 nT is |g10,g11,h11| of
/// IGRF-14 at 2025.
Eigen::Vector3d dipoleFieldItrs_nT(const Eigen::Vector3d& pos_itrs_m,
                                   const Eigen::Vector3d& north_itrs, double b0_nT) noexcept;

/// A Dst series: (time since the scenario epoch [h], Dst [nT]) knots, linearly interpolated,
/// held constant outside. An empty series is the constant `quiet_nT`.
class DstSeries {
public:
    DstSeries() = default;
    DstSeries(double quiet_nT, std::vector<std::pair<double, double>> knots_h_nT);
    /// Dst [nT] at `dt_s` seconds after the epoch. noexcept, no allocation.
    double at(double dt_s) const noexcept;

private:
    double m_quiet_nT{0.0};
    std::vector<std::pair<double, double>> m_knots;
};

/// Weight in [0, 1] of the auroral-zone perturbation at magnetic latitude |mlat|: 1 between
/// `min_deg` and `max_deg`, a cos² taper over `edge_deg` outside both, 0 beyond.
double auroralWeight(double absMlat_deg, double min_deg, double max_deg, double edge_deg) noexcept;

}  // namespace magcal::sim
