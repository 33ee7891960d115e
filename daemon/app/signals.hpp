// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file signals.hpp
/// @brief SIGTERM/SIGINT (graceful stop) and SIGHUP (reload) through a signalfd, so signals are
/// ordinary events in the control loop's poll set rather than asynchronous handlers.
///
/// Create the SignalSet FIRST, before any thread starts (Cyclone DDS, iceoryx, the sample loop):
/// the blocked mask is inherited by threads created afterwards, so no thread gets the signal
/// asynchronously and the signalfd sees every one. Process-directed signals (kill, systemd) are
/// then read here.

#include <csignal>
#include <cstdint>

#include "core/result.hpp"

namespace magcal::daemon {

/// What the signals read so far ask for.
struct SignalEvents {
    bool stop{false};        ///< SIGTERM or SIGINT seen
    bool reload{false};      ///< SIGHUP seen
    int lastSignal{0};       ///< number of the last signal read
    std::uint32_t count{0};  ///< signals read by this call
};

/// Owns the signalfd and the blocked mask. Move-only.
class SignalSet {
public:
    /// Block SIGTERM, SIGINT and SIGHUP in the calling thread and open a non-blocking signalfd.
    static Result<SignalSet> create();

    SignalSet(SignalSet&& other) noexcept;
    SignalSet& operator=(SignalSet&&) = delete;
    SignalSet(const SignalSet&) = delete;
    SignalSet& operator=(const SignalSet&) = delete;
    /// Drains pending signals, closes the fd and restores the previous mask.
    ~SignalSet();

    /// File descriptor for poll/epoll (readable when a signal is pending).
    int fd() const noexcept { return m_fd; }

    /// Read every pending signal without blocking. Allocation-free.
    SignalEvents poll() noexcept;
    /// Wait up to `timeoutMs` (-1: forever) for a signal, then read them all.
    SignalEvents wait(int timeoutMs) noexcept;
    /// Wait up to `timeout_s` (ppoll, nanosecond resolution, so pacing does not round to
    /// whole milliseconds) for a signal, then read them all. timeout_s <= 0 only polls.
    SignalEvents waitFor(double timeout_s) noexcept;

    /// Sticky: a stop was requested at some point.
    bool stopRequested() const noexcept { return m_stop; }

private:
    SignalSet(int fd, const sigset_t& previous) noexcept;

    int m_fd{-1};
    sigset_t m_previous{};
    bool m_stop{false};
};

}  // namespace magcal::daemon
