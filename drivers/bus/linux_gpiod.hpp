// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file linux_gpiod.hpp
/// @brief DataReadyLine and PowerGate over libgpiod 1.6 (the v1 C API, not 2.x): rising-edge
/// events on a named chip and line with bias, and an optional output line gating the sensor.

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

#include "bus/data_ready_line.hpp"

struct gpiod_chip;
struct gpiod_line;

namespace magcal::bus {

/// Input bias for the DRDY line.
enum class LineBias : std::uint8_t { AS_IS, DISABLE, PULL_DOWN, PULL_UP };

/// Where a line is: chip ("gpiochip0", "/dev/gpiochip0", "0" or a label) and line (offset
/// number or line name).
struct LineSpec {
    std::string chip;
    std::string line;
};

/// Parse "CHIP:LINE" (e.g. "gpiochip0:17"). INVALID_ARGUMENT naming the text if malformed.
BusResult<LineSpec> parseLineSpec(std::string_view text);

/// DRDY as rising-edge events. Timestamps are the kernel's event stamps (CLOCK_MONOTONIC on
/// Linux >= 5.7 for the v1 uAPI; see drivers/README.md).
class GpiodDataReadyLine final : public DataReadyLine {
public:
    /// Open the chip, find the line and request rising-edge events as `consumer`.
    /// @return the line, or a BusError naming "CHIP:LINE" with errno (NOT_FOUND for a missing
    /// chip or line, BUSY when another consumer holds it, CONFIG_FAILED when the request fails).
    static BusResult<std::unique_ptr<GpiodDataReadyLine>> open(const LineSpec& spec, LineBias bias,
                                                               const char* consumer = "magcal");
    ~GpiodDataReadyLine() override;

    BusResult<std::optional<EdgeEvent>> waitEdge(
        std::chrono::nanoseconds timeout) noexcept override;
    int fd() const noexcept override;
    std::int64_t now_ns() const noexcept override;
    LineClock clock() const noexcept override { return LineClock::MONOTONIC; }
    std::string_view name() const noexcept override { return m_name; }

private:
    GpiodDataReadyLine(gpiod_chip* chip, gpiod_line* line, std::string name) noexcept;
    gpiod_chip* m_chip{nullptr};
    gpiod_line* m_line{nullptr};
    std::string m_name;
};

/// Sensor power switch on an output line.
class GpiodPowerGate final : public PowerGate {
public:
    /// @param[in] activeLow true when driving the line low powers the sensor.
    /// @param[in] initialOn state requested at open.
    static BusResult<std::unique_ptr<GpiodPowerGate>> open(const LineSpec& spec, bool activeLow,
                                                           bool initialOn,
                                                           const char* consumer = "magcal");
    ~GpiodPowerGate() override;
    BusResult<void> setPowered(bool on) noexcept override;
    std::string_view name() const noexcept override { return m_name; }

private:
    GpiodPowerGate(gpiod_chip* chip, gpiod_line* line, std::string name) noexcept;
    gpiod_chip* m_chip{nullptr};
    gpiod_line* m_line{nullptr};
    std::string m_name;
};

}  // namespace magcal::bus
