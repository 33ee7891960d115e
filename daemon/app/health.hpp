// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file health.hpp
/// @brief systemd readiness and watchdog (platform-notes §5): a thin sd_notify(3) wrapper and the
/// policy that decides when to pet the watchdog.
///
/// Protocol used by magcald:
/// - `READY=1` (with a first `STATUS=`) once the sensor probe, BIST and DDS set-up succeeded;
/// - `STATUS=<one human line>` whenever the summary changes (throttled by the caller);
/// - `WATCHDOG=1` only from the sample path, while samples arrive (`WatchdogPolicy`), so a stuck
///   sensor or bus ends in a restart by systemd;
/// - `STOPPING=1` at the start of shutdown.
/// Without `NOTIFY_SOCKET` (not under systemd) every call is a successful no-op.

#include <cstdint>
#include <string>
#include <string_view>

#include "core/result.hpp"

namespace magcal::daemon {

/// Sends sd_notify messages. Reads the environment once, at construction.
class Notifier {
public:
    /// Reads NOTIFY_SOCKET and WATCHDOG_USEC (via sd_watchdog_enabled; the environment is left
    /// untouched, so children do not inherit a stale watchdog only if the caller unsets it).
    Notifier();

    /// True when NOTIFY_SOCKET was set (running under systemd with Type=notify).
    bool enabled() const noexcept { return m_enabled; }
    /// [µs] the watchdog timeout systemd expects (WatchdogSec=), 0 when the watchdog is off.
    std::uint64_t watchdogUsec() const noexcept { return m_watchdogUsec; }

    /// `READY=1` plus `STATUS=`.
    Result<void> ready(std::string_view status);
    /// `STATUS=`. Newlines are replaced by spaces; at most 200 bytes are sent.
    Result<void> status(std::string_view status);
    /// `WATCHDOG=1`. Does not allocate.
    Result<void> watchdog() noexcept;
    /// `RELOADING=1` (SIGHUP handling starts); follow with ready() when done.
    Result<void> reloading();
    /// `STOPPING=1` plus `STATUS=`.
    Result<void> stopping(std::string_view status);
    /// `ERRNO=` plus `STATUS=`: why start-up failed (before exiting non-zero).
    Result<void> failure(int errnoValue, std::string_view status);

    /// Messages sent successfully (0 when not enabled).
    std::uint64_t sent() const noexcept { return m_sent; }

    /// The STATUS= text as it will be sent (sanitised, bounded).
    static std::string sanitise(std::string_view status);

private:
    Result<void> send(const char* message) noexcept;

    bool m_enabled{false};
    std::uint64_t m_watchdogUsec{0};
    std::uint64_t m_sent{0};
};

/// Decides when the sample path pets the watchdog: at most every `petInterval_s`
/// (WATCHDOG_USEC/2), and only when a sample has just arrived. Pure: time is passed in.
class WatchdogPolicy {
public:
    /// @param[in] watchdogUsec [µs] from Notifier::watchdogUsec(); 0 disables petting
    /// @param[in] maxSampleGap_s [s] samples further apart than this mean "not flowing" (for
    ///            flowing()/STATUS); it does not change when onSample() pets
    WatchdogPolicy(std::uint64_t watchdogUsec, double maxSampleGap_s) noexcept;

    /// A sample arrived at monotonic time `now_s`. Returns true when the caller should send
    /// WATCHDOG=1 now. Allocation-free, O(1).
    bool onSample(double now_s) noexcept;
    /// True when the last sample is at most maxSampleGap_s old.
    bool flowing(double now_s) const noexcept;
    /// [s] the pet interval (0 when disabled).
    double petInterval_s() const noexcept { return m_petInterval_s; }
    /// [s] time of the last pet, NaN before the first.
    double lastPet_s() const noexcept { return m_lastPet_s; }
    std::uint64_t pets() const noexcept { return m_pets; }

private:
    double m_petInterval_s;
    double m_maxSampleGap_s;
    double m_lastPet_s;
    double m_lastSample_s;
    std::uint64_t m_pets{0};
};

}  // namespace magcal::daemon
