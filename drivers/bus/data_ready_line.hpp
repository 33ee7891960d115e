// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file data_ready_line.hpp
/// @brief The data-ready (DRDY) seam: a pollable fd plus "wait for a rising edge, with a timeout,
/// and give me its timestamp". Also the optional sensor power gate.

#include <chrono>
#include <cstdint>
#include <optional>
#include <string_view>

#include "bus/bus_error.hpp"

namespace magcal::bus {

/// Which clock an edge timestamp is on.
enum class LineClock : std::uint8_t {
    MONOTONIC,  ///< CLOCK_MONOTONIC (libgpiod v1 events on Linux >= 5.7; see drivers/README.md)
    EMULATED,   ///< the emulator's own timeline (ns since emulator start; may be accelerated)
};

/// One rising edge on the line.
struct EdgeEvent {
    std::int64_t t_ns{0};  ///< [ns] edge time on the line's clock (LineClock)
};

/// A DRDY input line.
class DataReadyLine {
public:
    virtual ~DataReadyLine() = default;
    DataReadyLine() = default;
    DataReadyLine(const DataReadyLine&) = delete;
    DataReadyLine& operator=(const DataReadyLine&) = delete;

    /// Wait for the next rising edge.
    /// @param[in] timeout [ns on the line's clock] longest wait; 0 only checks for a pending edge.
    /// @return the edge, std::nullopt on timeout, or a BusError (TRANSFER_FAILED with errno).
    /// Pending edges are queued (as the kernel does) and returned oldest first.
    /// Real-time: no allocation; blocks at most `timeout` (plus scheduling latency).
    virtual BusResult<std::optional<EdgeEvent>> waitEdge(
        std::chrono::nanoseconds timeout) noexcept = 0;

    /// A file descriptor that polls readable (POLLIN) while an edge is pending, for poll/epoll
    /// loops that also watch other fds; -1 if none. Consume the edge with waitEdge(0ns).
    virtual int fd() const noexcept = 0;

    /// [ns] "now" on the same clock as EdgeEvent::t_ns (stamps samples found by STATUS polling).
    virtual std::int64_t now_ns() const noexcept = 0;

    /// Which clock t_ns and now_ns() are on.
    virtual LineClock clock() const noexcept = 0;

    /// Line name for messages, e.g. "gpiochip0:17".
    virtual std::string_view name() const noexcept = 0;
};

/// An output line that switches the sensor's power (optional).
class PowerGate {
public:
    virtual ~PowerGate() = default;
    PowerGate() = default;
    PowerGate(const PowerGate&) = delete;
    PowerGate& operator=(const PowerGate&) = delete;

    /// Switch power on (true) or off (false). Not for the sample path.
    virtual BusResult<void> setPowered(bool on) noexcept = 0;
    /// Name for messages.
    virtual std::string_view name() const noexcept = 0;
};

}  // namespace magcal::bus
