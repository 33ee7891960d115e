// SPDX-License-Identifier: Apache-2.0
// The hardware path's sensor source without hardware: Rm3100Source over the register-level
// emulator in real time, behind EmulatorMonotonicLine (DRDY edges on the real CLOCK_MONOTONIC,
// a timerfd that wakes poll at the edge), and the MonotonicToUtc mapping of edge stamps.
#include <poll.h>
#include <sys/resource.h>
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include <gtest/gtest.h>

#include "app/clock_map.hpp"
#include "app/rm3100_source.hpp"
#include "counting_allocator.hpp"
#include "rm3100/emulator_monotonic_line.hpp"
#include "rm3100/rm3100_emulator.hpp"

namespace magcal::daemon {
namespace {

std::int64_t clockNs(clockid_t id) {
    timespec ts{};
    ::clock_gettime(id, &ts);
    return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

// ---- MonotonicToUtc: the pure arithmetic with made-up numbers ----

TEST(ClockMap, TightestPairTakesTheSmallestBracketAndItsMidpoint) {
    const ClockSample tries[] = {
        {1000, 5'000'000'000, 1600},  // bracket 600
        {2000, 5'000'001'200, 2100},  // bracket 100: the one
        {3000, 5'000'002'000, 3300},  // bracket 300
        {4000, 5'000'003'000, 3900},  // negative: not a bracket
    };
    const ClockPair p = tightestPair(tries);
    EXPECT_EQ(p.bracket_ns, 100);
    EXPECT_EQ(p.mono_ns, 2050);
    EXPECT_EQ(p.real_ns, 5'000'001'200);
    const ClockSample none[] = {{10, 20, 5}};
    EXPECT_LT(tightestPair(none).bracket_ns, 0);
}

TEST(ClockMap, MapsByTheReferencePairAndFollowsAStep) {
    MonotonicToUtc m(5'000'000'000);
    EXPECT_FALSE(m.valid());
    EXPECT_TRUE(m.refreshDue(0));
    m.update(ClockPair{1'000'000'000, 1'800'000'000'000'000'000, 80});
    ASSERT_TRUE(m.valid());
    EXPECT_EQ(m.toUtc_ns(1'000'000'000), 1'800'000'000'000'000'000);
    EXPECT_EQ(m.toUtc_ns(1'250'000'123), 1'800'000'000'250'000'123);
    EXPECT_EQ(m.toUtc_ns(999'999'000), 1'799'999'999'999'999'000);  // edges before the pair too
    EXPECT_FALSE(m.refreshDue(5'999'999'999));
    EXPECT_TRUE(m.refreshDue(6'000'000'000));
    // CLOCK_REALTIME stepped back 2 ms (chrony makestep) before the next pair: followed.
    m.update(ClockPair{6'000'000'000, 1'800'000'004'998'000'000, 90});
    EXPECT_EQ(m.lastOffsetChange_ns(), -2'000'000);
    EXPECT_EQ(m.toUtc_ns(6'000'000'500), 1'800'000'004'998'000'500);
    m.update(ClockPair{7'000'000'000, 0, -1});  // invalid: ignored
    EXPECT_EQ(m.updates(), 2U);
}

TEST(ClockMap, RealClocksMapWithinTheMeasuredBracket) {
    MonotonicToUtc m;
    const std::int64_t bracket = m.refresh(3);
    ASSERT_GE(bracket, 0);
    // Map "now" and compare with CLOCK_REALTIME read right after: the difference is the
    // bracket plus the time between the reads (a sanity bound, not a timing requirement).
    std::int64_t worst = 0;
    for (int i = 0; i < 100; ++i) {
        const ClockSample s = readClocks();
        const std::int64_t mapped = m.toUtc_ns(s.mono0_ns + (s.mono1_ns - s.mono0_ns) / 2);
        worst = std::max(worst, std::abs(mapped - s.real_ns));
    }
    std::printf("clock map: bracket %lld ns, worst |mapped - realtime| %lld ns over 100 reads\n",
                static_cast<long long>(bracket), static_cast<long long>(worst));
    EXPECT_LT(worst, 5'000'000);
}

// ---- EmulatorMonotonicLine + Rm3100Source over the emulated chip in real time ----

/// TMRC 0x93 (300 Hz) at CC = 100 (capped at ~285 Hz): a 3.5 ms period, short tests.
rm3100::Rm3100Config fastConfig() {
    rm3100::Rm3100Config dc;
    dc.mode = rm3100::Mode::CONTINUOUS;
    dc.cycleCount = 100;
    dc.tmrc = 0x93;
    dc.maxConsecutiveFailures = 3;
    return dc;
}

struct EmulatedChip {
    std::unique_ptr<rm3100::Rm3100Emulator> emu;
    std::unique_ptr<rm3100::EmulatorMonotonicLine> line;
    std::unique_ptr<Rm3100Source> source;
};

EmulatedChip makeChip(const rm3100::Rm3100Config& dc = fastConfig()) {
    EmulatedChip c;
    rm3100::EmulatorConfig ec;
    ec.timeMode = rm3100::TimeMode::REAL_TIME;
    ec.noise_nT = 0.0;
    auto emu = rm3100::Rm3100Emulator::create(ec, [](double) -> rm3100::Field3 {
        return {20000.0, -5000.0, 30000.0};
    });
    EXPECT_TRUE(emu.has_value());
    c.emu = std::move(*emu);
    auto line = rm3100::EmulatorMonotonicLine::create(*c.emu);
    EXPECT_TRUE(line.has_value()) << line.error().message;
    c.line = std::move(*line);
    auto src = Rm3100Source::create(*c.line, *c.line, dc, "test emulator");
    EXPECT_TRUE(src.has_value()) << src.error().message;
    if (src) {
        c.source = std::move(*src);
    }
    return c;
}

TEST(EmulatorMonotonicLine, NeedsRealTimeAtSpeedOne) {
    rm3100::EmulatorConfig ec;  // SIMULATED
    auto emu = rm3100::Rm3100Emulator::create(ec, {});
    ASSERT_TRUE(emu.has_value());
    auto line = rm3100::EmulatorMonotonicLine::create(**emu);
    ASSERT_FALSE(line.has_value());
    EXPECT_NE(line.error().message.find("REAL_TIME"), std::string::npos);
}

TEST(EmulatorMonotonicLine, FdWakesPollAtTheEdgeWithAMonotonicStamp) {
    EmulatedChip c = makeChip();
    ASSERT_TRUE(c.source);
    EXPECT_EQ(c.line->clock(), bus::LineClock::MONOTONIC);
    int woken = 0;
    for (int i = 0; i < 20; ++i) {
        pollfd p{c.line->fd(), POLLIN, 0};
        ASSERT_EQ(::poll(&p, 1, 1000), 1) << "no wake-up within 1 s at edge " << i;
        const std::int64_t now = clockNs(CLOCK_MONOTONIC);
        auto e = c.line->waitEdge(std::chrono::nanoseconds(0));
        ASSERT_TRUE(e.has_value());
        if (!e->has_value()) {
            continue;  // woken for a conversion whose edge the driver had already taken
        }
        ++woken;
        EXPECT_LE((*e)->t_ns, now);                    // the edge is in the past...
        EXPECT_LT(now - (*e)->t_ns, 1'000'000'000LL);  // ...on the same clock, not hours off
        // Read the results, which clears DRDY (HSHAKE DRC1), so the next conversion raises
        // a new edge instead of an overrun.
        std::uint8_t mxyz[9];
        ASSERT_TRUE(c.source->device().readRegisters(rm3100::Reg::MX, mxyz).has_value());
    }
    EXPECT_GE(woken, 10);
}

TEST(Rm3100Source, RefusesPollMode) {
    rm3100::Rm3100Config dc = fastConfig();
    dc.mode = rm3100::Mode::POLL;
    rm3100::EmulatorConfig ec;
    ec.timeMode = rm3100::TimeMode::REAL_TIME;
    auto emu = rm3100::Rm3100Emulator::create(ec, {});
    ASSERT_TRUE(emu.has_value());
    auto line = rm3100::EmulatorMonotonicLine::create(**emu);
    ASSERT_TRUE(line.has_value());
    auto src = Rm3100Source::create(**line, **line, dc, "x");
    ASSERT_FALSE(src.has_value());
    EXPECT_NE(src.error().message.find("CONTINUOUS"), std::string::npos);
}

/// Read samples for `seconds` through next() (as magcald's loop does, with 20 ms control slots).
struct RunResult {
    int samples{0};
    int faults{0};
    int idles{0};
    std::int64_t worstLag_ns{0};  ///< max CLOCK_REALTIME at return − mapped sample time
    std::int64_t minLag_ns{INT64_MAX};
    bool increasing{true};
};

RunResult runFor(Rm3100Source& src, double seconds) {
    RunResult r;
    SampleInput in;
    double last = 0.0;
    const auto end = std::chrono::steady_clock::now() +
                     std::chrono::microseconds(static_cast<long>(seconds * 1e6));
    while (std::chrono::steady_clock::now() < end) {
        switch (src.nextWithin(in, 20'000'000, -1)) {
            case Rm3100Source::Next::SAMPLE: {
                const std::int64_t real = clockNs(CLOCK_REALTIME);
                const auto t_ns = static_cast<std::int64_t>(in.t_unix_s * 1e9);
                r.worstLag_ns = std::max(r.worstLag_ns, real - t_ns);
                r.minLag_ns = std::min(r.minLag_ns, real - t_ns);
                r.increasing = r.increasing && in.t_unix_s > last;
                last = in.t_unix_s;
                ++r.samples;
                break;
            }
            case Rm3100Source::Next::SENSOR_FAULT:
                ++r.faults;
                break;
            default:
                ++r.idles;
                break;
        }
    }
    return r;
}

TEST(Rm3100Source, SamplesFlowWithUtcStampsOfTheirEdges) {
    EmulatedChip c = makeChip();
    ASSERT_TRUE(c.source);
    const double period_s = static_cast<double>(c.source->device().expectedPeriod_ns()) * 1e-9;
    const RunResult r = runFor(*c.source, 0.5);
    std::printf(
        "emulated rm3100: %d samples in 0.5 s (period %.2f ms), %d faults, %d idle "
        "returns; realtime at read - mapped edge time: min %.1f us, max %.1f us\n",
        r.samples, period_s * 1e3, r.faults, r.idles, r.minLag_ns * 1e-3, r.worstLag_ns * 1e-3);
    EXPECT_GT(r.samples, static_cast<int>(0.5 * 0.5 / period_s));  // flowing (loose: loaded CI)
    EXPECT_EQ(r.faults, 0);
    EXPECT_TRUE(r.increasing);
    // The sample time is the edge, mapped to UTC: never after the read (beyond the mapping's
    // bracket), and not older than the DRDY timeout (the driver would have re-stamped it).
    EXPECT_GT(r.minLag_ns, -c.source->clockMap().pair().bracket_ns - 1000);
    EXPECT_LT(r.worstLag_ns, c.source->device().drdyTimeout_ns() + 50'000'000);
    EXPECT_EQ(c.source->device().health().drdyTimeouts, 0U);
    // The field comes through the SPI framing and the gain: 20000, -5000, 30000 nT within 1 LSB.
    SampleInput in;
    while (c.source->nextWithin(in, 20'000'000, -1) != Rm3100Source::Next::SAMPLE) {
    }
    EXPECT_NEAR(in.field_S_nT[0], 20000.0, 30.0);
    EXPECT_NEAR(in.field_S_nT[1], -5000.0, 30.0);
    EXPECT_NEAR(in.field_S_nT[2], 30000.0, 30.0);
}

// Spinning before the expected edge (realtime.spin_us) reads the same stream as blocking in
// poll: every sample the driver reads reaches the caller, in order, on its own edge (no DRDY
// timeout, no STATUS-poll sample). That is what this test asserts. Whether an edge is missed
// (the next conversion completing before this thread read the last one) depends on the
// scheduler: a vCPU can be descheduled without this thread seeing an involuntary context
// switch, so it is measured, not asserted: tests/bench/daemon/bench_daemon.cpp
// BM_Rm3100SourceSpinMissedSamples reports the missed samples of the same run beside the
// preemptions.
TEST(Rm3100Source, SpinningBeforeTheExpectedEdgeStillTakesEveryEdge) {
    EmulatedChip c = makeChip();
    ASSERT_TRUE(c.source);
    c.source->setSpin(300'000);  // 0.3 ms of a 3.5 ms period
    EXPECT_EQ(c.source->wakeLead().lead_ns(), 300'000) << "fixed spin: the lead is spin_us";
    // A number of samples, not a time: how many arrive in a given time is the scheduler's.
    constexpr int WANTED = 60;
    SampleInput in;
    int samples = 0;
    int faults = 0;
    bool increasing = true;
    double last = 0.0;
    const auto cap = std::chrono::steady_clock::now() + std::chrono::seconds(20);
    while (samples < WANTED && std::chrono::steady_clock::now() < cap) {
        const auto nx = c.source->nextWithin(in, 20'000'000, -1);
        if (nx == Rm3100Source::Next::SAMPLE) {
            increasing = increasing && in.t_unix_s > last;
            last = in.t_unix_s;
            ++samples;
        } else if (nx == Rm3100Source::Next::SENSOR_FAULT) {
            ++faults;
        }
    }
    const auto& h = c.source->device().health();
    ASSERT_EQ(samples, WANTED) << "samples stopped flowing";
    EXPECT_EQ(faults, 0);
    EXPECT_TRUE(increasing);
    EXPECT_EQ(h.samples, static_cast<std::uint64_t>(samples)) << "every read reached the caller";
    EXPECT_EQ(h.drdyTimeouts, 0U);
    EXPECT_EQ(h.statusPollSamples, 0U) << "every sample came on its edge";
}

TEST(Rm3100Source, StuckDrdyIsCountedAndSamplesContinueByStatusPolling) {
    EmulatedChip c = makeChip();
    ASSERT_TRUE(c.source);
    (void)runFor(*c.source, 0.1);
    rm3100::EmulatorFaults f;
    f.drdy = rm3100::EmulatorFaults::Drdy::STUCK_LOW;
    c.emu->setFaults(f);
    const RunResult stuck = runFor(*c.source, 0.4);
    const auto& h = c.source->device().health();
    EXPECT_GE(h.drdyTimeouts, 1U);
    EXPECT_GT(h.statusPollSamples, 10U);
    EXPECT_GT(stuck.samples, 10);
    EXPECT_TRUE(stuck.increasing);
    c.emu->setFaults(rm3100::EmulatorFaults{});
    const std::uint64_t polled = h.statusPollSamples;
    const RunResult healed = runFor(*c.source, 0.3);
    EXPECT_GT(healed.samples, 10);
    EXPECT_FALSE(c.source->device().statusFallback());  // back on edges
    EXPECT_LT(h.statusPollSamples - polled, static_cast<std::uint64_t>(healed.samples));
}

TEST(Rm3100Source, DeadBusIsCountedReinitialisedAndRecovers) {
    EmulatedChip c = makeChip();
    ASSERT_TRUE(c.source);
    (void)runFor(*c.source, 0.1);
    rm3100::EmulatorFaults f;
    f.bus = rm3100::EmulatorFaults::Bus::DEAD_ZEROS;
    c.emu->setFaults(f);
    const RunResult dead = runFor(*c.source, 0.5);
    const auto& h = c.source->device().health();
    // MISO all zeros decodes as a 0 nT sample until the one-register-per-read check (or the
    // status read) sees the dead chip: at most a few get through.
    EXPECT_LE(dead.samples, 3);
    EXPECT_GE(dead.faults, 3);
    EXPECT_GE(h.reinitFailures, 1U);  // re-init attempted after maxConsecutiveFailures (3)
    c.emu->setFaults(rm3100::EmulatorFaults{});
    const RunResult back = runFor(*c.source, 0.5);
    EXPECT_GT(back.samples, 10);
    EXPECT_GE(h.reinits, 1U);
    EXPECT_EQ(c.source->device().state(), rm3100::DeviceState::RUNNING);
}

TEST(Rm3100Source, NextAllocatesNothingPerSample) {
    EmulatedChip c = makeChip();
    ASSERT_TRUE(c.source);
    (void)runFor(*c.source, 0.05);  // warm up
    SampleInput in;
    int samples = 0;
    std::size_t allocations = 0;
    {
        test::AllocationScope scope;
        for (int i = 0; i < 400 && samples < 100; ++i) {
            if (c.source->nextWithin(in, 20'000'000, -1) == Rm3100Source::Next::SAMPLE) {
                ++samples;
            }
        }
        allocations = scope.allocations();
    }
    EXPECT_GE(samples, 50);
    EXPECT_EQ(allocations, 0U);
}

}  // namespace
}  // namespace magcal::daemon
