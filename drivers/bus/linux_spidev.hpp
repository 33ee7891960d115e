// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file linux_spidev.hpp
/// @brief SpiBus over Linux spidev (`/dev/spidevB.C`): mode, speed, bits per word, one
/// SPI_IOC_MESSAGE(1) per transfer. Only this file's .cpp includes <linux/spi/spidev.h>.

#include <cstdint>
#include <memory>
#include <string>

#include "bus/spi_bus.hpp"

namespace magcal::bus {

/// spidev settings.
struct SpiConfig {
    std::uint8_t mode{0};               ///< SPI mode 0..3 (CPOL<<1 | CPHA); RM3100: 0 or 3
    std::uint32_t speed_hz{1'000'000};  ///< [Hz] SCLK; PX4 drives the RM3100 at 1 MHz
    std::uint8_t bitsPerWord{8};        ///< [bit] 8 for the RM3100
};

/// Checks SpiConfig ranges (mode 0..3, 1 kHz <= speed <= 100 MHz, bits 1..32).
BusResult<void> validate(const SpiConfig& cfg, std::string_view device) noexcept;

/// An open spidev node. Move-only by pointer; closes on destruction.
class LinuxSpidev final : public SpiBus {
public:
    /// Open and configure the node.
    /// @param[in] path e.g. "/dev/spidev0.0".
    /// @return the bus, or a BusError naming `path` with errno (NOT_FOUND for a missing node,
    /// PERMISSION_DENIED, CONFIG_FAILED when the driver rejects mode/speed/bits).
    static BusResult<std::unique_ptr<LinuxSpidev>> open(const std::string& path,
                                                        const SpiConfig& cfg);
    ~LinuxSpidev() override;

    BusResult<void> transfer(std::span<const std::byte> tx,
                             std::span<std::byte> rx) noexcept override;
    std::string_view name() const noexcept override { return m_path; }
    const SpiConfig& config() const noexcept { return m_cfg; }

private:
    LinuxSpidev(int fd, std::string path, const SpiConfig& cfg) noexcept;
    int m_fd{-1};
    std::string m_path;
    SpiConfig m_cfg;
};

}  // namespace magcal::bus
