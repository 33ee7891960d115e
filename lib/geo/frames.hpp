#pragma once
/// @file frames.hpp
/// @brief Position frames, their names, the Earth-orientation settings and the per-sample fault
/// code shared by `geodetic.hpp` and `transformer.hpp`.
///
/// Frames (see lib/geo/README.md for the conventions in full):
/// - `GCRS`: Geocentric Celestial Reference System, the frame of IAU 2006/2000A. Telemetry
///   `eci_*` columns and "J2000" inputs are taken to be GCRS, *without* a frame-bias correction:
///   that is how modern products (SPICE "J2000", GMAT/STK "EarthMJ2000Eq", CCSDS OEM "EME2000"
///   written by ICRF-based tools) treat J2000 in practice. The frame bias (pole offsets
///   ξ₀ = −16.6 mas, η₀ = −6.8 mas, equinox offset dα₀ = −14.6 mas: ≈ 23 mas in all) moves a
///   LEO position by ≈ 0.8 m.
/// - `EME2000`: the dynamical mean equator and equinox of J2000.0 in the strict IAU sense. The
///   frame bias (ERFA `eraBp06`) is applied to get GCRS. Use it only for data known to be in the
///   pre-ICRS FK5/J2000 dynamical frame.
/// - `TEME`: True Equator, Mean Equinox of date, the output frame of SGP4. TEME → ITRS rotates
///   by GMST (IAU 1982, ERFA `eraGmst82` of UT1) and then polar motion (Vallado et al. 2006).
/// - `ITRS`: International Terrestrial Reference System (≈ WGS84 ECEF to centimetres). Telemetry
///   `ecef_*` columns.
/// - `GEODETIC`: WGS84 latitude, longitude (degrees) and height above the ellipsoid (metres),
///   through GeographicLib `Geocentric::WGS84()`. Telemetry `lat_deg,lon_deg,alt_m`.
///
/// Positions are metres and velocities metres per second in every Cartesian frame. For
/// `GEODETIC`, a "position" vector is (lat_deg, lon_deg, alt_m).

#include <cstdint>
#include <string_view>

#include <Eigen/Core>
#include <tl/expected.hpp>

#include "core/result.hpp"
#include "core/time.hpp"

namespace magcal::geo {

/// Radians per arcsecond (polar motion is published in arcseconds).
inline constexpr double RAD_PER_ARCSEC = 3.14159265358979323846 / (180.0 * 3600.0);
/// Largest |xp|, |yp| accepted by `validate(FrameConfig)` [rad] (2″; real values stay < 0.6″).
inline constexpr double MAX_ABS_POLAR_MOTION_RAD = 2.0 * RAD_PER_ARCSEC;
/// Largest cache refresh interval accepted by `validate(FrameConfig)` [s] (one day).
inline constexpr double MAX_REFRESH_INTERVAL_S = 86400.0;
/// Largest nutation anchor spacing accepted by `validate(FrameConfig)` [s] (six hours).
inline constexpr double MAX_ANCHOR_INTERVAL_S = 21600.0;

/// The frames a position can be given in.
enum class PositionFrame : std::uint8_t {
    GCRS,      ///< celestial, IAU 2006/2000A (≈ J2000/ECI, no frame bias applied)
    EME2000,   ///< dynamical mean J2000 frame; frame bias applied to reach GCRS
    TEME,      ///< SGP4 output frame
    ITRS,      ///< Earth-fixed (≈ WGS84 ECEF)
    GEODETIC,  ///< WGS84 (lat_deg, lon_deg, alt_m)
};

/// Canonical lower-case name: "gcrs", "eme2000", "teme", "itrs", "geodetic".
std::string_view toString(PositionFrame frame) noexcept;

/// Parses a frame name, case-insensitively. Canonical names plus aliases: "eci" and "j2000" →
/// GCRS (see the file comment), "ecef" → ITRS, "lla"/"wgs84" → GEODETIC.
/// @return the frame, or INVALID_ARGUMENT naming the text and listing the accepted names.
Result<PositionFrame> parsePositionFrame(std::string_view name);

/// Why a per-sample frame computation failed. Small, so the hot path can return it.
enum class FrameFault : std::uint8_t {
    NON_FINITE_TIME,        ///< t is NaN or inf
    TIME_OUT_OF_RANGE,      ///< outside the calendar or ERFA's leap-second table (see time.hpp)
    NON_FINITE_POSITION,    ///< a position component is NaN or inf
    NON_FINITE_VELOCITY,    ///< a velocity component is NaN or inf
    LATITUDE_OUT_OF_RANGE,  ///< geodetic latitude outside [−90°, 90°]
    AT_EARTH_CENTRE,        ///< |r| < MIN_GEODETIC_RADIUS_M: no geodetic point is defined
    NO_VELOCITY_IN_FRAME,   ///< velocity requested for GEODETIC input, which has none
    UNKNOWN_FRAME,          ///< a PositionFrame value outside the enum
};

/// Name of a fault, e.g. "NON_FINITE_POSITION".
std::string_view toString(FrameFault fault) noexcept;

/// An `Error` for a fault, naming the frame, time (Unix and ISO 8601) and the offending values.
/// INVALID_ARGUMENT for bad input; OUT_OF_RANGE for TIME_OUT_OF_RANGE; DEGENERATE for
/// AT_EARTH_CENTRE; UNSUPPORTED for NO_VELOCITY_IN_FRAME. Allocates (call it off the hot path).
Error describe(FrameFault fault, PositionFrame frame, double t_unix_s,
               const Eigen::Vector3d& value);

/// Converts a per-sample result into a `Result<T>` with a message naming the value.
template <typename T>
Result<T> explain(const tl::expected<T, FrameFault>& r, PositionFrame frame, double t_unix_s,
                  const Eigen::Vector3d& value) {
    if (r) {
        return *r;
    }
    return tl::unexpected<Error>(describe(r.error(), frame, t_unix_s, value));
}

/// Earth-orientation and cache settings. Defaults: DUT1 = 0, polar motion 0, 60 s refresh.
/// Get the values from IERS Bulletin A (xp, yp in arcsec: multiply by RAD_PER_ARCSEC).
struct FrameConfig {
    time::TimeConfig time{};  ///< DUT1 and the leap-table policy
    double xp_rad{0.0};       ///< [rad] polar motion x_p (IERS), |x| ≤ MAX_ABS_POLAR_MOTION_RAD
    double yp_rad{0.0};       ///< [rad] polar motion y_p (IERS), |y| ≤ MAX_ABS_POLAR_MOTION_RAD
    /// [s] of *sample* time between refreshes of the cached bias-precession-nutation matrix in
    /// `FrameTransformer`; 0 refreshes on every call. Range [0, MAX_REFRESH_INTERVAL_S].
    double refreshInterval_s{60.0};
    /// [s] spacing of the exact IAU 2006/2000A CIP evaluations (X, Y, s from `eraXys06a`,
    /// ~30 µs each) on a UTC grid aligned to multiples of this value. Each cache refresh
    /// interpolates X, Y, s linearly between the two anchors around it and builds the matrix
    /// with `eraC2ixys` (< 1 µs), so a refresh at 1 Hz sampling costs almost nothing. The
    /// interpolation error is < 1e-10 rad (< 1 mm at LEO) for 3600 s. 0 disables anchoring:
    /// every refresh calls `eraC2i06a`. Range 0 or [1, MAX_ANCHOR_INTERVAL_S].
    double anchorInterval_s{3600.0};
};

/// Checks every field; the message names the field and value.
Result<void> validate(const FrameConfig& cfg);

/// A WGS84 geodetic point. Degrees because GeographicLib, the CLI, the CSV format and the JSON
/// output all use them.
struct GeodeticPoint {
    double lat_deg{0.0};  ///< [deg] geodetic latitude, −90..90
    double lon_deg{0.0};  ///< [deg] longitude, east positive; (−180, 180] on output
    double alt_m{0.0};    ///< [m] height above the WGS84 ellipsoid
};

/// A position and velocity in one Cartesian frame.
struct PosVel {
    Eigen::Vector3d pos_m{Eigen::Vector3d::Zero()};    ///< [m]
    Eigen::Vector3d vel_m_s{Eigen::Vector3d::Zero()};  ///< [m/s]
};

}  // namespace magcal::geo
