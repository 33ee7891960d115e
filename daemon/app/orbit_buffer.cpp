// SPDX-License-Identifier: Apache-2.0
#include "app/orbit_buffer.hpp"

#include <algorithm>
#include <cmath>

namespace magcal::daemon {
namespace {

constexpr double MU_EARTH_M3_S2 = 3.986004418e14;  // WGS84 GM
constexpr double OMEGA_EARTH_RAD_S = 7.292115e-5;  // WGS84 rotation rate
constexpr double MIN_RADIUS_M = 1.0e5;             // below this, no gravity term (bad input)

bool finite3(const std::array<double, 3>& v) noexcept {
    return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]);
}

}  // namespace

std::string_view toString(PushStatus s) noexcept {
    switch (s) {
        case PushStatus::ACCEPTED:
            return "accepted";
        case PushStatus::REPLACED:
            return "replaced";
        case PushStatus::FRAME_CHANGED:
            return "frame changed";
        case PushStatus::RESET:
            return "reset (time went backwards)";
        case PushStatus::NON_FINITE:
            return "non-finite";
        case PushStatus::TIME_BACKWARDS:
            return "time went backwards";
    }
    return "?";
}

std::string_view toString(OrbitStatus s) noexcept {
    switch (s) {
        case OrbitStatus::INTERPOLATED:
            return "interpolated";
        case OrbitStatus::EXTRAPOLATED:
            return "extrapolated";
        case OrbitStatus::MISSING:
            return "position missing";
        case OrbitStatus::STALE:
            return "position stale";
        case OrbitStatus::GAP:
            return "orbit gap";
        case OrbitStatus::NOT_COVERED:
            return "before the orbit buffer";
        case OrbitStatus::BAD_TIME:
            return "non-finite sample time";
    }
    return "?";
}

std::string_view toString(LatestStatus s) noexcept {
    switch (s) {
        case LatestStatus::FRESH:
            return "fresh";
        case LatestStatus::MISSING:
            return "missing";
        case LatestStatus::STALE:
            return "stale";
    }
    return "?";
}

OrbitState hermite(const OrbitState& a, const OrbitState& b, double t_unix_s) noexcept {
    const double h = b.t_unix_s - a.t_unix_s;
    const double tau = (t_unix_s - a.t_unix_s) / h;
    const double t2 = tau * tau;
    const double t3 = t2 * tau;
    const double h00 = 2 * t3 - 3 * t2 + 1;
    const double h10 = t3 - 2 * t2 + tau;
    const double h01 = -2 * t3 + 3 * t2;
    const double h11 = t3 - t2;
    const double d00 = 6 * t2 - 6 * tau;
    const double d10 = 3 * t2 - 4 * tau + 1;
    const double d01 = -6 * t2 + 6 * tau;
    const double d11 = 3 * t2 - 2 * tau;
    OrbitState out;
    out.t_unix_s = t_unix_s;
    out.frame = a.frame;
    for (std::size_t k = 0; k < 3; ++k) {
        out.pos_m[k] =
            h00 * a.pos_m[k] + h10 * h * a.vel_m_s[k] + h01 * b.pos_m[k] + h11 * h * b.vel_m_s[k];
        out.vel_m_s[k] =
            (d00 * a.pos_m[k] + d01 * b.pos_m[k]) / h + d10 * a.vel_m_s[k] + d11 * b.vel_m_s[k];
    }
    return out;
}

OrbitState extrapolate(const OrbitState& s, double t_unix_s) noexcept {
    // Third-order Taylor series: p + v dt + a dt²/2 + j dt³/6, with two-body gravity and, in
    // the rotating ITRS, the Coriolis and centrifugal terms (ω = (0, 0, Ω)).
    const double dt = t_unix_s - s.t_unix_s;
    const auto& r = s.pos_m;
    const auto& v = s.vel_m_s;
    std::array<double, 3> acc{};
    std::array<double, 3> jerk{};
    const double rn = std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
    if (rn > MIN_RADIUS_M) {
        const double k = -MU_EARTH_M3_S2 / (rn * rn * rn);
        const double rv = (r[0] * v[0] + r[1] * v[1] + r[2] * v[2]) / (rn * rn);
        for (std::size_t i = 0; i < 3; ++i) {
            acc[i] = k * r[i];
            jerk[i] = k * (v[i] - 3.0 * rv * r[i]);  // d/dt of -μ r / |r|³
        }
    }
    if (s.frame == OrbitFrame::ITRS) {
        const double w = OMEGA_EARTH_RAD_S;
        // a = g - 2 ω×v - ω×(ω×r);  ω×v = (-Ω v_y, Ω v_x, 0);  ω×(ω×r) = (-Ω² x, -Ω² y, 0)
        acc[0] += 2 * w * v[1] + w * w * r[0];
        acc[1] += -2 * w * v[0] + w * w * r[1];
        // j = dg/dt - 2 ω×a - ω×(ω×v)
        jerk[0] += 2 * w * acc[1] + w * w * v[0];
        jerk[1] += -2 * w * acc[0] + w * w * v[1];
    }
    OrbitState out = s;
    out.t_unix_s = t_unix_s;
    const double dt2 = dt * dt;
    for (std::size_t k = 0; k < 3; ++k) {
        out.pos_m[k] = r[k] + v[k] * dt + 0.5 * acc[k] * dt2 + jerk[k] * dt2 * dt / 6.0;
        out.vel_m_s[k] = v[k] + acc[k] * dt + 0.5 * jerk[k] * dt2;
    }
    return out;
}

OrbitBuffer::OrbitBuffer(std::size_t capacity, double stalenessLimit_s, double maxGap_s)
    : m_ring(std::max<std::size_t>(capacity, 2)),
      m_stalenessLimit_s(stalenessLimit_s),
      m_maxGap_s(maxGap_s) {}

void OrbitBuffer::setLimits(double stalenessLimit_s, double maxGap_s) noexcept {
    m_stalenessLimit_s = stalenessLimit_s;
    m_maxGap_s = maxGap_s;
}

void OrbitBuffer::clear() noexcept {
    m_head = 0;
    m_size = 0;
    m_backwardsRun = 0;
}

void OrbitBuffer::append(const OrbitState& s) noexcept {
    if (m_size == m_ring.size()) {
        m_ring[m_head] = s;  // overwrite the oldest
        m_head = (m_head + 1) % m_ring.size();
    } else {
        m_ring[(m_head + m_size) % m_ring.size()] = s;
        ++m_size;
    }
}

PushStatus OrbitBuffer::push(const OrbitState& state) noexcept {
    if (!std::isfinite(state.t_unix_s) || !finite3(state.pos_m) || !finite3(state.vel_m_s)) {
        ++m_counters.rejectedNonFinite;
        return PushStatus::NON_FINITE;
    }
    if (m_size > 0 && state.frame != newest().frame) {
        clear();
        append(state);
        ++m_counters.frameChanges;
        ++m_counters.accepted;
        return PushStatus::FRAME_CHANGED;
    }
    if (m_size > 0 && state.t_unix_s < newest().t_unix_s) {
        if (++m_backwardsRun < BACKWARDS_RESET_AFTER) {
            ++m_counters.rejectedBackwards;
            return PushStatus::TIME_BACKWARDS;
        }
        clear();
        append(state);
        ++m_counters.resets;
        ++m_counters.accepted;
        return PushStatus::RESET;
    }
    m_backwardsRun = 0;
    ++m_counters.accepted;
    if (m_size > 0 && state.t_unix_s == newest().t_unix_s) {
        m_ring[(m_head + m_size - 1) % m_ring.size()] = state;
        return PushStatus::REPLACED;
    }
    append(state);
    return PushStatus::ACCEPTED;
}

OrbitStatus OrbitBuffer::at(double t_unix_s, OrbitState& out) const noexcept {
    if (!std::isfinite(t_unix_s)) {
        return OrbitStatus::BAD_TIME;
    }
    if (m_size == 0) {
        return OrbitStatus::MISSING;
    }
    const OrbitState& last = newest();
    if (t_unix_s >= last.t_unix_s) {
        const double dt = t_unix_s - last.t_unix_s;
        if (dt > m_stalenessLimit_s) {
            return OrbitStatus::STALE;
        }
        out = dt == 0.0 ? last : extrapolate(last, t_unix_s);
        return dt == 0.0 ? OrbitStatus::INTERPOLATED : OrbitStatus::EXTRAPOLATED;
    }
    const OrbitState& first = oldest();
    if (t_unix_s < first.t_unix_s) {
        if (first.t_unix_s - t_unix_s > m_stalenessLimit_s) {
            return OrbitStatus::NOT_COVERED;
        }
        out = extrapolate(first, t_unix_s);
        return OrbitStatus::EXTRAPOLATED;
    }
    // Binary search: the first logical index whose time is > t (exists, since t < newest).
    std::size_t lo = 0;
    std::size_t hi = m_size - 1;
    while (lo < hi) {
        const std::size_t mid = lo + (hi - lo) / 2;
        if (get(mid).t_unix_s > t_unix_s) {
            hi = mid;
        } else {
            lo = mid + 1;
        }
    }
    const OrbitState& b = get(lo);
    const OrbitState& a = get(lo - 1);
    if (b.t_unix_s - a.t_unix_s > m_maxGap_s) {
        return OrbitStatus::GAP;
    }
    out = t_unix_s == a.t_unix_s ? a : hermite(a, b, t_unix_s);
    return OrbitStatus::INTERPOLATED;
}

double channelValue(const HousekeepingSample& hk, std::uint32_t channel) noexcept {
    switch (channel) {
        case 1:
            return hk.payloadCurrent_A;
        case 2:
            return hk.arrayCurrent_A;
        case 3:
        case 4:
        case 5:
            return hk.mtqDipole_B_Am2[channel - 3];
        case 6:
            return hk.sensorTemperature_C;
        case 7:
        case 8:
        case 9:
        case 10:
            return hk.aux[channel - 7];
        default:
            return std::nan("");
    }
}

bool channelValid(const HousekeepingSample& hk, std::uint32_t channel) noexcept {
    return channel >= 1 && channel <= HK_CHANNEL_COUNT && ((hk.validMask >> (channel - 1)) & 1U);
}

bool isFinite(const HousekeepingSample& hk) noexcept {
    if (!std::isfinite(hk.t_unix_s)) {
        return false;
    }
    for (std::uint32_t ch = 1; ch <= HK_CHANNEL_COUNT; ++ch) {
        if (channelValid(hk, ch) && !std::isfinite(channelValue(hk, ch))) {
            return false;
        }
    }
    return true;
}

std::uint32_t hkChannelFromName(std::string_view name) noexcept {
    for (std::uint32_t i = 0; i < HK_CHANNEL_COUNT; ++i) {
        if (HK_CHANNEL_NAMES[i] == name) {
            return i + 1;
        }
    }
    return 0;
}

std::string_view hkChannelName(std::uint32_t channel) noexcept {
    return channel >= 1 && channel <= HK_CHANNEL_COUNT ? HK_CHANNEL_NAMES[channel - 1] : "none";
}

HkRegressors HousekeepingHolder::regressors(double now_unix_s,
                                            const HkChannelList& channels) const noexcept {
    HkRegressors r;
    r.count = static_cast<std::uint8_t>(std::min<std::size_t>(channels.count, HK_MAX_REGRESSORS));
    HousekeepingSample hs;
    const LatestStatus st = m_latest.get(now_unix_s, hs);
    if (st == LatestStatus::MISSING) {
        return r;  // zeros, not fresh
    }
    bool allValid = true;
    for (std::size_t k = 0; k < r.count; ++k) {
        const std::uint32_t ch = channels.channel[k];
        const double v = channelValue(hs, ch);
        const bool ok = channelValid(hs, ch) && std::isfinite(v);
        r.value[k] = ok ? v : 0.0;
        allValid = allValid && ok;
    }
    r.fresh = st == LatestStatus::FRESH && allValid;
    return r;
}

}  // namespace magcal::daemon
