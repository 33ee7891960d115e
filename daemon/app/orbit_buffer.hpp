// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file orbit_buffer.hpp
/// @brief The `adcs/orbit` input: a fixed-capacity ring of orbit states, queried at the sample
/// time; and a latest-value holder with staleness for `adcs/housekeeping`.
///
/// Query rules (`OrbitBuffer::at`):
/// - between two stored states no more than `maxGap_s` apart: cubic Hermite interpolation using
///   both positions and velocities (error ~ Δt⁴·μ²/(384 r⁵): about 0.3 mm at Δt = 10 s in LEO);
/// - after the newest state by at most `stalenessLimit_s`: third-order Taylor extrapolation with
///   two-body gravity (plus the Coriolis and centrifugal terms in ITRS); about 1 cm at 10 s in
///   LEO, where J2 (not modelled) adds about 0.6 m (0.01 nT of field gradient);
/// - later than that: `STALE` ("position stale"); empty buffer: `MISSING`; before the oldest
///   state (by more than the staleness limit) or across a gap: `NOT_COVERED`/`GAP`.
/// Push rules: non-finite values are rejected; a state older than the newest is rejected as
/// `TIME_BACKWARDS`, but `BACKWARDS_RESET_AFTER` consecutive ones mean the source restarted (or
/// its clock was corrected), so the buffer is cleared and restarts from that state; an equal time
/// replaces the newest state; a change of frame clears the buffer (states in different frames
/// cannot be interpolated).
///
/// Real time: no allocation after construction; push and at are O(log capacity), noexcept.
/// Not thread-safe: the DDS listener must hand states to the sample thread (e.g. a SPSC queue).

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string_view>
#include <vector>

namespace magcal::daemon {

/// Frame of an orbit state (mirrors idl OrbitFrame).
enum class OrbitFrame : std::uint8_t { GCRS, ITRS, TEME };

/// One state vector.
struct OrbitState {
    double t_unix_s{0.0};  ///< [s] UTC seconds since 1970
    OrbitFrame frame{OrbitFrame::GCRS};
    std::array<double, 3> pos_m{};    ///< [m] in `frame`
    std::array<double, 3> vel_m_s{};  ///< [m/s] in `frame`
};

/// Outcome of a push.
enum class PushStatus : std::uint8_t {
    ACCEPTED,        ///< appended
    REPLACED,        ///< same time as the newest: replaced it
    FRAME_CHANGED,   ///< accepted after clearing the buffer (new frame)
    RESET,           ///< accepted after clearing the buffer (time went backwards repeatedly)
    NON_FINITE,      ///< rejected: NaN or infinite time, position or velocity
    TIME_BACKWARDS,  ///< rejected: older than the newest state
};

/// Outcome of a query; the first two carry a valid state.
enum class OrbitStatus : std::uint8_t {
    INTERPOLATED,  ///< between two states
    EXTRAPOLATED,  ///< shortly after the newest (or before the oldest) state
    MISSING,       ///< no state at all ("position missing")
    STALE,         ///< newest state older than the staleness limit ("position stale")
    GAP,           ///< the bracketing states are further apart than maxGap_s
    NOT_COVERED,   ///< before the oldest state kept
    BAD_TIME,      ///< the query time is not finite
};

std::string_view toString(PushStatus s) noexcept;
std::string_view toString(OrbitStatus s) noexcept;
/// True for INTERPOLATED and EXTRAPOLATED.
constexpr bool usable(OrbitStatus s) noexcept {
    return s == OrbitStatus::INTERPOLATED || s == OrbitStatus::EXTRAPOLATED;
}

/// Counters for magcal/status.
struct OrbitCounters {
    std::uint64_t accepted{0};
    std::uint64_t rejectedNonFinite{0};
    std::uint64_t rejectedBackwards{0};
    std::uint64_t resets{0};
    std::uint64_t frameChanges{0};
};

/// Fixed-capacity ring of orbit states.
class OrbitBuffer {
public:
    /// Consecutive backwards states that reset the buffer.
    static constexpr std::uint32_t BACKWARDS_RESET_AFTER = 3;

    /// Allocates the ring (the only allocation).
    /// @param[in] capacity states kept (>= 2)
    /// @param[in] stalenessLimit_s [s] longest extrapolation beyond the newest state
    /// @param[in] maxGap_s [s] widest interval interpolated across
    OrbitBuffer(std::size_t capacity, double stalenessLimit_s, double maxGap_s);

    /// Add a state (see the push rules above).
    PushStatus push(const OrbitState& state) noexcept;

    /// State at `t_unix_s`; `out` is written only when usable(result).
    OrbitStatus at(double t_unix_s, OrbitState& out) const noexcept;

    void clear() noexcept;
    std::size_t size() const noexcept { return m_size; }
    std::size_t capacity() const noexcept { return m_ring.size(); }
    /// The newest state (size() > 0).
    const OrbitState& newest() const noexcept { return get(m_size - 1); }
    /// The oldest state (size() > 0).
    const OrbitState& oldest() const noexcept { return get(0); }
    const OrbitCounters& counters() const noexcept { return m_counters; }

    /// Change the limits (SIGHUP reload); no allocation.
    void setLimits(double stalenessLimit_s, double maxGap_s) noexcept;

private:
    const OrbitState& get(std::size_t logical) const noexcept {
        return m_ring[(m_head + logical) % m_ring.size()];
    }
    void append(const OrbitState& s) noexcept;

    std::vector<OrbitState> m_ring;
    std::size_t m_head{0};
    std::size_t m_size{0};
    double m_stalenessLimit_s;
    double m_maxGap_s;
    std::uint32_t m_backwardsRun{0};
    OrbitCounters m_counters;
};

/// Cubic Hermite interpolation between two states of the same frame at time t (a.t <= t <= b.t,
/// a.t < b.t). Exposed for tests and benchmarks.
OrbitState hermite(const OrbitState& a, const OrbitState& b, double t_unix_s) noexcept;

/// Third-order two-body extrapolation of `s` to time t (either direction).
OrbitState extrapolate(const OrbitState& s, double t_unix_s) noexcept;

/// Housekeeping as the estimators need it (mirrors the useful part of idl Housekeeping).
struct HousekeepingSample {
    double t_unix_s{0.0};          ///< [s] UTC
    double payloadCurrent_A{0.0};  ///< [A]
    bool payloadOn{false};
    double arrayCurrent_A{0.0};               ///< [A]
    std::array<double, 3> mtqDipole_B_Am2{};  ///< [A·m²] commanded magnetorquer dipole, body
    double sensorTemperature_C{0.0};          ///< [°C]
    double boardTemperature_C{0.0};           ///< [°C]
    bool eclipse{false};
    std::array<double, 4> aux{};  ///< mission-defined regressors
    std::uint32_t validMask{0};   ///< bit i: channel i+1 valid (idl HkChannel)
};

/// Outcome of a latest-value query.
enum class LatestStatus : std::uint8_t { FRESH, MISSING, STALE };
std::string_view toString(LatestStatus s) noexcept;

/// The most recent value of an input with a staleness limit. Allocation-free.
template <typename T>
class LatestValue {
public:
    /// @param[in] stalenessLimit_s [s] a value older than this at query time is STALE
    explicit LatestValue(double stalenessLimit_s) noexcept : m_limit_s(stalenessLimit_s) {}

    /// Store a value stamped at `t_s`. Rejects (returns false) a non-finite time or one older
    /// than the held value: inputs arrive in order, and an old one must not replace a new one.
    bool update(const T& value, double t_s) noexcept {
        if (!std::isfinite(t_s) || (m_has && t_s < m_t_s)) {
            ++m_rejected;
            return false;
        }
        m_value = value;
        m_t_s = t_s;
        m_has = true;
        return true;
    }
    /// The held value and whether it is fresh at `now_s`. `out` is written when not MISSING.
    LatestStatus get(double now_s, T& out) const noexcept {
        if (!m_has) {
            return LatestStatus::MISSING;
        }
        out = m_value;
        return now_s - m_t_s > m_limit_s ? LatestStatus::STALE : LatestStatus::FRESH;
    }
    void setLimit(double stalenessLimit_s) noexcept { m_limit_s = stalenessLimit_s; }
    std::uint64_t rejected() const noexcept { return m_rejected; }
    bool has() const noexcept { return m_has; }

private:
    T m_value{};
    double m_t_s{0.0};
    double m_limit_s;
    bool m_has{false};
    std::uint64_t m_rejected{0};
};

/// Regressor channels (idl HkChannel 1..10: payload current, array current, magnetorquer x/y/z,
/// sensor temperature, aux 0..3).
inline constexpr std::uint32_t HK_CHANNEL_COUNT = 10;
/// Value of a channel (idl HkChannel numbering); NaN for an unknown channel.
double channelValue(const HousekeepingSample& hk, std::uint32_t channel) noexcept;
/// Whether the sample marks the channel valid (validMask bit channel-1).
bool channelValid(const HousekeepingSample& hk, std::uint32_t channel) noexcept;
/// Time finite and every channel marked valid finite (invalid channels may hold NaN).
bool isFinite(const HousekeepingSample& hk) noexcept;

/// Config names of the regressor channels (`calibration.hk_channels`), index = channel − 1.
inline constexpr std::string_view HK_CHANNEL_NAMES[HK_CHANNEL_COUNT] = {
    "payload_current_A",    "array_current_A", "mtq_x_Am2", "mtq_y_Am2", "mtq_z_Am2",
    "sensor_temperature_C", "aux_0",           "aux_1",     "aux_2",     "aux_3"};
/// The channels the simulator drives (idl HkChannel numbering = HK_CHANNEL_NAMES index + 1).
inline constexpr std::uint32_t HK_PAYLOAD_CURRENT_A = 1;
inline constexpr std::uint32_t HK_ARRAY_CURRENT_A = 2;
inline constexpr std::uint32_t HK_SENSOR_TEMPERATURE_C = 6;
static_assert(HK_CHANNEL_NAMES[HK_PAYLOAD_CURRENT_A - 1] == "payload_current_A");
static_assert(HK_CHANNEL_NAMES[HK_ARRAY_CURRENT_A - 1] == "array_current_A");
static_assert(HK_CHANNEL_NAMES[HK_SENSOR_TEMPERATURE_C - 1] == "sensor_temperature_C");
/// Channel (idl HkChannel numbering) of a config name; 0 when unknown.
std::uint32_t hkChannelFromName(std::string_view name) noexcept;
/// Config name of a channel; "none" when out of range.
std::string_view hkChannelName(std::uint32_t channel) noexcept;

/// Most regressor terms of a +hk model: idl HK_MAX_TERMS (a set with more terms could not be
/// published on magcal/params).
inline constexpr std::size_t HK_MAX_REGRESSORS = 4;

/// The channels a +hk model regresses on, in the order of its hk terms (Observation::hk).
struct HkChannelList {
    std::array<std::uint32_t, HK_MAX_REGRESSORS> channel{};  ///< idl HkChannel numbering
    std::uint8_t count{0};
};

/// The regressor values of one sample (HousekeepingHolder::regressors).
struct HkRegressors {
    std::array<double, HK_MAX_REGRESSORS> value{};  ///< in each channel's unit
    std::uint8_t count{0};
    /// From a housekeeping sample within the staleness limit with every listed channel valid.
    bool fresh{false};
};

/// Housekeeping holder: LatestValue that also rejects non-finite channels.
class HousekeepingHolder {
public:
    explicit HousekeepingHolder(double stalenessLimit_s) noexcept : m_latest(stalenessLimit_s) {}
    /// False (and counted) when non-finite or older than the held sample.
    bool update(const HousekeepingSample& hk) noexcept {
        if (!isFinite(hk)) {
            ++m_nonFinite;
            return false;
        }
        return m_latest.update(hk, hk.t_unix_s);
    }
    LatestStatus get(double now_unix_s, HousekeepingSample& out) const noexcept {
        return m_latest.get(now_unix_s, out);
    }
    /// The listed channels' values at `now_unix_s`. Fresh sample with every channel valid:
    /// those values, fresh. Stale sample, or a listed channel not marked valid: the held values
    /// (a zero-order hold; an invalid channel holds 0), not fresh. No sample yet: zeros, not
    /// fresh. Real-time safe (no allocation).
    HkRegressors regressors(double now_unix_s, const HkChannelList& channels) const noexcept;
    void setLimit(double stalenessLimit_s) noexcept { m_latest.setLimit(stalenessLimit_s); }
    std::uint64_t rejectedNonFinite() const noexcept { return m_nonFinite; }
    std::uint64_t rejectedOutOfOrder() const noexcept { return m_latest.rejected(); }

private:
    LatestValue<HousekeepingSample> m_latest;
    std::uint64_t m_nonFinite{0};
};

}  // namespace magcal::daemon
