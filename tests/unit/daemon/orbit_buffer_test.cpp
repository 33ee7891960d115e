// SPDX-License-Identifier: Apache-2.0
#include "app/orbit_buffer.hpp"

#include <cmath>
#include <limits>
#include <vector>

#include <gtest/gtest.h>

#include "counting_allocator.hpp"

namespace magcal::daemon {
namespace {

constexpr double MU = 3.986004418e14;
constexpr double R_M = 6'878'137.0;  // ~500 km altitude
constexpr double INC = 97.4 * 3.14159265358979323846 / 180.0;
constexpr double OMEGA_E = 7.292115e-5;
constexpr double T0 = 1'797'206'400.0;  // 2026-12-14T00:00:00Z
const double N_RAD_S = std::sqrt(MU / (R_M * R_M * R_M));
const double NAN_D = std::numeric_limits<double>::quiet_NaN();

/// Exact circular Keplerian orbit in an inertial frame.
OrbitState truthInertial(double t, OrbitFrame frame = OrbitFrame::GCRS) {
    const double u = N_RAD_S * (t - T0);
    const double v = R_M * N_RAD_S;
    OrbitState s;
    s.t_unix_s = t;
    s.frame = frame;
    s.pos_m = {R_M * std::cos(u), R_M * std::sin(u) * std::cos(INC),
               R_M * std::sin(u) * std::sin(INC)};
    s.vel_m_s = {-v * std::sin(u), v * std::cos(u) * std::cos(INC),
                 v * std::cos(u) * std::sin(INC)};
    return s;
}

/// The same orbit seen in a frame rotating with the Earth (ITRS, no precession or polar motion).
OrbitState truthRotating(double t) {
    const OrbitState i = truthInertial(t);
    const double th = OMEGA_E * (t - T0);
    const double c = std::cos(th);
    const double s = std::sin(th);
    // v_rot = R(-θ)(v - ω×r), ω×r = (-Ω y, Ω x, 0)
    const std::array<double, 3> vr = {i.vel_m_s[0] + OMEGA_E * i.pos_m[1],
                                      i.vel_m_s[1] - OMEGA_E * i.pos_m[0], i.vel_m_s[2]};
    OrbitState out;
    out.t_unix_s = t;
    out.frame = OrbitFrame::ITRS;
    out.pos_m = {c * i.pos_m[0] + s * i.pos_m[1], -s * i.pos_m[0] + c * i.pos_m[1], i.pos_m[2]};
    out.vel_m_s = {c * vr[0] + s * vr[1], -s * vr[0] + c * vr[1], vr[2]};
    return out;
}

double dist(const std::array<double, 3>& a, const std::array<double, 3>& b) {
    return std::hypot(a[0] - b[0], a[1] - b[1], a[2] - b[2]);
}

TEST(OrbitBuffer, HermiteInterpolationIsMillimetreAccurateAt10sSpacing) {
    OrbitBuffer buf(64, 10.0, 120.0);
    for (int k = 0; k <= 20; ++k) {
        ASSERT_EQ(buf.push(truthInertial(T0 + 10.0 * k)), PushStatus::ACCEPTED);
    }
    double worstPos = 0;
    double worstVel = 0;
    for (double t = T0; t < T0 + 200.0; t += 0.37) {
        OrbitState s;
        ASSERT_EQ(buf.at(t, s), OrbitStatus::INTERPOLATED) << t - T0;
        const OrbitState truth = truthInertial(t);
        worstPos = std::max(worstPos, dist(s.pos_m, truth.pos_m));
        worstVel = std::max(worstVel, dist(s.vel_m_s, truth.vel_m_s));
        EXPECT_EQ(s.t_unix_s, t);
    }
    EXPECT_LT(worstPos, 0.002) << "m";
    EXPECT_LT(worstVel, 0.001) << "m/s";
    EXPECT_GT(worstPos, 0.0);  // it really interpolated
}

TEST(OrbitBuffer, LinearInterpolationWouldBeFarWorse) {
    // Guards the test above: at 10 s spacing chord error is ~ r(nΔt)²/8 ≈ 1 km... so a linear
    // implementation could not pass the millimetre bound.
    const OrbitState a = truthInertial(T0);
    const OrbitState b = truthInertial(T0 + 10.0);
    std::array<double, 3> mid{};
    for (std::size_t k = 0; k < 3; ++k) {
        mid[k] = 0.5 * (a.pos_m[k] + b.pos_m[k]);
    }
    EXPECT_GT(dist(mid, truthInertial(T0 + 5.0).pos_m), 1.0);
    EXPECT_LT(dist(hermite(a, b, T0 + 5.0).pos_m, truthInertial(T0 + 5.0).pos_m), 0.002);
}

TEST(OrbitBuffer, ExtrapolatesBeyondTheNewestStateUpToTheStalenessLimit) {
    OrbitBuffer buf(16, 10.0, 120.0);
    buf.push(truthInertial(T0));
    buf.push(truthInertial(T0 + 1.0));
    OrbitState s;
    ASSERT_EQ(buf.at(T0 + 1.0 + 9.9, s), OrbitStatus::EXTRAPOLATED);
    EXPECT_LT(dist(s.pos_m, truthInertial(T0 + 10.9).pos_m), 0.05);
    EXPECT_LT(dist(s.vel_m_s, truthInertial(T0 + 10.9).vel_m_s), 0.01);
    ASSERT_EQ(buf.at(T0 + 1.0 + 0.01, s), OrbitStatus::EXTRAPOLATED);
    EXPECT_LT(dist(s.pos_m, truthInertial(T0 + 1.01).pos_m), 1e-3);
    EXPECT_EQ(buf.at(T0 + 1.0 + 10.1, s), OrbitStatus::STALE);
    EXPECT_EQ(toString(OrbitStatus::STALE), "position stale");
}

TEST(OrbitBuffer, ExtrapolationInItrsIncludesTheRotatingFrameTerms) {
    OrbitBuffer buf(16, 30.0, 120.0);
    ASSERT_EQ(buf.push(truthRotating(T0)), PushStatus::ACCEPTED);
    OrbitState s;
    ASSERT_EQ(buf.at(T0 + 10.0, s), OrbitStatus::EXTRAPOLATED);
    const OrbitState truth = truthRotating(T0 + 10.0);
    EXPECT_LT(dist(s.pos_m, truth.pos_m), 0.05);
    // Treating the ITRS state as inertial would be off by the Coriolis and centrifugal drift.
    OrbitState wrongFrame = truthRotating(T0);
    wrongFrame.frame = OrbitFrame::GCRS;
    EXPECT_GT(dist(extrapolate(wrongFrame, T0 + 10.0).pos_m, truth.pos_m), 5.0);
    // Interpolation in ITRS is also accurate.
    for (int k = 1; k <= 6; ++k) {
        buf.push(truthRotating(T0 + 10.0 * k));
    }
    ASSERT_EQ(buf.at(T0 + 25.0, s), OrbitStatus::INTERPOLATED);
    EXPECT_LT(dist(s.pos_m, truthRotating(T0 + 25.0).pos_m), 0.01);
}

TEST(OrbitBuffer, ReasonCodesForEveryUnusableQuery) {
    OrbitBuffer buf(16, 10.0, 60.0);
    OrbitState s;
    s.t_unix_s = -1;
    EXPECT_EQ(buf.at(T0, s), OrbitStatus::MISSING);
    EXPECT_EQ(s.t_unix_s, -1);  // untouched
    buf.push(truthInertial(T0));
    buf.push(truthInertial(T0 + 100.0));  // a gap of 100 s > 60 s
    EXPECT_EQ(buf.at(T0 + 50.0, s), OrbitStatus::GAP);
    EXPECT_EQ(buf.at(NAN_D, s), OrbitStatus::BAD_TIME);
    EXPECT_EQ(buf.at(std::numeric_limits<double>::infinity(), s), OrbitStatus::BAD_TIME);
    EXPECT_EQ(buf.at(T0 - 10.5, s), OrbitStatus::NOT_COVERED);
    EXPECT_EQ(buf.at(T0 - 5.0, s), OrbitStatus::EXTRAPOLATED);  // just before the oldest
    EXPECT_TRUE(usable(OrbitStatus::EXTRAPOLATED));
    EXPECT_FALSE(usable(OrbitStatus::GAP));
}

TEST(OrbitBuffer, ExactStoredTimeReturnsTheStoredState) {
    OrbitBuffer buf(16, 10.0, 60.0);
    for (int k = 0; k < 5; ++k) {
        buf.push(truthInertial(T0 + 10.0 * k));
    }
    OrbitState s;
    ASSERT_EQ(buf.at(T0 + 20.0, s), OrbitStatus::INTERPOLATED);
    EXPECT_EQ(s.pos_m, truthInertial(T0 + 20.0).pos_m);
    ASSERT_EQ(buf.at(T0 + 40.0, s), OrbitStatus::INTERPOLATED);
    EXPECT_EQ(s.vel_m_s, truthInertial(T0 + 40.0).vel_m_s);
}

TEST(OrbitBuffer, RejectsNonFiniteStates) {
    OrbitBuffer buf(16, 10.0, 60.0);
    OrbitState bad = truthInertial(T0);
    bad.pos_m[1] = NAN_D;
    EXPECT_EQ(buf.push(bad), PushStatus::NON_FINITE);
    bad = truthInertial(T0);
    bad.vel_m_s[2] = std::numeric_limits<double>::infinity();
    EXPECT_EQ(buf.push(bad), PushStatus::NON_FINITE);
    bad = truthInertial(T0);
    bad.t_unix_s = NAN_D;
    EXPECT_EQ(buf.push(bad), PushStatus::NON_FINITE);
    EXPECT_EQ(buf.size(), 0U);
    EXPECT_EQ(buf.counters().rejectedNonFinite, 3U);
}

TEST(OrbitBuffer, TimeGoingBackwardsIsRejectedThenTreatedAsASourceRestart) {
    OrbitBuffer buf(16, 10.0, 60.0);
    for (int k = 0; k < 5; ++k) {
        buf.push(truthInertial(T0 + 10.0 * k));
    }
    // An isolated late (older) state is rejected and does not disturb the buffer.
    EXPECT_EQ(buf.push(truthInertial(T0 + 5.0)), PushStatus::TIME_BACKWARDS);
    EXPECT_EQ(buf.push(truthInertial(T0 + 50.0)), PushStatus::ACCEPTED);
    EXPECT_EQ(buf.size(), 6U);
    // A persistent backwards jump (source restarted at an earlier epoch) resets the buffer on
    // the third consecutive backwards state.
    EXPECT_EQ(buf.push(truthInertial(T0 - 1000.0)), PushStatus::TIME_BACKWARDS);
    EXPECT_EQ(buf.push(truthInertial(T0 - 999.0)), PushStatus::TIME_BACKWARDS);
    EXPECT_EQ(buf.push(truthInertial(T0 - 998.0)), PushStatus::RESET);
    EXPECT_EQ(buf.size(), 1U);
    EXPECT_EQ(buf.newest().t_unix_s, T0 - 998.0);
    EXPECT_EQ(buf.push(truthInertial(T0 - 997.0)), PushStatus::ACCEPTED);
    EXPECT_EQ(buf.counters().rejectedBackwards, 3U);
    EXPECT_EQ(buf.counters().resets, 1U);
    OrbitState s;
    EXPECT_EQ(buf.at(T0 - 997.5, s), OrbitStatus::INTERPOLATED);
}

TEST(OrbitBuffer, SameTimeReplacesAndFrameChangeClears) {
    OrbitBuffer buf(16, 10.0, 60.0);
    buf.push(truthInertial(T0));
    buf.push(truthInertial(T0 + 10.0));
    OrbitState corrected = truthInertial(T0 + 10.0);
    corrected.pos_m[0] += 3.0;
    EXPECT_EQ(buf.push(corrected), PushStatus::REPLACED);
    EXPECT_EQ(buf.size(), 2U);
    EXPECT_EQ(buf.newest().pos_m[0], corrected.pos_m[0]);
    EXPECT_EQ(buf.push(truthRotating(T0 + 20.0)), PushStatus::FRAME_CHANGED);
    EXPECT_EQ(buf.size(), 1U);
    EXPECT_EQ(buf.newest().frame, OrbitFrame::ITRS);
}

TEST(OrbitBuffer, RingKeepsTheNewestCapacityStates) {
    OrbitBuffer buf(8, 10.0, 60.0);
    for (int k = 0; k < 20; ++k) {
        buf.push(truthInertial(T0 + 10.0 * k));
    }
    EXPECT_EQ(buf.size(), 8U);
    EXPECT_EQ(buf.oldest().t_unix_s, T0 + 120.0);
    EXPECT_EQ(buf.newest().t_unix_s, T0 + 190.0);
    OrbitState s;
    EXPECT_EQ(buf.at(T0 + 100.0, s), OrbitStatus::NOT_COVERED);
    for (double t = T0 + 120.0; t <= T0 + 190.0; t += 3.3) {
        ASSERT_EQ(buf.at(t, s), OrbitStatus::INTERPOLATED);
        EXPECT_LT(dist(s.pos_m, truthInertial(t).pos_m), 0.002);
    }
}

TEST(OrbitBuffer, PushAndQueryAllocateNothing) {
    OrbitBuffer buf(64, 10.0, 120.0);
    std::vector<OrbitState> states;
    for (int k = 0; k < 500; ++k) {
        states.push_back(truthInertial(T0 + 1.0 * k));
    }
    {
        // The counter works: a vector growth inside a scope is seen.
        magcal::test::AllocationScope probe;
        std::vector<int> v(3);
        EXPECT_GE(probe.allocations(), 1U);
    }
    magcal::test::AllocationScope scope;
    double sum = 0;
    for (const auto& st : states) {
        buf.push(st);
        OrbitState out;
        for (double dt : {-3.5, -0.5, 0.0, 0.3, 5.0, 20.0}) {
            if (usable(buf.at(st.t_unix_s + dt, out))) {
                sum += out.pos_m[0];
            }
        }
    }
    HousekeepingHolder hk(5.0);
    HousekeepingSample sample;
    for (int k = 0; k < 100; ++k) {
        sample.t_unix_s = T0 + k;
        hk.update(sample);
        HousekeepingSample out;
        (void)hk.get(T0 + k + 0.5, out);
    }
    EXPECT_EQ(scope.allocations(), 0U);
    EXPECT_NE(sum, 0.0);
}

TEST(LatestValue, FreshStaleMissingAndOrdering) {
    LatestValue<double> v(2.0);
    double out = -1;
    EXPECT_EQ(v.get(100.0, out), LatestStatus::MISSING);
    EXPECT_EQ(out, -1);
    EXPECT_TRUE(v.update(5.0, 100.0));
    EXPECT_EQ(v.get(101.0, out), LatestStatus::FRESH);
    EXPECT_EQ(out, 5.0);
    EXPECT_EQ(v.get(102.5, out), LatestStatus::STALE);
    EXPECT_EQ(out, 5.0);                // the stale value is still handed out, flagged
    EXPECT_FALSE(v.update(6.0, 99.0));  // older than held: rejected
    EXPECT_FALSE(v.update(6.0, NAN_D));
    EXPECT_EQ(v.rejected(), 2U);
    EXPECT_TRUE(v.update(7.0, 103.0));
    EXPECT_EQ(v.get(103.0, out), LatestStatus::FRESH);
    EXPECT_EQ(out, 7.0);
}

TEST(HousekeepingHolder, RejectsNaNOnlyInChannelsMarkedValid) {
    HousekeepingHolder hk(5.0);
    HousekeepingSample s;
    s.t_unix_s = T0;
    s.payloadCurrent_A = 0.8;
    s.aux[2] = NAN_D;   // channel 9, not marked valid: fine
    s.validMask = 0b1;  // payload current valid
    EXPECT_TRUE(hk.update(s));
    EXPECT_EQ(channelValue(s, 1), 0.8);
    EXPECT_TRUE(channelValid(s, 1));
    EXPECT_FALSE(channelValid(s, 9));
    s.t_unix_s = T0 + 1;
    s.validMask |= 1U << 8;  // now aux[2] claims to be valid but is NaN
    EXPECT_FALSE(hk.update(s));
    EXPECT_EQ(hk.rejectedNonFinite(), 1U);
    s.aux[2] = 1.0;
    s.mtqDipole_B_Am2[1] = 0.2;
    EXPECT_TRUE(hk.update(s));
    EXPECT_EQ(channelValue(s, 4), 0.2);
    EXPECT_EQ(channelValue(s, 9), 1.0);
    EXPECT_TRUE(std::isnan(channelValue(s, 0)));
    HousekeepingSample out;
    EXPECT_EQ(hk.get(T0 + 3, out), LatestStatus::FRESH);
    EXPECT_EQ(out.aux[2], 1.0);
    EXPECT_EQ(hk.get(T0 + 7, out), LatestStatus::STALE);
    s.t_unix_s = T0;  // out of order
    EXPECT_FALSE(hk.update(s));
    EXPECT_EQ(hk.rejectedOutOfOrder(), 1U);
}

}  // namespace
}  // namespace magcal::daemon
