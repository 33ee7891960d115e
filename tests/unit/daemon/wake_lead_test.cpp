// SPDX-License-Identifier: Apache-2.0
// WakeLead (daemon/app/wake_lead.hpp): the fixed lead is the cap; the adaptive lead is the 95th
// percentile of the last 128 wake-up latenesses + 10 µs, at most the cap, the cap until 32 have
// been measured. Deterministic values, no clock.
#include <gtest/gtest.h>

#include <cstdint>

#include "app/wake_lead.hpp"

namespace {

using magcal::daemon::WakeLead;

TEST(WakeLead, FixedLeadIsTheCapWhateverTheWakeUps) {
    WakeLead w(200'000, false);
    for (int i = 0; i < 500; ++i) {
        w.onTimedWake(5'000);
    }
    EXPECT_EQ(w.lead_ns(), 200'000);
    EXPECT_EQ(w.samples(), 0U);
    EXPECT_EQ(WakeLead(-5, true).lead_ns(), 0);  // no spin: nothing to adapt
}

TEST(WakeLead, AdaptiveLeadIsTheCapUntilEnoughWakeUpsThenTheirP95PlusMargin) {
    WakeLead w(200'000, true);
    for (int i = 0; i < 31; ++i) {
        w.onTimedWake(40'000);
        EXPECT_EQ(w.lead_ns(), 200'000) << i;
    }
    // 128 wake-ups: 40 µs late except every 20th, 90 µs late (6 or 7 of 128 = 5 %).
    for (int i = 0; i < 128; ++i) {
        w.onTimedWake(i % 20 == 0 ? 90'000 : 40'000);
    }
    const std::int64_t lead = w.lead_ns();
    EXPECT_GE(lead, 40'000 + WakeLead::MARGIN_NS);
    EXPECT_LE(lead, 90'000 + WakeLead::MARGIN_NS);
    // Steady 40 µs: the lead follows down to 50 µs.
    for (int i = 0; i < 128; ++i) {
        w.onTimedWake(40'000);
    }
    EXPECT_EQ(w.lead_ns(), 40'000 + WakeLead::MARGIN_NS);
}

TEST(WakeLead, AdaptiveLeadIsCappedAndEarlyWakeUpsCountAsOnTime) {
    WakeLead w(100'000, true);
    for (int i = 0; i < 256; ++i) {
        w.onTimedWake(300'000);  // later than the cap allows
    }
    EXPECT_EQ(w.lead_ns(), 100'000);
    for (int i = 0; i < 256; ++i) {
        w.onTimedWake(-20'000);  // early: clamped to 0
    }
    EXPECT_EQ(w.lead_ns(), WakeLead::MARGIN_NS);
}

}  // namespace
