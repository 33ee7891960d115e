// SPDX-License-Identifier: Apache-2.0
#include "app/realtime.hpp"

#include <sched.h>

#include <thread>

#include <gtest/gtest.h>

namespace magcal::daemon {
namespace {

TEST(Realtime, InvalidPrioritiesAndCpusAreRejectedAsValues) {
    for (int p : {0, -5, 100}) {
        auto r = setFifoPriority(p);
        ASSERT_FALSE(r.has_value()) << p;
        EXPECT_EQ(r.error().code, ErrorCode::INVALID_ARGUMENT);
        EXPECT_NE(r.error().message.find(std::to_string(p)), std::string::npos);
    }
    EXPECT_FALSE(pinToCpu(1'000'000).has_value());
    EXPECT_TRUE(pinToCpu(-1).has_value());  // -1 = no pinning
}

TEST(Realtime, FifoPriorityIsAppliedAndRestoredOnAThread) {
    // On its own thread, so the test runner never runs under SCHED_FIFO.
    Result<void> set;
    SchedulingInfo during;
    SchedulingInfo after;
    std::thread t([&] {
        set = setFifoPriority(10);
        during = currentScheduling();
        (void)setNormalScheduling();
        after = currentScheduling();
    });
    t.join();
    if (!set && set.error().code == ErrorCode::UNSUPPORTED) {
        GTEST_SKIP() << "SCHED_FIFO not permitted here: " << set.error().message;
    }
    ASSERT_TRUE(set.has_value()) << set.error().message;
    EXPECT_EQ(during.policy, SCHED_FIFO);
    EXPECT_EQ(during.priority, 10);
    EXPECT_EQ(after.policy, SCHED_OTHER);
}

TEST(Realtime, PinToCpuZero) {
    Result<void> r;
    int cpu = -1;
    std::thread t([&] {
        r = pinToCpu(0);
        cpu = sched_getcpu();
    });
    t.join();
    if (!r && r.error().code == ErrorCode::UNSUPPORTED) {
        GTEST_SKIP() << "affinity not permitted: " << r.error().message;
    }
    ASSERT_TRUE(r.has_value()) << r.error().message;
    EXPECT_EQ(cpu, 0);
}

TEST(Realtime, TimerSlackIsSetPerThreadAndZeroIsRefused) {
    long before = -2;
    long during = -2;
    Result<void> r;
    std::thread t([&] {
        before = currentTimerSlack();
        r = setTimerSlack(1);
        during = currentTimerSlack();
    });
    t.join();
    ASSERT_TRUE(r.has_value()) << r.error().message;
    EXPECT_GT(before, 1);  // the default (50 000 ns unless the parent changed it)
    EXPECT_EQ(during, 1);
    EXPECT_NE(currentTimerSlack(), 1);  // this thread is untouched
    const auto zero = setTimerSlack(0);
    ASSERT_FALSE(zero.has_value());
    EXPECT_NE(zero.error().message.find("0 ns"), std::string::npos) << zero.error().message;
}

TEST(Realtime, LockAndUnlockMemory) {
    auto r = lockMemory();
    if (!r) {
        GTEST_SKIP() << "mlockall not permitted here (RLIMIT_MEMLOCK?): " << r.error().message;
    }
    EXPECT_TRUE(unlockMemory().has_value());
}

}  // namespace
}  // namespace magcal::daemon
