// SPDX-License-Identifier: Apache-2.0
#include "bus/linux_spidev.hpp"

#include <fcntl.h>
#include <linux/spi/spidev.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <utility>

namespace magcal::bus {

BusResult<void> validate(const SpiConfig& cfg, std::string_view device) noexcept {
    if (cfg.mode > 3 || cfg.speed_hz < 1000 || cfg.speed_hz > 100'000'000 || cfg.bitsPerWord == 0 ||
        cfg.bitsPerWord > 32) {
        return tl::unexpected(BusError::make(BusErrc::INVALID_ARGUMENT, EINVAL, device));
    }
    return {};
}

LinuxSpidev::LinuxSpidev(int fd, std::string path, const SpiConfig& cfg) noexcept
    : m_fd(fd), m_path(std::move(path)), m_cfg(cfg) {}

LinuxSpidev::~LinuxSpidev() {
    if (m_fd >= 0) {
        ::close(m_fd);
    }
}

BusResult<std::unique_ptr<LinuxSpidev>> LinuxSpidev::open(const std::string& path,
                                                          const SpiConfig& cfg) {
    if (auto ok = validate(cfg, path); !ok) {
        return tl::unexpected(ok.error());
    }
    const int fd = ::open(path.c_str(), O_RDWR | O_CLOEXEC);
    if (fd < 0) {
        const int err = errno;
        return tl::unexpected(BusError::make(classifyOpenErrno(err), err, path));
    }
    // Close on every error path below.
    auto configFail = [&](int err) {
        ::close(fd);
        return tl::unexpected(BusError::make(BusErrc::CONFIG_FAILED, err, path));
    };
    std::uint8_t mode = cfg.mode;  // SPI_MODE_n == CPOL<<1 | CPHA (uapi spi.h)
    if (::ioctl(fd, SPI_IOC_WR_MODE, &mode) < 0) {
        return configFail(errno);
    }
    std::uint8_t bits = cfg.bitsPerWord;
    if (::ioctl(fd, SPI_IOC_WR_BITS_PER_WORD, &bits) < 0) {
        return configFail(errno);
    }
    std::uint32_t speed = cfg.speed_hz;
    if (::ioctl(fd, SPI_IOC_WR_MAX_SPEED_HZ, &speed) < 0) {
        return configFail(errno);
    }
    // Read back: a controller may silently round the mode bits.
    std::uint8_t modeBack = 0;
    if (::ioctl(fd, SPI_IOC_RD_MODE, &modeBack) < 0) {
        return configFail(errno);
    }
    if ((modeBack & 0x03U) != (cfg.mode & 0x03U)) {
        return configFail(EINVAL);
    }
    return std::unique_ptr<LinuxSpidev>(new LinuxSpidev(fd, path, cfg));
}

BusResult<void> LinuxSpidev::transfer(std::span<const std::byte> tx,
                                      std::span<std::byte> rx) noexcept {
    if (m_fd < 0) {
        return tl::unexpected(BusError::make(BusErrc::NOT_OPEN, EBADF, m_path));
    }
    if (tx.size() != rx.size() || tx.empty() || tx.size() > 4096) {
        return tl::unexpected(BusError::make(BusErrc::INVALID_ARGUMENT, EINVAL, m_path));
    }
    spi_ioc_transfer t{};
    t.tx_buf = reinterpret_cast<std::uintptr_t>(tx.data());
    t.rx_buf = reinterpret_cast<std::uintptr_t>(rx.data());
    t.len = static_cast<std::uint32_t>(tx.size());
    t.speed_hz = m_cfg.speed_hz;
    t.bits_per_word = m_cfg.bitsPerWord;
    if (::ioctl(m_fd, SPI_IOC_MESSAGE(1), &t) < 0) {
        return tl::unexpected(BusError::make(BusErrc::TRANSFER_FAILED, errno, m_path));
    }
    return {};
}

}  // namespace magcal::bus
