// SPDX-License-Identifier: Apache-2.0
#pragma once
// Shared helpers for the RM3100 tests: raw register access to the emulator with RM3100 framing.
#include <gtest/gtest.h>

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "rm3100/rm3100_emulator.hpp"

namespace magcal::rm3100::test {

inline std::unique_ptr<Rm3100Emulator> makeEmulator(EmulatorConfig cfg = {}, FieldFunction f = {}) {
    auto r = Rm3100Emulator::create(cfg, std::move(f));
    EXPECT_TRUE(r.has_value());
    return std::move(r.value());
}

inline std::vector<std::uint8_t> readRegs(Rm3100Emulator& emu, std::uint8_t first, std::size_t n) {
    std::vector<std::byte> tx(n + 1), rx(n + 1);
    tx[0] = static_cast<std::byte>(first | READ_BIT);
    EXPECT_TRUE(emu.transfer(tx, rx).has_value());
    std::vector<std::uint8_t> out(n);
    for (std::size_t i = 0; i < n; ++i)
        out[i] = static_cast<std::uint8_t>(rx[i + 1]);
    return out;
}

inline std::uint8_t readReg(Rm3100Emulator& emu, Reg r) {
    return readRegs(emu, addr(r), 1)[0];
}

inline void writeRegs(Rm3100Emulator& emu, std::uint8_t first, std::vector<std::uint8_t> data) {
    std::vector<std::byte> tx(data.size() + 1), rx(data.size() + 1);
    tx[0] = static_cast<std::byte>(first & ADDR_MASK);
    for (std::size_t i = 0; i < data.size(); ++i)
        tx[i + 1] = static_cast<std::byte>(data[i]);
    EXPECT_TRUE(emu.transfer(tx, rx).has_value());
}

inline void writeReg(Rm3100Emulator& emu, Reg r, std::uint8_t v) {
    writeRegs(emu, addr(r), {v});
}

/// A constant field [nT].
inline FieldFunction constantField(Field3 b) {
    return [b](double) { return b; };
}

}  // namespace magcal::rm3100::test
