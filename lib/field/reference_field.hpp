#pragma once
/// @file reference_field.hpp
/// @brief The reference field: one geomagnetic model (WMM, WMMHR, IGRF) loaded once from
/// GeographicLib's `NAME.wmm` + `NAME.wmm.cof` files and evaluated `const`, without allocation,
/// with the validity checks GeographicLib does not make.
///
/// Conventions:
/// - Time is a decimal year (`time::decimalYear(t_unix_s)`), position a WGS84 geodetic point
///   (`geo::GeodeticPoint`: degrees and metres above the ellipsoid).
/// - The field is in nT, in NED (north, east, down at the point, normal to the ellipsoid) and in
///   ITRS (Earth-fixed Cartesian). GeographicLib returns east/north/up; the conversion to NED is
///   made in exactly one place (`reference_field.cpp`, `enuToNed`).
/// - Angles are radians (`I_rad`, `D_rad`): inclination positive down, declination positive east
///   of true north, as in the NOAA tables.
///
/// Validity: a time outside [MinTime, MaxTime] or a height outside [MinHeight, MaxHeight] of
/// the model's metadata (WMM: 5 years from the epoch, −1 km … 850 km) is an error status, not a
/// silently extrapolated value. Extrapolation happens only when the caller allows it in
/// `ExtrapolationPolicy`, and then the sample carries a warning flag. NaN or inf input and a
/// latitude outside [−90°, 90°] are errors always.

#include <array>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <string_view>

#include "core/result.hpp"
#include "geo/frames.hpp"

namespace magcal::field {

/// Why one evaluation failed. Small, so the per-sample path can return it.
enum class FieldStatus : std::uint8_t {
    OK,                     ///< the sample is valid (see FieldSample::warnings)
    NON_FINITE_INPUT,       ///< time, latitude, longitude or height is NaN or inf
    LATITUDE_OUT_OF_RANGE,  ///< latitude outside [−90°, 90°]
    TIME_BEFORE_MODEL,      ///< decimal year < the model's MinTime
    TIME_AFTER_MODEL,       ///< decimal year > the model's MaxTime
    HEIGHT_BELOW_MODEL,     ///< height < the model's MinHeight
    HEIGHT_ABOVE_MODEL,     ///< height > the model's MaxHeight
    NO_MODEL_FOR_TIME,      ///< (ModelSet) no model of the set is valid at this time
};

/// Name of a status, e.g. "HEIGHT_ABOVE_MODEL".
std::string_view toString(FieldStatus status) noexcept;

/// Warning bits in `FieldSample::warnings`.
enum FieldWarning : std::uint8_t {
    WARN_NONE = 0,
    WARN_TIME_EXTRAPOLATED = 1U << 0,    ///< time outside the model's range, allowed by policy
    WARN_HEIGHT_EXTRAPOLATED = 1U << 1,  ///< height outside the model's range, allowed by policy
};

/// What a caller allows beyond the model's validity. The default allows nothing.
struct ExtrapolationPolicy {
    bool allowTime{false};    ///< evaluate outside [MinTime, MaxTime] (sets WARN_TIME_EXTRAPOLATED)
    bool allowHeight{false};  ///< evaluate outside [MinHeight, MaxHeight] (WARN_HEIGHT_...)
};

/// One evaluation point.
struct FieldQuery {
    double t_year{0.0};          ///< [yr] decimal year (UTC), see time::decimalYear
    geo::GeodeticPoint point{};  ///< WGS84 latitude/longitude [deg], height above ellipsoid [m]
};

struct ModelInfo;

/// The result of one evaluation. Plain data, no allocation.
struct FieldSample {
    std::array<double, 3> field_ned_nT{};       ///< [nT] north, east, down
    std::array<double, 3> field_itrs_nT{};      ///< [nT] the same vector in ITRS (ECEF) axes
    double F_nT{0.0};                           ///< [nT] total intensity |B|
    double H_nT{0.0};                           ///< [nT] horizontal intensity
    double I_rad{0.0};                          ///< [rad] inclination, positive down
    double D_rad{0.0};                          ///< [rad] declination, positive east
    std::array<double, 3> sv_ned_nT_per_yr{};   ///< [nT/yr] secular variation, NED
    std::array<double, 3> sv_itrs_nT_per_yr{};  ///< [nT/yr] secular variation, ITRS axes
    double dF_nT_per_yr{0.0};                   ///< [nT/yr] rate of F
    double dH_nT_per_yr{0.0};                   ///< [nT/yr] rate of H
    double dI_rad_per_yr{0.0};                  ///< [rad/yr] rate of I
    double dD_rad_per_yr{0.0};                  ///< [rad/yr] rate of D
    double sigmaF_nT{0.0};                      ///< [nT] 1σ error of F_nT (reference_error.hpp)
    std::uint8_t warnings{WARN_NONE};           ///< FieldWarning bits
    const ModelInfo* model{nullptr};            ///< the model that produced the sample
};

/// The result of a magnitude-only evaluation (`magnitudeAt`, `magnitudeAtItrs`): what a
/// magnitude calibration needs and nothing else (no H, D, I, rates or frame rotations).
struct FieldMagnitude {
    double F_nT{0.0};  ///< [nT] total intensity |B|
    /// [nT] the field vector in ITRS axes: `magnitudeAtItrs` sets it (its sum yields it for
    /// free; equal to `at()`'s field_itrs_nT to rounding), `magnitudeAt` leaves it zero.
    std::array<double, 3> field_itrs_nT{};
    double sigmaF_nT{0.0};             ///< [nT] 1σ error of F_nT (reference_error.hpp)
    std::uint8_t warnings{WARN_NONE};  ///< FieldWarning bits
    const ModelInfo* model{nullptr};   ///< the model that produced the sample
};

/// What was loaded: names, file and validity from the `.wmm` metadata.
struct ModelInfo {
    std::string name;            ///< e.g. "wmm2025"
    std::string description;     ///< the metadata's Description
    std::string releaseDate;     ///< the metadata's ReleaseDate (may be empty)
    std::filesystem::path file;  ///< the `.wmm` file read
    double minTime_year{0.0};    ///< [yr] MinTime
    double maxTime_year{0.0};    ///< [yr] MaxTime
    double minHeight_m{0.0};     ///< [m] MinHeight
    double maxHeight_m{0.0};     ///< [m] MaxHeight
    int degree{0};               ///< largest spherical-harmonic degree
    double sigmaF_nT{0.0};       ///< [nT] 1σ error of F given to every sample
    /// True when `magnitudeAtItrs` evaluates with the one-pass sum (one_pass_sum.hpp): it
    /// loaded from the same files and agreed with GeographicLib's FieldGeocentric at the load
    /// self-check. False: `magnitudeAtItrs` uses FieldGeocentric itself.
    bool onePassSum{false};
};

/// One geomagnetic model. Move-only; `at()` is const and thread-safe.
class ReferenceField {
public:
    /// Loads `dir/name.wmm` and `dir/name.wmm.cof`. The only file I/O of this class.
    /// @param[in] dir the directory holding both files
    /// @param[in] name the model name, e.g. "wmm2025" (letters, digits, '_', '-', '.')
    /// @param[in] sigmaF_nT [nT] 1σ of F for every sample; negative means "the catalogue
    ///            default for this name" (reference_error.hpp)
    /// @return the model, or NOT_FOUND naming the missing file, CORRUPT naming the bad file (with
    ///         GeographicLib's reason), INVALID_ARGUMENT for a bad name or sigma
    static Result<ReferenceField> load(const std::filesystem::path& dir, std::string_view name,
                                       double sigmaF_nT = -1.0);

    ReferenceField(ReferenceField&&) noexcept;
    ReferenceField& operator=(ReferenceField&&) noexcept;
    ReferenceField(const ReferenceField&) = delete;
    ReferenceField& operator=(const ReferenceField&) = delete;
    ~ReferenceField();

    /// Evaluates the field at one point. noexcept, allocation-free.
    /// @param[in] q decimal year [yr] and WGS84 point [deg, deg, m]
    /// @param[out] out written completely when the status is OK, untouched otherwise
    /// @param[in] policy what may be extrapolated (default: nothing)
    /// @return OK or the first failed check; `describe()` gives the message
    FieldStatus at(const FieldQuery& q, FieldSample& out,
                   const ExtrapolationPolicy& policy = {}) const noexcept;

    /// |B| only, at a geodetic point: the same checks and the same GeographicLib evaluation as
    /// `at()`, so `F_nT` is bit-identical to `at()`'s (tested); it skips H, D, I, the secular
    /// variation outputs and the NED→ITRS rotations. noexcept, allocation-free.
    /// @param[in] q decimal year [yr] and WGS84 point [deg, deg, m]
    /// @param[out] out written completely when the status is OK, untouched otherwise
    /// @param[in] policy what may be extrapolated (default: nothing)
    FieldStatus magnitudeAt(const FieldQuery& q, FieldMagnitude& out,
                            const ExtrapolationPolicy& policy = {}) const noexcept;

    /// |B| only, at an ITRS (Earth-fixed) position, without the geodetic conversion: the model
    /// is evaluated in geocentric Cartesian axes and |B| does not depend on the axes. The sum is
    /// GeographicLib's, in one pass over the main + t·secular-variation coefficients
    /// (`OnePassSum`, one_pass_sum.hpp; `info().onePassSum`) instead of FieldGeocentric's two
    /// passes — the same field to rounding, about half the cost. F agrees with `at()` at
    /// `geo::itrsToGeodetic(pos)` to rounding (< 1e-8 nT, tested). The checks are `at()`'s: the
    /// height test uses the bounds r − a ≤ h ≤ r − b (WGS84 semi-axes, r = |pos|) and converts to
    /// geodetic only when they straddle a limit, so the status is the same as `at()`'s at that
    /// point.
    /// @param[in] t_year decimal year [yr]
    /// @param[in] pos_itrs_m ITRS position [m]; |pos| below geo::MIN_GEODETIC_RADIUS_M or a
    ///            non-finite component is NON_FINITE_INPUT
    /// @param[out] out written completely when the status is OK, untouched otherwise
    /// @param[in] policy what may be extrapolated (default: nothing)
    FieldStatus magnitudeAtItrs(double t_year, const Eigen::Vector3d& pos_itrs_m,
                                FieldMagnitude& out,
                                const ExtrapolationPolicy& policy = {}) const noexcept;

    /// The checks of `at()` alone (no evaluation). Sets WARN_* bits in `warnings` when allowed.
    FieldStatus check(const FieldQuery& q, const ExtrapolationPolicy& policy,
                      std::uint8_t& warnings) const noexcept;

    /// Names, file and validity. The reference stays valid while the model lives, also across
    /// moves (it points into the heap).
    [[nodiscard]] const ModelInfo& info() const noexcept;

private:
    struct Impl;
    explicit ReferenceField(std::unique_ptr<Impl> impl) noexcept;
    std::unique_ptr<Impl> m_impl;
};

/// The message for a failed check: names the value, the model and its valid range, e.g.
/// "height 900000 m (900 km) is above wmm2025's maximum 850000 m (valid -1000 .. 850000 m)".
/// `info` may be null (for NO_MODEL_FOR_TIME without a model). Allocates: call it off the loop.
Error describe(FieldStatus status, const FieldQuery& q, const ModelInfo* info);

/// True if a model name is safe to use as a file-name stem: 1..64 characters of [A-Za-z0-9_.-],
/// not starting with '.'.
bool isValidModelName(std::string_view name) noexcept;

}  // namespace magcal::field
