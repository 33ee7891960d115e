// SPDX-License-Identifier: Apache-2.0
// daemon/policy: a detected calibration change (Policy::onChangeDetected). Auto: counted, queued
// as CHANGE_DETECTED with mode AUTO, the window in progress ends and the next one waits for the
// settle time, a detection does not open the change bound. Manual and
// frozen: counted and reported only, nothing else changes.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "calib/calib.hpp"
#include "policy/policy.hpp"
#include "synthetic.hpp"

namespace {

using namespace policy_test;

pol::PolicyConfig testConfig(pol::Mode mode) {
    pol::PolicyConfig c;
    c.mode = mode;
    c.holdoutEvery = 5;
    c.minValidationSamples = 100;
    c.requireObservability = false;
    c.changeSettle_s = 3000.0;  // 100 samples of the generator's 30 s
    return c;
}

std::vector<pol::Event> drain(pol::Policy& p) {
    std::vector<pol::Event> out;
    pol::Event e;
    while (p.popEvent(e)) {
        out.push_back(e);
    }
    return out;
}

calib::ChangeEvent alarm(double t) {
    calib::ChangeEvent ev;
    ev.kind = calib::ChangeKind::SPREAD_UP;
    ev.t_unix_s = t;
    ev.onset_unix_s = t - 60.0;
    ev.statistic = 14.0;
    ev.threshold = 12.0;
    return ev;
}

/// Runs `n` samples with `learned` as the learned set; the index of the first ACTIVATED
/// event (or -1) and every event seen.
struct FeedResult {
    long activatedAt{-1};
    std::vector<pol::Event> events;
};
FeedResult feed(pol::Policy& p, Generator& gen, const CalibrationParams& learned, long n,
                long detectAt = -1) {
    FeedResult r;
    for (long i = 0; i < n; ++i) {
        pol::SampleInput in = gen.next();
        in.learned = &learned;
        if (i == detectAt) {
            p.onChangeDetected(alarm(in.obs.t_unix_s));
        }
        p.onSample(in);
        for (const pol::Event& e : drain(p)) {
            if (e.kind == pol::EventKind::ACTIVATED && r.activatedAt < 0) {
                r.activatedAt = i;
            }
            r.events.push_back(e);
        }
    }
    return r;
}

TEST(PolicyChange, AutoCountsReportsAndDelaysTheNextWindowBySettleTime) {
    // Without a detection the truth wins the first window: 100 held-out × 5 = 500 samples.
    pol::Policy plain(testConfig(pol::Mode::AUTO), wrongSet());
    Generator g1(11);
    const FeedResult a = feed(plain, g1, truthSet(), 2000);
    ASSERT_GT(a.activatedAt, 0);
    EXPECT_LE(a.activatedAt, 520);
    // A detection at sample 250 ends the window in progress; the next starts 3000 s (100
    // samples) later, so the activation comes after 350 + 500 samples.
    pol::Policy p(testConfig(pol::Mode::AUTO), wrongSet());
    Generator g2(11);
    const FeedResult b = feed(p, g2, truthSet(), 2000, 250);
    EXPECT_EQ(p.changeDetections(), 1U);
    EXPECT_GT(p.lastChange_unix_s(), 0.0);
    EXPECT_DOUBLE_EQ(p.lastChangeOnset_unix_s(), p.lastChange_unix_s() - 60.0);
    ASSERT_GT(b.activatedAt, 0);
    EXPECT_GE(b.activatedAt, 250 + 100 + 495);
    EXPECT_LE(b.activatedAt, 250 + 100 + 520);
    EXPECT_FALSE(p.relearning());  // the activation ended the re-learning
    bool reported = false;
    for (const pol::Event& e : b.events) {
        if (e.kind == pol::EventKind::CHANGE_DETECTED) {
            reported = true;
            EXPECT_EQ(e.mode, pol::Mode::AUTO);
            const std::string m = e.message.data();
            EXPECT_NE(m.find("spread-up"), std::string::npos) << m;
            EXPECT_NE(m.find("re-learning"), std::string::npos) << m;
        }
    }
    EXPECT_TRUE(reported);
    EXPECT_STREQ(pol::toString(pol::EventKind::CHANGE_DETECTED), "change-detected");
}

TEST(PolicyChange, ManualAndFrozenOnlyReport) {
    for (const pol::Mode mode : {pol::Mode::MANUAL, pol::Mode::FROZEN}) {
        SCOPED_TRACE(pol::toString(mode));
        pol::Policy p(testConfig(mode), wrongSet());
        Generator gen(12);
        const FeedResult r = feed(p, gen, truthSet(), 800, 250);
        EXPECT_EQ(p.changeDetections(), 1U);
        EXPECT_FALSE(p.relearning());
        EXPECT_LT(r.activatedAt, 0);  // nothing is activated without the operator
        int reports = 0;
        bool candidate = false;
        for (const pol::Event& e : r.events) {
            if (e.kind == pol::EventKind::CHANGE_DETECTED) {
                ++reports;
                EXPECT_EQ(e.mode, mode);
                EXPECT_NE(std::string(e.message.data()).find("reported only"), std::string::npos);
            }
            candidate = candidate || e.kind == pol::EventKind::CANDIDATE;
        }
        EXPECT_EQ(reports, 1);
        // Manual: the window was not cut, so the candidate appears on the usual schedule.
        EXPECT_EQ(candidate, mode == pol::Mode::MANUAL);
    }
}

TEST(PolicyChange, ADetectionDoesNotOpenTheChangeBound) {
    // Active = truth + 25 µT on o_x, beyond the 20 µT change bound: after a detection the
    // learned truth is still judged against the set active at the detection and refused,
    // naming o_x (a detection does not open the bounds).
    CalibrationParams active = truthSet();
    active.offset_nT.x() += 25000.0;
    pol::Policy p(testConfig(pol::Mode::AUTO), active);
    Generator gen(13);
    const FeedResult r = feed(p, gen, truthSet(), 1500, 10);
    EXPECT_LT(r.activatedAt, 0);
    EXPECT_TRUE(p.relearning());
    bool blocked = false;
    for (const pol::Event& e : r.events) {
        if (e.kind == pol::EventKind::ACTIVATION_BLOCKED) {
            blocked = true;
            EXPECT_NE(std::string(e.message.data()).find("change of o_x"), std::string::npos)
                << e.message.data();
        }
    }
    EXPECT_TRUE(blocked);
}

}  // namespace
