// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file crc32.hpp
/// @brief CRC-32 (IEEE 802.3, reflected, polynomial 0xEDB88320), as in zlib and PNG.

#include <cstddef>
#include <cstdint>
#include <span>

namespace magcal::daemon {

/// CRC-32 of `data`, continuing from `crc` (pass the previous result to chain; 0 to start).
/// Check value: crc32("123456789") == 0xCBF43926. Allocation-free.
std::uint32_t crc32(std::span<const std::uint8_t> data, std::uint32_t crc = 0) noexcept;

}  // namespace magcal::daemon
