#pragma once
/// @file orbit.hpp
/// @brief Kepler orbit with the secular J2 drift of RAAN, argument of perigee and mean anomaly,
/// in GCRS (treated as the inertial frame of the two-body problem and of J2's pole).
///
/// The model is the first-order secular J2 theory (Vallado, "Fundamentals of Astrodynamics",
/// §9.6): the elements are mean elements, only Ω, ω and M drift, linearly in time; short-period
/// J2 terms (≈ 10 km in position at LEO) are not modelled. The J2 pole is GCRS z (the ≈ 0.4°
/// precession of the true pole since J2000 is neglected). That is ample for a calibration
/// simulator: the telemetry positions are whatever the simulator says they are.

#include <Eigen/Core>

#include "core/result.hpp"

namespace magcal::sim {

inline constexpr double EARTH_MU_M3_S2 = 3.986004418e14;  ///< [m^3/s^2] GM (WGS84/EGM96)
inline constexpr double EARTH_RADIUS_M = 6378137.0;       ///< [m] equatorial radius (WGS84)
inline constexpr double EARTH_J2 = 1.08262668e-3;         ///< [-] J2 (EGM96)
/// [rad/s] rate of the mean Sun in right ascension: 2π per tropical year (365.2421897 d).
inline constexpr double SUN_SYNCHRONOUS_RATE_RAD_S =
    2.0 * 3.14159265358979323846 / (365.2421897 * 86400.0);

/// Classical (mean) orbital elements at an epoch.
struct KeplerElements {
    double semiMajorAxis_m{EARTH_RADIUS_M + 500e3};  ///< [m] a > EARTH_RADIUS_M
    double eccentricity{0.0};                        ///< [-] 0 <= e < 1
    double inclination_rad{0.0};                     ///< [rad] 0..π
    double raan_rad{0.0};                            ///< [rad] right ascension of ascending node
    double argPerigee_rad{0.0};                      ///< [rad] argument of perigee
    double meanAnomaly_rad{0.0};                     ///< [rad] mean anomaly at the epoch
};

/// Position and velocity in GCRS.
struct OrbitState {
    Eigen::Vector3d pos_gcrs_m{Eigen::Vector3d::Zero()};    ///< [m]
    Eigen::Vector3d vel_gcrs_m_s{Eigen::Vector3d::Zero()};  ///< [m/s]
};

/// Secular rates of the elements under J2 [rad/s].
struct J2Rates {
    double raan_rad_s{0.0};
    double argPerigee_rad_s{0.0};
    double meanAnomaly_rad_s{0.0};  ///< includes the two-body mean motion n
};

/// The J2 secular rates for `el` (or the two-body mean motion only when `withJ2` is false).
J2Rates j2Rates(const KeplerElements& el, bool withJ2) noexcept;

/// The inclination [rad] that makes RAAN drift at SUN_SYNCHRONOUS_RATE_RAD_S for the given
/// semi-major axis and eccentricity. @return DEGENERATE if no inclination can (a too large).
Result<double> sunSynchronousInclination(double semiMajorAxis_m, double eccentricity);

/// Osculating elements of a GCRS state (two-body). Circular orbits get ω = 0 and M = argument of
/// latitude; equatorial ones Ω = 0. @return INVALID_ARGUMENT for a non-elliptic or degenerate
/// state (r inside the Earth, e >= 1, zero angular momentum).
Result<KeplerElements> elementsFromState(const OrbitState& s);

/// Kepler + secular J2 propagator. Pure and cheap (one Kepler solve per call).
class KeplerJ2Orbit {
public:
    /// @param[in] el mean elements at `epoch_unix_s`; @param[in] withJ2 apply the J2 drift
    KeplerJ2Orbit(const KeplerElements& el, double epoch_unix_s, bool withJ2) noexcept;
    /// The GCRS state at `t_unix_s` (any time, before or after the epoch). noexcept, no alloc.
    OrbitState at(double t_unix_s) const noexcept;
    /// [s] Keplerian period 2π·sqrt(a³/μ).
    double period_s() const noexcept;
    const KeplerElements& elements() const noexcept { return m_el; }
    const J2Rates& rates() const noexcept { return m_rates; }

private:
    KeplerElements m_el;
    double m_epoch_unix_s;
    J2Rates m_rates;
};

}  // namespace magcal::sim
