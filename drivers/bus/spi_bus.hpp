// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file spi_bus.hpp
/// @brief The SPI seam: bytes, not registers. Register framing (the RM3100 read bit 0x80) lives
/// in the device driver, not here.

#include <cstddef>
#include <span>

#include "bus/bus_error.hpp"

namespace magcal::bus {

/// A full-duplex SPI device (one chip select).
class SpiBus {
public:
    virtual ~SpiBus() = default;
    SpiBus() = default;
    SpiBus(const SpiBus&) = delete;
    SpiBus& operator=(const SpiBus&) = delete;

    /// One full-duplex transaction with chip select held for all of it.
    /// @param[in] tx bytes clocked out on MOSI; tx.size() == rx.size() > 0.
    /// @param[out] rx bytes clocked in on MISO, same length.
    /// @return nothing, or a BusError (INVALID_ARGUMENT for mismatched sizes, TRANSFER_FAILED
    /// with errno). Real-time: no allocation; blocks at most the time to clock the bytes plus
    /// the kernel's queueing (spidev is synchronous; there is no separate timeout knob).
    virtual BusResult<void> transfer(std::span<const std::byte> tx,
                                     std::span<std::byte> rx) noexcept = 0;

    /// Device name for messages, e.g. "/dev/spidev0.0" or "emulator". Stable for the object's life.
    virtual std::string_view name() const noexcept = 0;
};

}  // namespace magcal::bus
