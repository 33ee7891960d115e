#pragma once
/// @file transformer.hpp
/// @brief Celestial → terrestrial transforms: the exact IAU 2006/2000A path through ERFA
/// (`eraC2t06a`, 30–55 µs) and `FrameTransformer`, the cached per-sample path (~60–85 ns;
/// figures in lib/geo/README.md).
///
/// **Model.** r_ITRS = W(xp, yp, s') · R3(ERA(UT1)) · C(X, Y, s)(TT) · r_GCRS, the CIO-based IAU
/// 2006/2000A transformation (IERS Conventions 2010, ch. 5). C is the bias-precession-nutation
/// matrix (GCRS → CIRS, ERFA `eraC2i06a`), ERA the Earth rotation angle (`eraEra00`) and W the
/// polar-motion matrix (`eraPom00` with s' from `eraSp00`). The celestial pole offsets dX, dY
/// are not applied (≤ 0.3 mas, ≈ 1 cm at LEO).
///
/// **Cache.** `FrameTransformer` evaluates C and W at a cache epoch and keeps them for
/// `FrameConfig::refreshInterval_s` of *sample* time (default 60 s; a jump backwards or forwards
/// by more than the interval also refreshes). ERA is evaluated for every sample. C moves by
/// < 1e-9 rad per minute, so at LEO radius the cached path stays within a few millimetres of the
/// exact one (tested to < 1 m over a full day, and the measured figure is in README.md).
/// A refresh does not call the full series each time: the CIP coordinates X, Y, s are evaluated
/// exactly at anchors `FrameConfig::anchorInterval_s` apart (default 1 h) and interpolated
/// linearly in between, which keeps the amortised cost low even at 1 Hz sampling.
///
/// **TEME** → ITRS: r_ITRS = W(xp, yp, 0) · R3(GMST82(UT1)) · r_TEME (Vallado et al. 2006,
/// AIAA 2006-6753, "teme2ecef"), no cache needed.
///
/// **Velocity**, where asked for: v_ITRS = W · (R3·C·v − ω⊕ × r_TIRS) with the nominal Earth
/// rate ω⊕ = 7.292115146706979e-5 rad/s (the rates of C and W are neglected: < 1e-9 m/s).
///
/// **Time.** TT from UTC through ERFA's leap-second table (lib/core/time.hpp); UT1 = UTC +
/// `FrameConfig::time.dut1_s`. After the leap table's end, a TIME_OUT_OF_RANGE fault unless
/// `FrameConfig::time.allowLeapTableExtrapolation` is set.

#include <cstdint>
#include <limits>

#include <Eigen/Core>
#include <tl/expected.hpp>

#include "core/result.hpp"
#include "geo/frames.hpp"

namespace magcal::geo {

/// Nominal Earth rotation rate [rad/s] (ERA rate in SI seconds; IERS 2010 value).
inline constexpr double EARTH_ROTATION_RATE_RAD_S = 7.292115146706979e-5;

// --- exact (uncached) path -------------------------------------------------------------------

/// The GCRS → ITRS rotation at `t_unix_s`, uncached: ERFA `eraC2t06a` (30–55 µs).
/// `pos_itrs = m * pos_gcrs`. noexcept, allocation-free.
/// @return the matrix, or NON_FINITE_TIME / TIME_OUT_OF_RANGE
tl::expected<Eigen::Matrix3d, FrameFault> gcrsToItrsMatrixExact(
    double t_unix_s, const FrameConfig& cfg = {}) noexcept;

/// The TEME → ITRS rotation at `t_unix_s` (GMST82 of UT1, then polar motion).
tl::expected<Eigen::Matrix3d, FrameFault> temeToItrsMatrix(double t_unix_s,
                                                           const FrameConfig& cfg = {}) noexcept;

/// One position from `frame` to ITRS without a cache (`eraC2t06a` per call for GCRS/EME2000).
/// For GEODETIC, `pos` is (lat_deg, lon_deg, alt_m). Use it for single points (the CLI) and as
/// the reference the cached path is tested against.
/// @return pos_itrs_m, or a fault (see FrameFault); `explain()` gives the message.
tl::expected<Eigen::Vector3d, FrameFault> toItrsExact(PositionFrame frame, double t_unix_s,
                                                      const Eigen::Vector3d& pos,
                                                      const FrameConfig& cfg = {}) noexcept;

/// Position and velocity from a Cartesian `frame` to ITRS, uncached. GEODETIC input has no
/// velocity: NO_VELOCITY_IN_FRAME.
tl::expected<PosVel, FrameFault> toItrsExact(PositionFrame frame, double t_unix_s, const PosVel& pv,
                                             const FrameConfig& cfg = {}) noexcept;

// --- cached (per-sample) path ----------------------------------------------------------------

/// The per-sample transformer: the single entry point the telemetry reader, simulator and
/// daemon call. Holds the cached matrices, so it is cheap to copy but *not* thread-safe: use one
/// per thread (or per stream). Every member is `noexcept` and allocation-free; a refresh inside
/// a call costs < 1 µs (interpolated CIP), plus one `eraXys06a` (~30 µs) per anchor interval.
class FrameTransformer {
public:
    /// A transformer with the default configuration (valid by construction).
    FrameTransformer() noexcept;

    /// A transformer with `cfg`, after `validate(cfg)`.
    /// @return the transformer, or INVALID_ARGUMENT naming the bad field
    static Result<FrameTransformer> create(const FrameConfig& cfg);

    /// Position from `frame` to ITRS at `t_unix_s`. For GEODETIC, `pos` is (lat_deg, lon_deg,
    /// alt_m); for ITRS it is checked and returned unchanged.
    /// @return pos_itrs_m [m], or a fault (NON_FINITE_*, TIME_OUT_OF_RANGE, LATITUDE_OUT_OF_RANGE)
    tl::expected<Eigen::Vector3d, FrameFault> toItrs(PositionFrame frame, double t_unix_s,
                                                     const Eigen::Vector3d& pos) noexcept;

    /// Position and velocity from a Cartesian `frame` to ITRS (GEODETIC: NO_VELOCITY_IN_FRAME).
    tl::expected<PosVel, FrameFault> toItrs(PositionFrame frame, double t_unix_s,
                                            const PosVel& pv) noexcept;

    /// Position from `frame` straight to a WGS84 geodetic point (what the field model takes).
    /// GEODETIC input is validated and returned with its longitude wrapped to (−180, 180].
    /// @return the point, or a fault (also AT_EARTH_CENTRE for |r| < MIN_GEODETIC_RADIUS_M)
    tl::expected<GeodeticPoint, FrameFault> toGeodetic(PositionFrame frame, double t_unix_s,
                                                       const Eigen::Vector3d& pos) noexcept;

    /// The inverse: an ITRS position into `frame` (GEODETIC gives (lat_deg, lon_deg, alt_m)).
    tl::expected<Eigen::Vector3d, FrameFault> fromItrs(PositionFrame frame, double t_unix_s,
                                                       const Eigen::Vector3d& pos_itrs_m) noexcept;

    /// The cached GCRS → ITRS rotation at `t_unix_s` (`pos_itrs = m * pos_gcrs`).
    tl::expected<Eigen::Matrix3d, FrameFault> gcrsToItrsMatrix(double t_unix_s) noexcept;

    /// Recomputes the cached matrices at `t_unix_s` now, e.g. before a real-time section so
    /// that the first sample does not pay for it.
    tl::expected<void, FrameFault> refresh(double t_unix_s) noexcept;

    /// The configuration in use.
    [[nodiscard]] const FrameConfig& config() const noexcept { return m_cfg; }

    /// How many times the cache was (re)computed: for tests and benchmarks.
    [[nodiscard]] std::uint64_t refreshCount() const noexcept { return m_refreshCount; }

    /// Unix time at which the cached matrices were evaluated; NaN before the first refresh.
    [[nodiscard]] double cacheEpoch_unix_s() const noexcept { return m_cacheEpoch_unix_s; }

    /// How many exact IAU 2006/2000A series evaluations (`eraXys06a` anchors, or `eraC2i06a`
    /// when anchoring is off) were made: for tests and benchmarks.
    [[nodiscard]] std::uint64_t seriesEvaluationCount() const noexcept {
        return m_seriesEvaluations;
    }

private:
    explicit FrameTransformer(const FrameConfig& cfg) noexcept;
    tl::expected<void, FrameFault> ensureFresh(double t_unix_s) noexcept;
    /// CIP coordinates X, Y and the CIO locator s (radians).
    struct Cip {
        double x{0.0};
        double y{0.0};
        double s{0.0};
    };
    /// Exact X, Y, s (eraXys06a) at a UTC instant, given TT − UTC there.
    Cip cipAt(double t_unix_s, double ttMinusUtc_s) noexcept;
    /// Makes the anchors bracket `t_unix_s` and returns the interpolated X, Y, s.
    Cip interpolatedCip(double t_unix_s, double ttMinusUtc_s) noexcept;

    FrameConfig m_cfg{};
    Eigen::Matrix3d m_c2i{Eigen::Matrix3d::Identity()};      ///< GCRS → CIRS at the cache epoch
    Eigen::Matrix3d m_eme2i{Eigen::Matrix3d::Identity()};    ///< EME2000 → CIRS (C · biasᵀ)
    Eigen::Matrix3d m_pom{Eigen::Matrix3d::Identity()};      ///< TIRS → ITRS (xp, yp, s')
    Eigen::Matrix3d m_pomTeme{Eigen::Matrix3d::Identity()};  ///< PEF → ITRS (xp, yp, s' = 0)
    Eigen::Matrix3d m_biasT{Eigen::Matrix3d::Identity()};    ///< EME2000 → GCRS (frame biasᵀ)
    double m_cacheEpoch_unix_s{std::numeric_limits<double>::quiet_NaN()};
    std::uint64_t m_refreshCount{0};
    double m_leapEnd_unix_s;  ///< time::leapTableEnd_unix_s(), looked up once
    Cip m_anchorA{};          ///< CIP at m_anchorA_unix_s
    Cip m_anchorB{};          ///< CIP at m_anchorA_unix_s + anchorInterval_s
    double m_anchorA_unix_s{std::numeric_limits<double>::quiet_NaN()};
    std::uint64_t m_seriesEvaluations{0};
};

}  // namespace magcal::geo
