// SPDX-License-Identifier: Apache-2.0
#include "app/crc32.hpp"

#include <array>

namespace magcal::daemon {
namespace {

constexpr std::array<std::uint32_t, 256> makeTable() {
    std::array<std::uint32_t, 256> table{};
    for (std::uint32_t i = 0; i < 256; ++i) {
        std::uint32_t c = i;
        for (int k = 0; k < 8; ++k) {
            c = (c & 1U) ? (0xEDB88320U ^ (c >> 1U)) : (c >> 1U);
        }
        table[i] = c;
    }
    return table;
}

constexpr auto TABLE = makeTable();

}  // namespace

std::uint32_t crc32(std::span<const std::uint8_t> data, std::uint32_t crc) noexcept {
    crc = ~crc;
    for (std::uint8_t byte : data) {
        crc = TABLE[(crc ^ byte) & 0xFFU] ^ (crc >> 8U);
    }
    return ~crc;
}

}  // namespace magcal::daemon
