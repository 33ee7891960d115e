#pragma once
/// @file rm3100_source.hpp
/// @brief `sensor.driver = "rm3100"`: the real RM3100 over Linux spidev (drivers/bus
/// LinuxSpidev) with DRDY on a gpiochip line (drivers/bus GpiodDataReadyLine, libgpiod 1.6),
/// driven by the same `rm3100::Rm3100` driver the emulator path uses. open() checks that both
/// device nodes exist, opens them, then runs the driver's init() (REVID probe, BIST,
/// configuration). Every failure names the device and the configuration key to fix.
/// The hardware sample loop is not wired into app.cpp yet (daemon/app/README.md).

#include <memory>
#include <string>

#include "app/config.hpp"
#include "bus/linux_gpiod.hpp"
#include "bus/linux_spidev.hpp"
#include "core/result.hpp"
#include "rm3100/rm3100.hpp"

namespace magcal::daemon {

class Rm3100Source {
public:
    /// Open spidev + DRDY line from `[sensor]` and initialise the sensor.
    /// @return the source, or an error naming the device and its key (sensor.spi_device,
    /// sensor.drdy_chip / sensor.drdy_line), or the driver's probe/BIST failure.
    static Result<std::unique_ptr<Rm3100Source>> open(const SensorConfig& cfg);

    rm3100::Rm3100& device() noexcept { return *m_dev; }
    /// e.g. "/dev/spidev0.0 + gpiochip0:17, REVID 0x22, BIST 0x70".
    std::string summary() const;

private:
    Rm3100Source() = default;
    std::unique_ptr<bus::LinuxSpidev> m_spi;
    std::unique_ptr<bus::GpiodDataReadyLine> m_drdy;
    std::unique_ptr<rm3100::Rm3100> m_dev;
};

/// The /dev node of a gpiochip given as a name ("gpiochip0"), a number ("0") or a path; empty
/// for a label (libgpiod looks labels up itself).
std::string gpiochipNode(const std::string& chip);

}  // namespace magcal::daemon
