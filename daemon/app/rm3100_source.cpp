// SPDX-License-Identifier: Apache-2.0
#include "app/rm3100_source.hpp"

#include <sys/stat.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>

namespace magcal::daemon {

namespace {

Result<void> mustExist(const std::string& node, const char* key, const char* what) {
    struct stat st {};
    if (::stat(node.c_str(), &st) != 0) {
        const int err = errno;
        return fail(err == ENOENT ? ErrorCode::NOT_FOUND : ErrorCode::IO_ERROR,
                    std::string(key) + " = \"" + node + "\": no " + what + " (" +
                        std::strerror(err) + "); set " + key +
                        " to the device node of the RM3100 " + what +
                        ", or use sensor.driver = \"emulator\"");
    }
    return {};
}

}  // namespace

std::string gpiochipNode(const std::string& chip) {
    if (chip.empty()) {
        return {};
    }
    if (chip.front() == '/') {
        return chip;
    }
    if (std::all_of(chip.begin(), chip.end(), [](unsigned char c) { return std::isdigit(c); })) {
        return "/dev/gpiochip" + chip;
    }
    if (chip.rfind("gpiochip", 0) == 0) {
        return "/dev/" + chip;
    }
    return {};
}

Result<std::unique_ptr<Rm3100Source>> Rm3100Source::open(const SensorConfig& cfg) {
    // Both nodes are checked before either is opened, so a missing one is named first.
    if (auto r = mustExist(cfg.spiDevice, "sensor.spi_device", "spidev node"); !r) {
        return tl::unexpected(r.error());
    }
    const std::string chipNode = gpiochipNode(cfg.drdyChip);
    if (!chipNode.empty()) {
        if (auto r = mustExist(chipNode, "sensor.drdy_chip", "gpiochip"); !r) {
            return tl::unexpected(r.error());
        }
    }
    std::unique_ptr<Rm3100Source> self(new Rm3100Source());
    bus::SpiConfig sc;
    sc.mode = static_cast<std::uint8_t>(cfg.spiMode);
    sc.speed_hz = static_cast<std::uint32_t>(cfg.speed_hz);
    auto spi = bus::LinuxSpidev::open(cfg.spiDevice, sc);
    if (!spi) {
        return fail(bus::toError(spi.error()).code,
                    "sensor.spi_device: " + bus::describe(spi.error(), "open"));
    }
    self->m_spi = std::move(*spi);
    bus::LineSpec ls{cfg.drdyChip, std::to_string(cfg.drdyLine)};
    auto line = bus::GpiodDataReadyLine::open(ls, bus::LineBias::AS_IS, "magcald");
    if (!line) {
        return fail(bus::toError(line.error()).code,
                    "sensor.drdy_chip/sensor.drdy_line: " + bus::describe(line.error(), "open"));
    }
    self->m_drdy = std::move(*line);
    rm3100::Rm3100Config dc;
    dc.mode = rm3100::Mode::CONTINUOUS;
    dc.cycleCount = static_cast<std::uint16_t>(cfg.cycleCount);
    dc.tmrc = static_cast<std::uint8_t>(cfg.tmrc);
    dc.drdyTimeout = std::chrono::nanoseconds(static_cast<std::int64_t>(cfg.drdyTimeout_s * 1e9));
    dc.maxConsecutiveFailures = static_cast<std::uint32_t>(cfg.reinitAfterFaults);
    self->m_dev = std::make_unique<rm3100::Rm3100>(*self->m_spi, *self->m_drdy, dc);
    if (auto r = self->m_dev->init(); !r) {
        const Error e = rm3100::toError(r.error());
        return fail(e.code, "sensor (rm3100 on " + cfg.spiDevice + "): " + e.message);
    }
    return self;
}

std::string Rm3100Source::summary() const {
    char ids[48];
    std::snprintf(ids, sizeof ids, ", REVID 0x%02X, BIST 0x%02X",
                  static_cast<unsigned>(m_dev->health().lastRevid),
                  static_cast<unsigned>(m_dev->health().lastBist));
    return std::string(m_spi->name()) + " + " + std::string(m_drdy->name()) + ids;
}

}  // namespace magcal::daemon
