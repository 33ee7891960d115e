// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file bus_error.hpp
/// @brief Typed, allocation-free bus errors. They carry the device path and errno, so the
/// per-sample path can fail without building a string; `toError()` makes the human message
/// (`magcal::Error`) outside the loop.

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include <tl/expected.hpp>

#include "core/result.hpp"

namespace magcal::bus {

/// What went wrong on a bus. Callers branch on this; errno refines it.
enum class BusErrc : std::uint8_t {
    NOT_FOUND,          ///< device node, chip or line does not exist (ENOENT, ENODEV, ENXIO)
    PERMISSION_DENIED,  ///< EACCES/EPERM opening the device
    BUSY,               ///< EBUSY: the line is requested by another consumer
    OPEN_FAILED,        ///< any other failure opening the device
    CONFIG_FAILED,      ///< mode, speed, bits-per-word or line request rejected
    TRANSFER_FAILED,    ///< SPI_IOC_MESSAGE or event read failed
    TIMEOUT,            ///< a bounded wait ran out (not used for "no edge yet": that is a value)
    INVALID_ARGUMENT,   ///< e.g. tx.size() != rx.size(), empty transfer, bad "CHIP:LINE"
    NOT_OPEN,           ///< the object was moved from or closed
};

/// Name of a code, e.g. "NOT_FOUND".
constexpr std::string_view toString(BusErrc code) noexcept {
    switch (code) {
        case BusErrc::NOT_FOUND:
            return "NOT_FOUND";
        case BusErrc::PERMISSION_DENIED:
            return "PERMISSION_DENIED";
        case BusErrc::BUSY:
            return "BUSY";
        case BusErrc::OPEN_FAILED:
            return "OPEN_FAILED";
        case BusErrc::CONFIG_FAILED:
            return "CONFIG_FAILED";
        case BusErrc::TRANSFER_FAILED:
            return "TRANSFER_FAILED";
        case BusErrc::TIMEOUT:
            return "TIMEOUT";
        case BusErrc::INVALID_ARGUMENT:
            return "INVALID_ARGUMENT";
        case BusErrc::NOT_OPEN:
            return "NOT_OPEN";
    }
    return "UNKNOWN";
}

/// A bus error: trivially copyable (no allocation), with the device it happened on.
struct BusError {
    static constexpr std::size_t DEVICE_CHARS = 47;  ///< longer paths are truncated

    BusErrc code{BusErrc::TRANSFER_FAILED};
    int sysErrno{0};                              ///< errno at the failing call, 0 if none
    std::array<char, DEVICE_CHARS + 1> device{};  ///< NUL-terminated, e.g. "/dev/spidev0.0"

    /// Build one; `dev` is copied (truncated to DEVICE_CHARS). No allocation.
    static BusError make(BusErrc c, int err, std::string_view dev) noexcept {
        BusError e;
        e.code = c;
        e.sysErrno = err;
        const std::size_t n = dev.size() < DEVICE_CHARS ? dev.size() : DEVICE_CHARS;
        for (std::size_t i = 0; i < n; ++i) {
            e.device[i] = dev[i];
        }
        e.device[n] = '\0';
        return e;
    }
    /// The device path as a view.
    std::string_view deviceName() const noexcept { return std::string_view(device.data()); }
};

/// Result type of bus calls (hot path included): no allocation on either branch.
template <typename T>
using BusResult = tl::expected<T, BusError>;

/// Classify an errno from open()/ioctl() into a code.
BusErrc classifyOpenErrno(int err) noexcept;

/// "open /dev/spidev9.9: NOT_FOUND: No such file or directory (errno 2)". Allocates.
std::string describe(const BusError& e, std::string_view what = {});

/// Convert to the project-wide error (allocates; call outside the sample loop).
/// NOT_FOUND -> ErrorCode::NOT_FOUND, TIMEOUT -> TIMEOUT, INVALID_ARGUMENT -> INVALID_ARGUMENT,
/// everything else -> IO_ERROR.
Error toError(const BusError& e, std::string_view what = {});

}  // namespace magcal::bus
