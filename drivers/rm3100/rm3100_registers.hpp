// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file rm3100_registers.hpp
/// @brief RM3100 register map, bit fields and datasheet constants.
///
/// Source: PNI "RM3100 & RM2100 Sensor Suite User Manual", doc 1017252 r03/r04, §5 "User
/// interface" register tables (table numbers below are as quoted in platform-notes §7), and the
/// PX4 driver constants (PX4/PX4-Autopilot src/drivers/magnetometer/rm3100/rm3100.h). Values
/// marked [I] are inferences still to be confirmed on hardware; see drivers/README.md.

#include <cstdint>

namespace magcal::rm3100 {

/// Register addresses (manual §5.1 register map). Reads send `addr | READ_BIT`, writes `addr`;
/// the address auto-increments through a burst.
enum class Reg : std::uint8_t {
    POLL = 0x00,     ///< single-measurement request: 0 PMZ PMY PMX 0 0 0 0
    CMM = 0x01,      ///< continuous measurement mode control
    CCX_MSB = 0x04,  ///< cycle count X, 16 bit MSB first (CCX 0x04-0x05, CCY 0x06-07, CCZ 0x08-09)
    CCX_LSB = 0x05,
    CCY_MSB = 0x06,
    CCY_LSB = 0x07,
    CCZ_MSB = 0x08,
    CCZ_LSB = 0x09,
    TMRC = 0x0B,  ///< continuous-mode update rate, 1001 xxxx
    ALLX = 0x0C,  ///< alarm limits 0x0C..0x1D (unused, left 0)
    AUZL = 0x1D,
    ADLX = 0x1E,  ///< alarm hysteresis 0x1E..0x23 (unused)
    ADLZ = 0x23,
    MX = 0x24,      ///< X result, 24-bit two's complement MSB first (0x24..0x26)
    MY = 0x27,      ///< Y result (0x27..0x29)
    MZ = 0x2A,      ///< Z result (0x2A..0x2C)
    BIST = 0x33,    ///< built-in self-test: STE ZOK YOK XOK BW1 BW0 BP1 BP0
    STATUS = 0x34,  ///< bit 7 DRDY; bits 0-6 indeterminate
    HSHAKE = 0x35,  ///< DRDY clear rules and NACK flags
    REVID = 0x36,   ///< silicon revision, 0x22
};

constexpr std::uint8_t addr(Reg r) noexcept {
    return static_cast<std::uint8_t>(r);
}

inline constexpr std::uint8_t READ_BIT = 0x80;          ///< SPI frame byte 0: addr | 0x80 reads
inline constexpr std::uint8_t ADDR_MASK = 0x7F;         ///< 7-bit register address space
inline constexpr std::uint8_t REVID_EXPECTED = 0x22;    ///< PX4 RM3100_REVID; manual §5.1
inline constexpr std::uint8_t LAST_DEFINED_REG = 0x36;  ///< reads past here are "no relevance"

/// POLL bits (manual, POLL register table): request one conversion of the selected axes.
namespace poll {
inline constexpr std::uint8_t PMX = 0x10;
inline constexpr std::uint8_t PMY = 0x20;
inline constexpr std::uint8_t PMZ = 0x40;
inline constexpr std::uint8_t XYZ = PMX | PMY | PMZ;  ///< 0x70, PX4 POLL_XYZ
}  // namespace poll

/// CMM bits (manual, CMM register table; DRDM position is [I], platform-notes §7).
namespace cmm {
inline constexpr std::uint8_t START = 0x01;       ///< 1 = run continuous mode
inline constexpr std::uint8_t ALARM = 0x02;       ///< alarm function enable (unused)
inline constexpr std::uint8_t DRDM_MASK = 0x0C;   ///< DRDY mode, bits 2-3
inline constexpr std::uint8_t DRDM_ALARM = 0x00;  ///< 00: DRDY follows ALARM (what PX4's 0x71 sets)
inline constexpr std::uint8_t DRDM_ANY_AXIS = 0x04;  ///< 01: DRDY after any axis completes
inline constexpr std::uint8_t DRDM_ALL_AXES = 0x08;  ///< 10: DRDY after the full XYZ sequence
inline constexpr std::uint8_t CMX = 0x10;
inline constexpr std::uint8_t CMY = 0x20;
inline constexpr std::uint8_t CMZ = 0x40;
inline constexpr std::uint8_t XYZ = CMX | CMY | CMZ;
/// What this driver writes: XYZ, DRDY after the whole sequence, start (0x79).
inline constexpr std::uint8_t CONTINUOUS_XYZ_DRDY = XYZ | DRDM_ALL_AXES | START;
}  // namespace cmm

/// HSHAKE bits (manual, HSHAKE table; PX4 writes 0x0B, and 0x08 during BIST) [I bit detail].
namespace hshake {
inline constexpr std::uint8_t DRC0 = 0x01;   ///< clear DRDY on any register write
inline constexpr std::uint8_t DRC1 = 0x02;   ///< clear DRDY on a read of the result registers
inline constexpr std::uint8_t FIXED = 0x08;  ///< reads as 1; PX4 writes it in both values
inline constexpr std::uint8_t NACK0 = 0x10;  ///< write to an undefined register
inline constexpr std::uint8_t NACK1 = 0x20;  ///< POLL during CMM or CMM during a POLL
inline constexpr std::uint8_t NACK2 = 0x40;  ///< result read while a conversion was running
inline constexpr std::uint8_t NACK_MASK = NACK0 | NACK1 | NACK2;
inline constexpr std::uint8_t DEFAULT = FIXED | DRC1 | DRC0;  ///< 0x0B: what we write (PX4)
inline constexpr std::uint8_t NO_CLEAR = FIXED;               ///< 0x08: PX4 during BIST
}  // namespace hshake

/// BIST bits (manual, BIST table; PX4 self_test writes 0x8F).
namespace bist {
inline constexpr std::uint8_t STE = 0x80;  ///< self-test enable; results valid only while set
inline constexpr std::uint8_t ZOK = 0x40;
inline constexpr std::uint8_t YOK = 0x20;
inline constexpr std::uint8_t XOK = 0x10;
inline constexpr std::uint8_t OK_MASK = XOK | YOK | ZOK;
inline constexpr std::uint8_t BW_MASK = 0x0C;  ///< timeout window, in sleep-oscillator periods
inline constexpr std::uint8_t BP_MASK = 0x03;  ///< LR periods per test
inline constexpr std::uint8_t RUN = STE | BW_MASK | BP_MASK;  ///< 0x8F, PX4
}  // namespace bist

inline constexpr std::uint8_t STATUS_DRDY = 0x80;  ///< STATUS bit 7

/// TMRC codes (manual, TMRC table): 0x92 ~600 Hz ... 0x9F ~0.075 Hz, rate = 600 Hz / 2^(code-0x92),
/// +-7 % (1 sigma) on the part. Capped by the cycle-count-limited maximum rate.
inline constexpr std::uint8_t TMRC_MIN = 0x92;
inline constexpr std::uint8_t TMRC_MAX = 0x9F;
inline constexpr std::uint8_t TMRC_DEFAULT_WRITE = 0x95;  ///< ~75 Hz (13 ms), PX4 default
inline constexpr std::uint8_t TMRC_RESET = 0x96;          ///< ~37 Hz, reset value [I]
inline constexpr std::uint16_t CC_RESET = 200;            ///< 0x00C8 on every axis
inline constexpr std::uint16_t CC_MIN = 50;
inline constexpr std::uint16_t CC_MAX = 400;

/// [ns] nominal TMRC period: 1/600 s * 2^(code - 0x92). Codes outside 0x92..0x9F clamp.
constexpr std::int64_t tmrcPeriod_ns(std::uint8_t code) noexcept {
    const std::uint8_t c = code < TMRC_MIN ? TMRC_MIN : (code > TMRC_MAX ? TMRC_MAX : code);
    return (1'000'000'000LL << (c - TMRC_MIN)) / 600;
}

/// [LSB/uT] gain for a cycle count: piecewise linear through the datasheet points
/// (CC, gain) = (50, 20), (100, 38), (200, 75) and, above 200, the slope of the fit
/// gain ~ 0.3671 CC + 1.5 (so 400 -> 148.4). Sources: PNI support article "MI technology
/// introduction" and PX4 RM3100_SENSITIVITY 75 at CC=200 (platform-notes §7; to verify).
constexpr double gainLsbPerUt(std::uint16_t cc) noexcept {
    const double c = static_cast<double>(cc);
    if (c <= 100.0) {
        return 20.0 + (c - 50.0) * (18.0 / 50.0);
    }
    if (c <= 200.0) {
        return 38.0 + (c - 100.0) * (37.0 / 100.0);
    }
    return 75.0 + (c - 200.0) * 0.3671;
}

/// [ns] conversion time of one axis at a cycle count: fitted to the quoted maximum 3-axis rates
/// 534/284/147 Hz at CC = 50/100/200 (t_axis = 11 us * CC + 70 us, within 4 %) [I].
constexpr std::int64_t axisConversion_ns(std::uint16_t cc) noexcept {
    return 11'000LL * static_cast<std::int64_t>(cc) + 70'000LL;
}

/// Decode 24-bit two's complement, MSB first (sign-extends bit 23).
constexpr std::int32_t decodeS24(std::uint8_t b0, std::uint8_t b1, std::uint8_t b2) noexcept {
    const std::int32_t v = (static_cast<std::int32_t>(b0) << 16) |
                           (static_cast<std::int32_t>(b1) << 8) | static_cast<std::int32_t>(b2);
    return (v ^ 0x800000) - 0x800000;
}

inline constexpr std::int32_t COUNTS_MAX = 8'388'607;   ///< 2^23 - 1
inline constexpr std::int32_t COUNTS_MIN = -8'388'608;  ///< -2^23

}  // namespace magcal::rm3100
