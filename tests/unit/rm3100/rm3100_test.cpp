// SPDX-License-Identifier: Apache-2.0
// The driver against the emulator, in every mode and under every fault: it recovers within
// bounded (simulated) time, never crashes, and its counters add up.
#include <chrono>
#include <cmath>

#include "rm3100/rm3100.hpp"
#include "test_helpers.hpp"

namespace magcal::rm3100 {
namespace {

using namespace std::chrono_literals;
using test::makeEmulator;

const Field3 kField{21'000.0, -4'500.0, 38'000.0};  // [nT] LEO-like magnitude

struct Rig {
    std::unique_ptr<Rm3100Emulator> emu;
    Rm3100 dev;
    std::uint64_t calls{0};
    std::uint64_t errors{0};

    explicit Rig(Rm3100Config cfg = {}, EmulatorConfig ecfg = {}, bool gated = false)
        : emu(makeEmulator(ecfg, test::constantField(kField))),
          dev(*emu, *emu, cfg, gated ? static_cast<bus::PowerGate*>(emu.get()) : nullptr) {}

    DeviceResult<Sample> read() {
        ++calls;
        auto r = dev.read();
        if (!r)
            ++errors;
        return r;
    }
    /// Reads until one succeeds without flags that mark trouble; returns the reads it took.
    int readUntilClean(int limit) {
        for (int i = 1; i <= limit; ++i) {
            auto r = read();
            if (r &&
                (r->flags & (sample_flag::FROM_STATUS_POLL | sample_flag::REGISTER_UPSET)) == 0) {
                return i;
            }
        }
        return -1;
    }
    /// Counter invariant: every read() call is a sample or a counted failure.
    void expectCountersConsistent() const {
        const auto& h = dev.health();
        EXPECT_EQ(h.samples + h.readFailures, calls);
        EXPECT_EQ(h.readFailures, errors);
    }
};

void expectFieldClose(const Sample& s, double gain, double tol_nT) {
    for (std::size_t i = 0; i < 3; ++i) {
        EXPECT_NEAR(s.field_S_nT[i], kField[i], tol_nT) << "axis " << i;
        EXPECT_EQ(s.counts[i], static_cast<std::int32_t>(std::lround(kField[i] / 1000.0 * gain)));
    }
}

TEST(Rm3100, ValidateRejectsOutOfRangeSettings) {
    Rm3100Config c;
    EXPECT_TRUE(validate(c).has_value());
    c.cycleCount = 49;
    auto r = validate(c);
    ASSERT_FALSE(r.has_value());
    EXPECT_NE(r.error().message.find("49"), std::string::npos);
    c = {};
    c.cycleCount = 401;
    EXPECT_FALSE(validate(c).has_value());
    c = {};
    c.tmrc = 0x91;
    EXPECT_FALSE(validate(c).has_value());
    c = {};
    c.maxConsecutiveFailures = 0;
    EXPECT_FALSE(validate(c).has_value());
}

TEST(Rm3100, GainTableFollowsTheDatasheetPoints) {
    EXPECT_DOUBLE_EQ(gainLsbPerUt(50), 20.0);
    EXPECT_DOUBLE_EQ(gainLsbPerUt(100), 38.0);
    EXPECT_DOUBLE_EQ(gainLsbPerUt(200), 75.0);
    EXPECT_NEAR(gainLsbPerUt(400), 0.3671 * 400 + 1.5, 0.2);
    EXPECT_NEAR(static_cast<double>(tmrcPeriod_ns(0x95)) * 1e-9, 1.0 / 75.0, 1e-4);
    EXPECT_NEAR(static_cast<double>(tmrcPeriod_ns(0x9F)) * 1e-9, 13.65, 0.01);
}

TEST(Rm3100, InitProbesSelfTestsAndStartsContinuousMode) {
    Rig rig;
    auto r = rig.dev.init();
    ASSERT_TRUE(r.has_value()) << describe(r.error());
    EXPECT_EQ(rig.dev.state(), DeviceState::RUNNING);
    EXPECT_EQ(rig.dev.health().lastRevid, REVID_EXPECTED);
    EXPECT_EQ(rig.dev.health().bistRuns, 1u);
    EXPECT_EQ(rig.dev.health().lastBist & (bist::STE | bist::OK_MASK), bist::STE | bist::OK_MASK);
    EXPECT_TRUE(rig.emu->continuousRunning());
    EXPECT_EQ(rig.emu->peekRegister(addr(Reg::BIST)) & bist::STE, 0);  // BIST cleared afterwards
    EXPECT_EQ(rig.emu->peekRegister(addr(Reg::TMRC)), TMRC_DEFAULT_WRITE);
}

TEST(Rm3100, ContinuousModeDeliversEdgeTimedSamplesAtTheTmrcRate) {
    Rig rig;
    ASSERT_TRUE(rig.dev.init().has_value());
    std::int64_t last = 0;
    for (int i = 0; i < 200; ++i) {
        auto s = rig.read();
        ASSERT_TRUE(s.has_value()) << describe(s.error());
        EXPECT_EQ(s->flags, 0) << i;
        EXPECT_EQ(s->seq, static_cast<std::uint64_t>(i + 1));
        expectFieldClose(*s, 75.0, 1000.0 / 75.0);
        if (i > 0) {
            EXPECT_EQ(s->sampleTime_ns - last, tmrcPeriod_ns(TMRC_DEFAULT_WRITE));
        }
        last = s->sampleTime_ns;
    }
    const auto& h = rig.dev.health();
    EXPECT_EQ(h.samples, 200u);
    EXPECT_EQ(h.drdyTimeouts, 0u);
    EXPECT_EQ(h.registerUpsets, 0u);
    EXPECT_EQ(h.missedSamples, 0u);
    EXPECT_EQ(rig.emu->stats().overruns, 0u);
    rig.expectCountersConsistent();
}

TEST(Rm3100, EveryCycleCountGivesItsGain) {
    for (std::uint16_t cc : {50, 100, 200, 300, 400}) {
        Rm3100Config cfg;
        cfg.cycleCount = cc;
        Rig rig(cfg);
        ASSERT_TRUE(rig.dev.init().has_value()) << cc;
        EXPECT_DOUBLE_EQ(rig.dev.gain_lsb_per_uT(), gainLsbPerUt(cc));
        for (int i = 0; i < 5; ++i) {
            auto s = rig.read();
            ASSERT_TRUE(s.has_value()) << cc;
            expectFieldClose(*s, gainLsbPerUt(cc), 1000.0 / gainLsbPerUt(cc));
        }
    }
}

TEST(Rm3100, PollModeConvertsOnRequest) {
    Rm3100Config cfg;
    cfg.mode = Mode::POLL;
    Rig rig(cfg);
    ASSERT_TRUE(rig.dev.init().has_value());
    EXPECT_FALSE(rig.emu->continuousRunning());
    for (int i = 0; i < 50; ++i) {
        const std::int64_t t0 = rig.emu->now_ns();
        auto s = rig.read();
        ASSERT_TRUE(s.has_value()) << describe(s.error());
        EXPECT_EQ(s->flags, 0);
        EXPECT_GE(s->sampleTime_ns - t0, 3 * axisConversion_ns(200));
        EXPECT_LT(s->sampleTime_ns - t0, 3 * axisConversion_ns(200) + 100'000);  // + SPI time
        expectFieldClose(*s, 75.0, 14.0);
    }
    EXPECT_EQ(rig.emu->stats().conversions, 50u);
    rig.expectCountersConsistent();
}

TEST(Rm3100, WrongRevidFailsProbeNamingTheDevice) {
    Rig rig;
    EmulatorFaults f;
    f.revid = 0x21;
    rig.emu->setFaults(f);
    auto r = rig.dev.init();
    ASSERT_FALSE(r.has_value());
    EXPECT_EQ(r.error().code, DeviceErrc::WRONG_REVID);
    EXPECT_EQ(r.error().got, 0x21);
    const std::string msg = describe(r.error());
    EXPECT_NE(msg.find("rm3100-emulator"), std::string::npos) << msg;
    EXPECT_NE(msg.find("0x21"), std::string::npos) << msg;
    EXPECT_EQ(toError(r.error()).code, ErrorCode::DEVICE_FAULT);
    EXPECT_EQ(rig.dev.health().reinitFailures, 1u);
}

TEST(Rm3100, FailedSelfTestStopsInit) {
    Rig rig;
    EmulatorFaults f;
    f.bistFailMask = 0x04;
    rig.emu->setFaults(f);
    auto r = rig.dev.init();
    ASSERT_FALSE(r.has_value());
    EXPECT_EQ(r.error().code, DeviceErrc::BIST_FAILED);
    EXPECT_EQ(r.error().got & bist::OK_MASK, bist::XOK | bist::YOK);
    EXPECT_EQ(rig.dev.health().bistFailures, 1u);
}

TEST(Rm3100, StuckDrdyFallsBackToStatusPollingAtTheSampleRate) {
    for (auto mode : {EmulatorFaults::Drdy::STUCK_LOW, EmulatorFaults::Drdy::STUCK_HIGH}) {
        for (Mode m : {Mode::CONTINUOUS, Mode::POLL}) {
            Rm3100Config cfg;
            cfg.mode = m;
            Rig rig(cfg);
            ASSERT_TRUE(rig.dev.init().has_value());
            ASSERT_TRUE(rig.read().has_value());
            EmulatorFaults f;
            f.drdy = mode;
            rig.emu->setFaults(f);
            std::int64_t first = 0;
            std::int64_t last = 0;
            const int n = 60;
            for (int i = 0; i < n; ++i) {
                const std::int64_t t0 = rig.emu->now_ns();
                auto s = rig.read();
                ASSERT_TRUE(s.has_value()) << describe(s.error());
                EXPECT_NE(s->flags & sample_flag::FROM_STATUS_POLL, 0);
                expectFieldClose(*s, 75.0, 14.0);
                // Bounded: one timeout plus the transfers.
                EXPECT_LE(rig.emu->now_ns() - t0, rig.dev.drdyTimeout_ns() + 1'000'000);
                if (i == 10)
                    first = s->sampleTime_ns;
                last = s->sampleTime_ns;
            }
            // One timeout to notice, then STATUS polling keeps the rate (within 2 %).
            EXPECT_EQ(rig.dev.health().drdyTimeouts, 1u);
            EXPECT_EQ(rig.dev.health().statusPollSamples, static_cast<std::uint64_t>(n));
            EXPECT_EQ(rig.dev.health().readFailures, 0u);
            if (m == Mode::CONTINUOUS) {
                const double period = static_cast<double>(last - first) / (n - 11);
                EXPECT_NEAR(period / static_cast<double>(rig.dev.expectedPeriod_ns()), 1.0, 0.02);
                EXPECT_LE(rig.emu->stats().overruns, 2u);
            }
            // The pin comes back: edges resume within two reads.
            rig.emu->setFaults({});
            EXPECT_GT(rig.readUntilClean(3), 0);
            rig.expectCountersConsistent();
        }
    }
}

TEST(Rm3100, RegisterUpsetIsFoundWithinOneCheckRoundAndRepaired) {
    Rig rig;
    ASSERT_TRUE(rig.dev.init().has_value());
    for (std::uint8_t reg : {addr(Reg::CCY_LSB), addr(Reg::TMRC), addr(Reg::HSHAKE),
                             addr(Reg::BIST), addr(Reg::CCZ_MSB)}) {
        const auto before = rig.dev.health().registerUpsets;
        const std::uint8_t mask =
            reg == addr(Reg::HSHAKE) ? hshake::DRC1 : (reg == addr(Reg::BIST) ? bist::STE : 0x04);
        rig.emu->upsetRegister(reg, mask);
        int found = -1;
        for (int i = 1; i <= 12; ++i) {
            auto s = rig.read();
            ASSERT_TRUE(s.has_value() || rig.dev.health().readFailures > 0);
            if (s && (s->flags & sample_flag::REGISTER_UPSET) != 0) {
                found = i;
                break;
            }
        }
        EXPECT_GT(found, 0) << "register " << int(reg);
        EXPECT_LE(found, 10) << "register "
                             << int(reg);  // 9 entries checked round-robin (+1 for a lost edge)
        EXPECT_EQ(rig.dev.health().registerUpsets, before + 1);
        EXPECT_EQ(rig.emu->peekRegister(addr(Reg::CCY_LSB)), 200);
        EXPECT_EQ(rig.emu->peekRegister(addr(Reg::TMRC)), TMRC_DEFAULT_WRITE);
        EXPECT_GT(rig.readUntilClean(3), 0);
    }
    EXPECT_EQ(rig.dev.health().reconfigures, 5u);
    rig.expectCountersConsistent();
}

TEST(Rm3100, StoppedConversionsReinitialiseAfterConsecutiveFailures) {
    // An upset clearing CMM.START stops conversions: reads fail until the re-init restarts them.
    Rm3100Config cfg;
    cfg.maxConsecutiveFailures = 5;
    Rig rig(cfg);
    ASSERT_TRUE(rig.dev.init().has_value());
    ASSERT_TRUE(rig.read().has_value());
    rig.emu->upsetRegister(addr(Reg::CMM), cmm::START);
    const std::int64_t t0 = rig.emu->now_ns();
    int fails = 0;
    int reads = 0;
    for (; reads < 20; ++reads) {
        auto s = rig.read();
        if (s)
            break;
        EXPECT_EQ(s.error().code, DeviceErrc::DRDY_TIMEOUT);
        ++fails;
    }
    EXPECT_EQ(fails, 5);
    EXPECT_EQ(rig.dev.health().reinits, 1u);
    EXPECT_TRUE(rig.emu->continuousRunning());
    // Bounded: 5 timeouts + one back-off + BIST and transfers.
    EXPECT_LE(rig.emu->now_ns() - t0, 7 * rig.dev.drdyTimeout_ns() + 40'000'000);
    rig.expectCountersConsistent();
}

TEST(Rm3100, DeadBusFaultsThenRecoversWhenTheBusComesBack) {
    for (auto dead : {EmulatorFaults::Bus::DEAD_ZEROS, EmulatorFaults::Bus::DEAD_ONES}) {
        Rm3100Config cfg;
        cfg.maxConsecutiveFailures = 4;
        Rig rig(cfg);
        ASSERT_TRUE(rig.dev.init().has_value());
        ASSERT_TRUE(rig.read().has_value());
        EmulatorFaults f;
        f.bus = dead;
        rig.emu->setFaults(f);
        for (int i = 0; i < 40; ++i) {
            (void)rig.read();  // must not crash; samples may pass until the check catches it
        }
        EXPECT_EQ(rig.dev.state(), DeviceState::FAULTED);
        EXPECT_GE(rig.dev.health().readFailures, 4u);
        EXPECT_GE(rig.dev.health().reinitFailures, 1u);
        const std::int64_t t0 = rig.emu->now_ns();
        auto r = rig.read();
        ASSERT_FALSE(r.has_value());
        EXPECT_EQ(r.error().code, DeviceErrc::WRONG_REVID);  // 0x00 or 0xff instead of 0x22
        // Retries are paced (one timeout of back-off per call), not a spin, and bounded.
        const std::int64_t dt = rig.emu->now_ns() - t0;
        EXPECT_GE(dt, rig.dev.drdyTimeout_ns());
        EXPECT_LE(dt, 2 * rig.dev.drdyTimeout_ns() + 1'000'000);
        rig.emu->setFaults({});
        const int n = rig.readUntilClean(3);
        EXPECT_GT(n, 0);
        EXPECT_EQ(rig.dev.state(), DeviceState::RUNNING);
        EXPECT_GE(rig.dev.health().reinits, 1u);
        rig.expectCountersConsistent();
    }
}

TEST(Rm3100, PowerGateIsCycledOnReinit) {
    Rm3100Config cfg;
    cfg.maxConsecutiveFailures = 3;
    Rig rig(cfg, {}, /*gated=*/true);
    ASSERT_TRUE(rig.dev.init().has_value());
    // A register the check does not cover (an alarm limit) stays upset until power is cycled.
    rig.emu->upsetRegister(addr(Reg::ALLX), 0x5A);
    rig.emu->upsetRegister(addr(Reg::CMM), cmm::START);
    for (int i = 0; i < 6; ++i)
        (void)rig.read();
    EXPECT_EQ(rig.dev.health().reinits, 1u);
    EXPECT_EQ(rig.emu->peekRegister(addr(Reg::ALLX)), 0);  // power-on reset happened
    EXPECT_TRUE(rig.read().has_value());
    rig.expectCountersConsistent();
}

TEST(Rm3100, MisoBitFlipsNeverCrashAndTheDriverRecovers) {
    Rig rig;
    ASSERT_TRUE(rig.dev.init().has_value());
    EmulatorFaults f;
    f.misoBitFlipProbability = 2e-3;  // ~1 flipped bit per 6 transfers of 10 bytes
    rig.emu->setFaults(f);
    int ok = 0;
    for (int i = 0; i < 3000; ++i) {
        auto s = rig.read();
        if (s)
            ++ok;
    }
    EXPECT_GT(rig.emu->stats().bitFlips, 100u);
    EXPECT_GT(ok,
              2000);  // flipped data bits are undetectable; flipped read-backs cost a reconfigure
    EXPECT_GT(rig.dev.health().registerUpsets, 0u);
    rig.emu->setFaults({});
    EXPECT_GT(rig.readUntilClean(30), 0);
    for (int i = 0; i < 20; ++i) {
        auto s = rig.read();
        ASSERT_TRUE(s.has_value());
        expectFieldClose(*s, 75.0, 14.0);
    }
    rig.expectCountersConsistent();
}

TEST(Rm3100, PartJitterAndClockErrorCauseNoTimeouts) {
    Rig rig;
    EmulatorFaults f;
    f.periodJitter = 0.07;
    f.clockScale = 1.10;
    rig.emu->setFaults(f);
    ASSERT_TRUE(rig.dev.init().has_value());
    for (int i = 0; i < 500; ++i) {
        auto s = rig.read();
        ASSERT_TRUE(s.has_value());
    }
    EXPECT_EQ(rig.dev.health().drdyTimeouts, 0u);
    EXPECT_EQ(rig.dev.health().readFailures, 0u);
    rig.expectCountersConsistent();
}

TEST(Rm3100, SlowReaderSeesGapsAndCountsMissedSamples) {
    Rig rig;
    ASSERT_TRUE(rig.dev.init().has_value());
    ASSERT_TRUE(rig.read().has_value());
    ASSERT_TRUE(rig.read().has_value());
    rig.emu->advance(10 * tmrcPeriod_ns(TMRC_DEFAULT_WRITE));  // the reader stalls
    auto s = rig.read();
    ASSERT_TRUE(s.has_value());
    // DRDY stayed high through the stall, so the only edge is the stale one from before it: the
    // driver moves the time to the newest conversion on the nominal grid.
    EXPECT_NE(s->flags & sample_flag::GAP, 0);
    EXPECT_NE(s->flags & sample_flag::TIME_ESTIMATED, 0);
    EXPECT_LE(rig.emu->now_ns() - s->sampleTime_ns, tmrcPeriod_ns(TMRC_DEFAULT_WRITE));
    EXPECT_GE(rig.emu->now_ns(), s->sampleTime_ns);
    EXPECT_GE(rig.dev.health().missedSamples, 9u);
    EXPECT_GE(rig.emu->stats().overruns, 9u);
    EXPECT_GT(rig.readUntilClean(3), 0);
    rig.expectCountersConsistent();
}

TEST(Rm3100, SaturatedAxesAreFlaggedAndCounted) {
    auto emu = makeEmulator({}, test::constantField({2e8, 0.0, -2e8}));
    Rm3100 dev(*emu, *emu, Rm3100Config{});
    ASSERT_TRUE(dev.init().has_value());
    auto s = dev.read();
    ASSERT_TRUE(s.has_value());
    EXPECT_NE(s->flags & sample_flag::SATURATED, 0);
    EXPECT_EQ(s->counts[0], COUNTS_MAX);
    EXPECT_EQ(s->counts[2], COUNTS_MIN);
    EXPECT_EQ(dev.health().saturatedSamples, 1u);
}

TEST(Rm3100, NoisyFieldAveragesToTruth) {
    EmulatorConfig ecfg;
    ecfg.noise_nT = 15.0;
    ecfg.seed = 42;
    Rig rig({}, ecfg);
    ASSERT_TRUE(rig.dev.init().has_value());
    std::array<double, 3> sum{};
    const int n = 400;
    for (int i = 0; i < n; ++i) {
        auto s = rig.read();
        ASSERT_TRUE(s.has_value());
        for (std::size_t a = 0; a < 3; ++a)
            sum[a] += s->field_S_nT[a];
    }
    for (std::size_t a = 0; a < 3; ++a)
        EXPECT_NEAR(sum[a] / n, kField[a], 3.0);  // 15/sqrt(400)=0.75
}

TEST(Rm3100, ReadBeforeInitInitialisesFirst) {
    Rig rig;
    auto s = rig.read();
    ASSERT_TRUE(s.has_value());
    EXPECT_EQ(rig.dev.state(), DeviceState::RUNNING);
    EXPECT_EQ(rig.dev.health().reinits, 0u);  // first init is not a re-init
}

TEST(Rm3100, OversizedBurstIsRejectedNotOverflowed) {
    Rig rig;
    std::array<std::uint8_t, Rm3100::MAX_BURST + 1> big{};
    auto r = rig.dev.readRegisters(Reg::MX, big);
    ASSERT_FALSE(r.has_value());
    EXPECT_EQ(r.error().bus.code, bus::BusErrc::INVALID_ARGUMENT);
}

}  // namespace
}  // namespace magcal::rm3100
