// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file clock_map.hpp
/// @brief DRDY edge times (CLOCK_MONOTONIC, from the GPIO event) to UTC (CLOCK_REALTIME, POSIX
/// time). drivers/README.md "Sample time and UTC": sample (MONOTONIC, REALTIME, MONOTONIC)
/// triples, keep the one whose two monotonic reads bracket the realtime read most tightly
/// (realtime paired with their midpoint), then t_utc = real_ref + (t_mono − mono_ref).
/// Refreshed every few seconds: a CLOCK_REALTIME step (settimeofday, chrony makestep) is then
/// followed within one refresh interval, and so is any rate difference between the two clocks
/// (NTP slews both at the same rate, so a slew costs nothing in between).
/// The arithmetic (tightestPair, MonotonicToUtc::update/toUtc_ns) is pure and tested with made-up
/// numbers; readClocks()/refresh() read the real clocks. No allocation anywhere.

#include <cstdint>
#include <span>

namespace magcal::daemon {

/// One try: MONOTONIC, then REALTIME, then MONOTONIC [ns].
struct ClockSample {
    std::int64_t mono0_ns{0};
    std::int64_t real_ns{0};
    std::int64_t mono1_ns{0};
};

/// A (monotonic, realtime) pair and how tightly it was bracketed.
struct ClockPair {
    std::int64_t mono_ns{0};      ///< [ns] midpoint of the two monotonic reads
    std::int64_t real_ns{0};      ///< [ns] CLOCK_REALTIME (Unix time)
    std::int64_t bracket_ns{-1};  ///< [ns] mono1 − mono0; −1: invalid (no sample)
};

/// The try with the smallest non-negative bracket (first of equals); invalid if none.
ClockPair tightestPair(std::span<const ClockSample> tries) noexcept;

/// Read MONOTONIC, REALTIME, MONOTONIC once.
ClockSample readClocks() noexcept;

/// [s] CLOCK_MONOTONIC now: the daemon's schedule (pacing, control slots, retries).
double monotonic_s() noexcept;
/// [s] CLOCK_REALTIME now (UTC, POSIX time): stamps of what the daemon publishes or stores.
double wallclock_s() noexcept;

class MonotonicToUtc {
public:
    /// @param[in] refreshInterval_ns [ns] how often refreshDue() asks for a new pair
    explicit MonotonicToUtc(std::int64_t refreshInterval_ns = 5'000'000'000) noexcept
        : m_interval_ns(refreshInterval_ns) {}

    /// Take a new reference pair (ignored when invalid). Pure.
    void update(const ClockPair& p) noexcept;
    /// Read `tries` (1..8) triples now and update with the tightest. Returns its bracket [ns].
    std::int64_t refresh(int tries = 3) noexcept;
    /// True before the first pair and once refreshInterval has passed since the last one.
    bool refreshDue(std::int64_t mono_now_ns) const noexcept {
        return !valid() || mono_now_ns - m_pair.mono_ns >= m_interval_ns;
    }
    /// [ns, Unix time] real_ref + (mono_ns − mono_ref). Before any pair: mono_ns itself.
    std::int64_t toUtc_ns(std::int64_t mono_ns) const noexcept {
        return m_pair.real_ns + (mono_ns - m_pair.mono_ns);
    }
    bool valid() const noexcept { return m_pair.bracket_ns >= 0; }
    const ClockPair& pair() const noexcept { return m_pair; }
    std::uint64_t updates() const noexcept { return m_updates; }
    /// [ns] how much the offset (real − mono) moved at the last update: a REALTIME step, or
    /// the drift since the previous pair. 0 before the second pair.
    std::int64_t lastOffsetChange_ns() const noexcept { return m_lastChange_ns; }

private:
    std::int64_t m_interval_ns;
    ClockPair m_pair{};
    std::uint64_t m_updates{0};
    std::int64_t m_lastChange_ns{0};
};

}  // namespace magcal::daemon
