// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file emulator_monotonic_line.hpp
/// @brief The emulator's DRDY as a hardware-like line: edges stamped on CLOCK_MONOTONIC (what
/// libgpiod v1 events carry since Linux 5.7) and a file descriptor that polls readable when the
/// edge is due, so a daemon can wait on {DRDY fd, signalfd} exactly as with a gpiochip line.
///
/// Why a wrapper: in REAL_TIME mode the emulator creates an edge only when it is next called, so
/// its own eventfd does not wake an external poll() at the edge (drivers/README.md "Emulator").
/// This line arms a timerfd (CLOCK_MONOTONIC, absolute) at the running conversion's end; the
/// caller's poll wakes then, and waitEdge() lets the emulator catch up and queue the edge.
/// It is also the SPI bus (forwarding to the emulator), because an SPI write can start or stop
/// conversions and so move the next edge: every transfer re-arms the timer too. Use it as both
/// the `SpiBus` and the `DataReadyLine` of an `Rm3100`.
/// Requires REAL_TIME at speed 1 (emulator time = CLOCK_MONOTONIC − realStart_ns()).
/// Not thread-safe: the thread that owns the driver owns the emulator and this line.

#include <memory>

#include "bus/data_ready_line.hpp"
#include "bus/spi_bus.hpp"
#include "core/result.hpp"
#include "rm3100/rm3100_emulator.hpp"

namespace magcal::rm3100 {

class EmulatorMonotonicLine final : public bus::SpiBus, public bus::DataReadyLine {
public:
    /// @param[in] emu a REAL_TIME emulator at speed 1 (else INVALID_ARGUMENT); must outlive this
    static Result<std::unique_ptr<EmulatorMonotonicLine>> create(Rm3100Emulator& emu);
    ~EmulatorMonotonicLine() override;

    /// The emulator's transfer, then the timer is re-armed. No allocation.
    bus::BusResult<void> transfer(std::span<const std::byte> tx,
                                  std::span<std::byte> rx) noexcept override;
    /// The emulator's waitEdge, with the edge time moved to CLOCK_MONOTONIC; re-arms the timer
    /// for the next conversion. No allocation.
    bus::BusResult<std::optional<bus::EdgeEvent>> waitEdge(
        std::chrono::nanoseconds timeout) noexcept override;
    /// The timerfd: readable from the instant the next edge is due (or an edge is queued).
    int fd() const noexcept override { return m_timerFd; }
    /// [ns] CLOCK_MONOTONIC.
    std::int64_t now_ns() const noexcept override;
    bus::LineClock clock() const noexcept override { return bus::LineClock::MONOTONIC; }
    std::string_view name() const noexcept override { return "rm3100-emulator-drdy"; }

private:
    EmulatorMonotonicLine(Rm3100Emulator& emu, int timerFd) noexcept;
    void rearm() noexcept;

    Rm3100Emulator& m_emu;
    int m_timerFd{-1};
    std::int64_t m_armed_ns{-1};  ///< [ns, CLOCK_MONOTONIC] the armed expiry; 0 = disarmed
};

}  // namespace magcal::rm3100
