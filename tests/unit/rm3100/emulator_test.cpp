// SPDX-License-Identifier: Apache-2.0
// The register-level emulator on its own: framing, reset state, timing, DRDY rules, faults.
#include <poll.h>

#include <chrono>
#include <cmath>

#include "test_helpers.hpp"

namespace magcal::rm3100 {
namespace {

using namespace std::chrono_literals;
using test::constantField;
using test::makeEmulator;
using test::readReg;
using test::readRegs;
using test::writeReg;
using test::writeRegs;

EmulatorConfig noSpiTime() {
    EmulatorConfig c;
    c.spiClock_hz = 0;  // transfers take no simulated time: exact timing checks
    return c;
}

TEST(Rm3100Emulator, ResetStateMatchesTheManual) {
    auto emu = makeEmulator(noSpiTime());
    EXPECT_EQ(readReg(*emu, Reg::REVID), REVID_EXPECTED);
    EXPECT_EQ(readRegs(*emu, addr(Reg::CCX_MSB), 6),
              (std::vector<std::uint8_t>{0, 200, 0, 200, 0, 200}));
    EXPECT_EQ(readReg(*emu, Reg::TMRC), TMRC_RESET);
    EXPECT_EQ(readReg(*emu, Reg::HSHAKE), hshake::DEFAULT);
    EXPECT_EQ(readReg(*emu, Reg::STATUS) & STATUS_DRDY, 0);
    EXPECT_FALSE(emu->continuousRunning());
}

TEST(Rm3100Emulator, BurstWriteAndReadAutoIncrement) {
    auto emu = makeEmulator(noSpiTime());
    writeRegs(*emu, addr(Reg::CCX_MSB), {0x01, 0x90, 0x00, 0x64, 0x00, 0x32});
    EXPECT_EQ(readRegs(*emu, addr(Reg::CCX_MSB), 6),
              (std::vector<std::uint8_t>{0x01, 0x90, 0x00, 0x64, 0x00, 0x32}));
    EXPECT_DOUBLE_EQ(emu->axisGain(0), gainLsbPerUt(400));
    EXPECT_DOUBLE_EQ(emu->axisGain(1), gainLsbPerUt(100));
    EXPECT_DOUBLE_EQ(emu->axisGain(2), gainLsbPerUt(50));
    // Past the map: deterministic, non-zero, stable between reads.
    const auto a = readRegs(*emu, 0x37, 8);
    const auto b = readRegs(*emu, 0x37, 8);
    EXPECT_EQ(a, b);
    for (auto v : a)
        EXPECT_NE(v, 0);
}

TEST(Rm3100Emulator, WriteToUndefinedRegisterRaisesNack0) {
    auto emu = makeEmulator(noSpiTime());
    writeReg(*emu, Reg::REVID, 0x55);
    EXPECT_EQ(readReg(*emu, Reg::REVID), REVID_EXPECTED);
    EXPECT_NE(readReg(*emu, Reg::HSHAKE) & hshake::NACK0, 0);
    writeReg(*emu, Reg::HSHAKE, hshake::DEFAULT);  // a write clears the NACK flags
    EXPECT_EQ(readReg(*emu, Reg::HSHAKE) & hshake::NACK_MASK, 0);
    EXPECT_EQ(emu->stats().nacks, 1u);
}

TEST(Rm3100Emulator, PollConvertsInThreeAxisTimesAndRaisesDrdy) {
    auto emu = makeEmulator(noSpiTime(), constantField({10'000.0, -20'000.0, 45'000.0}));
    writeReg(*emu, Reg::POLL, poll::XYZ);
    const std::int64_t conv = 3 * axisConversion_ns(200);
    auto none = emu->waitEdge(std::chrono::nanoseconds(conv - 1000));
    ASSERT_TRUE(none.has_value());
    EXPECT_FALSE(none->has_value());
    auto edge = emu->waitEdge(10ms);
    ASSERT_TRUE(edge.has_value() && edge->has_value());
    EXPECT_EQ((*edge)->t_ns, conv);
    EXPECT_NE(readReg(*emu, Reg::STATUS) & STATUS_DRDY, 0);
    const auto raw = readRegs(*emu, addr(Reg::MX), 9);
    EXPECT_EQ(decodeS24(raw[0], raw[1], raw[2]),
              static_cast<std::int32_t>(std::lround(10.0 * 75.0)));
    EXPECT_EQ(decodeS24(raw[3], raw[4], raw[5]), -1500);
    EXPECT_EQ(decodeS24(raw[6], raw[7], raw[8]),
              static_cast<std::int32_t>(std::lround(45.0 * 75.0)));
    EXPECT_EQ(readReg(*emu, Reg::STATUS) & STATUS_DRDY, 0);  // DRC1: a result read clears DRDY
}

TEST(Rm3100Emulator, ContinuousPeriodFollowsTmrcAndIsCappedByCycleCount) {
    auto emu = makeEmulator(noSpiTime());
    writeReg(*emu, Reg::TMRC, 0x95);
    writeReg(*emu, Reg::CMM, cmm::CONTINUOUS_XYZ_DRDY);
    ASSERT_TRUE(emu->continuousRunning());
    std::int64_t last = 0;
    for (int i = 0; i < 5; ++i) {
        auto e = emu->waitEdge(100ms);
        ASSERT_TRUE(e.has_value() && e->has_value());
        EXPECT_EQ((*e)->t_ns - last, tmrcPeriod_ns(0x95));
        last = (*e)->t_ns;
        (void)readRegs(*emu, addr(Reg::MX), 9);
    }
    // 600 Hz requested at CC=400: the conversion (3 x 4.47 ms) sets the period.
    writeReg(*emu, Reg::CMM, 0);
    writeRegs(*emu, addr(Reg::CCX_MSB), {0x01, 0x90, 0x01, 0x90, 0x01, 0x90});
    writeReg(*emu, Reg::TMRC, 0x92);
    writeReg(*emu, Reg::CMM, cmm::CONTINUOUS_XYZ_DRDY);
    const std::int64_t t0 = emu->now_ns();
    auto e = emu->waitEdge(100ms);
    ASSERT_TRUE(e.has_value() && e->has_value());
    EXPECT_EQ((*e)->t_ns - t0, 3 * axisConversion_ns(400));
}

TEST(Rm3100Emulator, ReadingCmmOrWritingTmrcEndsContinuousMode) {
    auto emu = makeEmulator(noSpiTime());
    writeReg(*emu, Reg::CMM, cmm::CONTINUOUS_XYZ_DRDY);
    ASSERT_TRUE(emu->continuousRunning());
    EXPECT_EQ(readReg(*emu, Reg::CMM), cmm::CONTINUOUS_XYZ_DRDY);
    EXPECT_FALSE(emu->continuousRunning());
    writeReg(*emu, Reg::CMM, cmm::CONTINUOUS_XYZ_DRDY);
    writeReg(*emu, Reg::TMRC, 0x94);
    EXPECT_FALSE(emu->continuousRunning());
}

TEST(Rm3100Emulator, PollDuringContinuousIsNacked) {
    auto emu = makeEmulator(noSpiTime());
    writeReg(*emu, Reg::CMM, cmm::CONTINUOUS_XYZ_DRDY);
    writeReg(*emu, Reg::POLL, poll::XYZ);
    EXPECT_NE(readReg(*emu, Reg::HSHAKE) & hshake::NACK1, 0);
}

TEST(Rm3100Emulator, SlowReaderCausesOverrunsAndNoNewEdge) {
    auto emu = makeEmulator(noSpiTime());
    writeReg(*emu, Reg::TMRC, 0x95);
    writeReg(*emu, Reg::CMM, cmm::CONTINUOUS_XYZ_DRDY);
    emu->advance(10 * tmrcPeriod_ns(0x95) + 1000);
    EXPECT_EQ(emu->stats().conversions, 10u);
    EXPECT_EQ(emu->stats().overruns, 9u);
    EXPECT_EQ(emu->stats().edges, 1u);  // DRDY stayed high: one rising edge only
    // A very long stall is skipped arithmetically but counted.
    emu->advance(1000 * tmrcPeriod_ns(0x95));
    EXPECT_EQ(emu->stats().conversions, 1010u);
    EXPECT_EQ(emu->stats().overruns, 1009u);
}

TEST(Rm3100Emulator, NoClearHandshakeKeepsDrdyHighAfterResultRead) {
    auto emu = makeEmulator(noSpiTime());
    writeReg(*emu, Reg::HSHAKE, hshake::NO_CLEAR);
    writeReg(*emu, Reg::POLL, poll::XYZ);
    emu->advance(10'000'000);
    (void)readRegs(*emu, addr(Reg::MX), 9);
    EXPECT_TRUE(emu->drdyHigh());
    writeReg(*emu, Reg::HSHAKE, hshake::DRC0);  // DRC0: any write clears
    writeReg(*emu, Reg::ALLX, 0);
    EXPECT_FALSE(emu->drdyHigh());
}

TEST(Rm3100Emulator, SaturatesAt24Bits) {
    auto emu = makeEmulator(noSpiTime(), constantField({1e9, -1e9, std::nan("")}));
    writeReg(*emu, Reg::POLL, poll::XYZ);
    emu->advance(10'000'000);
    const auto raw = readRegs(*emu, addr(Reg::MX), 9);
    EXPECT_EQ(decodeS24(raw[0], raw[1], raw[2]), COUNTS_MAX);
    EXPECT_EQ(decodeS24(raw[3], raw[4], raw[5]), COUNTS_MIN);
    EXPECT_EQ(decodeS24(raw[6], raw[7], raw[8]), COUNTS_MAX);
    EXPECT_EQ(emu->stats().saturations, 3u);
    EXPECT_EQ(decodeS24(0x7F, 0xFF, 0xFF), 8'388'607);
    EXPECT_EQ(decodeS24(0x80, 0x00, 0x00), -8'388'608);
    EXPECT_EQ(decodeS24(0xFF, 0xFF, 0xFF), -1);
}

TEST(Rm3100Emulator, BistReportsFaultMaskAndResultsOnlyWhileEnabled) {
    auto emu = makeEmulator(noSpiTime());
    EmulatorFaults f;
    f.bistFailMask = 0x02;  // Y fails
    emu->setFaults(f);
    writeReg(*emu, Reg::BIST, bist::RUN);
    writeReg(*emu, Reg::POLL, poll::XYZ);
    auto e = emu->waitEdge(20ms);
    ASSERT_TRUE(e.has_value() && e->has_value());
    const std::uint8_t v = readReg(*emu, Reg::BIST);
    EXPECT_EQ(v & bist::OK_MASK, bist::XOK | bist::ZOK);
    EXPECT_NE(v & bist::STE, 0);
    writeReg(*emu, Reg::BIST, 0);
    EXPECT_EQ(readReg(*emu, Reg::BIST), 0);
}

TEST(Rm3100Emulator, StuckDrdyPinGivesNoEdgesButStatusStillWorks) {
    for (auto mode : {EmulatorFaults::Drdy::STUCK_LOW, EmulatorFaults::Drdy::STUCK_HIGH}) {
        auto emu = makeEmulator(noSpiTime());
        EmulatorFaults f;
        f.drdy = mode;
        emu->setFaults(f);
        writeReg(*emu, Reg::POLL, poll::XYZ);
        auto e = emu->waitEdge(20ms);
        ASSERT_TRUE(e.has_value());
        EXPECT_FALSE(e->has_value());
        EXPECT_NE(readReg(*emu, Reg::STATUS) & STATUS_DRDY, 0);
    }
}

TEST(Rm3100Emulator, DeadBusAndWrongRevid) {
    auto emu = makeEmulator(noSpiTime());
    EmulatorFaults f;
    f.bus = EmulatorFaults::Bus::DEAD_ONES;
    emu->setFaults(f);
    EXPECT_EQ(readRegs(*emu, addr(Reg::CCX_MSB), 3), (std::vector<std::uint8_t>{0xFF, 0xFF, 0xFF}));
    f.bus = EmulatorFaults::Bus::DEAD_ZEROS;
    emu->setFaults(f);
    EXPECT_EQ(readReg(*emu, Reg::REVID), 0x00);
    f.bus = EmulatorFaults::Bus::OK;
    f.revid = 0x21;
    emu->setFaults(f);
    EXPECT_EQ(readReg(*emu, Reg::REVID), 0x21);
}

TEST(Rm3100Emulator, MisoBitFlipsAreSeededAndCounted) {
    auto a = makeEmulator(noSpiTime());
    auto b = makeEmulator(noSpiTime());
    EmulatorFaults f;
    f.misoBitFlipProbability = 0.05;
    a->setFaults(f);
    b->setFaults(f);
    const auto ra = readRegs(*a, addr(Reg::CCX_MSB), 16);
    const auto rb = readRegs(*b, addr(Reg::CCX_MSB), 16);
    EXPECT_EQ(ra, rb);  // same seed, same flips
    EXPECT_GT(a->stats().bitFlips, 0u);
    EXPECT_EQ(a->peekRegister(addr(Reg::CCX_LSB)), 200);  // the chip's state is untouched
}

TEST(Rm3100Emulator, JitterSpreadsPeriodsAroundNominal) {
    auto emu = makeEmulator(noSpiTime());
    EmulatorFaults f;
    f.periodJitter = 0.07;
    emu->setFaults(f);
    writeReg(*emu, Reg::TMRC, 0x95);
    writeReg(*emu, Reg::CMM, cmm::CONTINUOUS_XYZ_DRDY);
    std::int64_t last = 0;
    double sum = 0, sum2 = 0;
    const int n = 400;
    for (int i = 0; i < n; ++i) {
        auto e = emu->waitEdge(100ms);
        ASSERT_TRUE(e.has_value() && e->has_value());
        const double d =
            static_cast<double>((*e)->t_ns - last) / static_cast<double>(tmrcPeriod_ns(0x95));
        last = (*e)->t_ns;
        sum += d;
        sum2 += d * d;
        (void)readRegs(*emu, addr(Reg::MX), 9);
    }
    const double mean = sum / n;
    const double sd = std::sqrt(sum2 / n - mean * mean);
    EXPECT_NEAR(mean, 1.0, 0.02);
    EXPECT_NEAR(sd, 0.07, 0.015);
}

TEST(Rm3100Emulator, EventFdPollsReadableWhileAnEdgeIsPending) {
    auto emu = makeEmulator(noSpiTime());
    ASSERT_GE(emu->fd(), 0);
    pollfd p{emu->fd(), POLLIN, 0};
    EXPECT_EQ(::poll(&p, 1, 0), 0);
    writeReg(*emu, Reg::POLL, poll::XYZ);
    emu->advance(10'000'000);
    EXPECT_EQ(::poll(&p, 1, 0), 1);
    auto e = emu->waitEdge(0ns);
    ASSERT_TRUE(e.has_value() && e->has_value());
    EXPECT_EQ(::poll(&p, 1, 0), 0);
}

TEST(Rm3100Emulator, PowerOffReadsZerosAndPowerOnResets) {
    auto emu = makeEmulator(noSpiTime());
    writeReg(*emu, Reg::TMRC, 0x92);
    ASSERT_TRUE(emu->setPowered(false).has_value());
    EXPECT_EQ(readReg(*emu, Reg::REVID), 0x00);
    ASSERT_TRUE(emu->setPowered(true).has_value());
    EXPECT_EQ(readReg(*emu, Reg::TMRC), TMRC_RESET);
}

TEST(Rm3100Emulator, RealTimeModeRunsAtTheRequestedSpeed) {
    EmulatorConfig c = noSpiTime();
    c.timeMode = TimeMode::REAL_TIME;
    c.speed = 100.0;  // 13.3 ms periods take 133 us of wall time
    auto emu = makeEmulator(c);
    writeReg(*emu, Reg::TMRC, 0x95);
    writeReg(*emu, Reg::CMM, cmm::CONTINUOUS_XYZ_DRDY);
    const auto wall0 = std::chrono::steady_clock::now();
    int edges = 0;
    for (int i = 0; i < 50; ++i) {
        auto e = emu->waitEdge(100ms);  // emulated time
        ASSERT_TRUE(e.has_value());
        if (e->has_value())
            ++edges;
        (void)readRegs(*emu, addr(Reg::MX), 9);
    }
    const double wall_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
    EXPECT_EQ(edges, 50);
    // 50 periods of 13.3 ms at 100x: 6.7 ms of wall time; generous bounds for a loaded machine.
    EXPECT_GT(wall_s, 0.005);
    EXPECT_LT(wall_s, 2.0);
    EXPECT_GE(emu->now_ns(), 50 * tmrcPeriod_ns(0x95));
}

}  // namespace
}  // namespace magcal::rm3100
