// SPDX-License-Identifier: Apache-2.0
#include "app/signals.hpp"

#include <csignal>

#include <gtest/gtest.h>
#include <unistd.h>

#include "app/lifecycle.hpp"

namespace magcal::daemon {
namespace {

TEST(SignalSet, TermAndIntRequestAStopHupAReload) {
    auto set = SignalSet::create();
    ASSERT_TRUE(set.has_value()) << set.error().message;
    EXPECT_GE(set->fd(), 0);
    SignalEvents none = set->poll();
    EXPECT_EQ(none.count, 0U);
    EXPECT_FALSE(none.stop);

    ASSERT_EQ(::kill(::getpid(), SIGHUP), 0);  // process-directed, as systemd sends it
    SignalEvents ev = set->wait(1000);
    EXPECT_TRUE(ev.reload);
    EXPECT_FALSE(ev.stop);
    EXPECT_EQ(ev.lastSignal, SIGHUP);
    EXPECT_FALSE(set->stopRequested());

    ASSERT_EQ(::kill(::getpid(), SIGTERM), 0);
    ev = set->wait(1000);
    EXPECT_TRUE(ev.stop);
    EXPECT_EQ(ev.lastSignal, SIGTERM);
    EXPECT_TRUE(set->stopRequested());

    ASSERT_EQ(::raise(SIGINT), 0);  // thread-directed
    ev = set->wait(1000);
    EXPECT_TRUE(ev.stop);
    EXPECT_EQ(ev.lastSignal, SIGINT);
}

TEST(SignalSet, WaitTimesOutWithoutASignal) {
    auto set = SignalSet::create();
    ASSERT_TRUE(set.has_value());
    const SignalEvents ev = set->wait(10);
    EXPECT_EQ(ev.count, 0U);
}

TEST(SignalSet, WaitForTakesFractionalSecondsAndReturnsOnASignal) {
    auto set = SignalSet::create();
    ASSERT_TRUE(set) << set.error().message;
    SignalEvents ev = set->waitFor(0.0025);  // sub-millisecond resolution (ppoll)
    EXPECT_FALSE(ev.stop || ev.reload);
    ev = set->waitFor(0.0);  // only polls
    EXPECT_FALSE(ev.stop || ev.reload);
    ASSERT_EQ(::kill(::getpid(), SIGHUP), 0);
    ev = set->waitFor(10.0);  // returns on the signal, long before the timeout
    EXPECT_TRUE(ev.reload);
    EXPECT_FALSE(set->stopRequested());
}

TEST(SignalSet, DestructionRestoresTheMaskAndSwallowsPendingSignals) {
    {
        auto set = SignalSet::create();
        ASSERT_TRUE(set.has_value());
        ASSERT_EQ(::kill(::getpid(), SIGTERM), 0);
        // Not read: the destructor must consume it, or unblocking would kill this process.
    }
    sigset_t current;
    ASSERT_EQ(pthread_sigmask(SIG_SETMASK, nullptr, &current), 0);
    EXPECT_EQ(sigismember(&current, SIGTERM), 0);
    EXPECT_EQ(sigismember(&current, SIGHUP), 0);
}

TEST(SignalSet, MoveKeepsOneOwner) {
    auto set = SignalSet::create();
    ASSERT_TRUE(set.has_value());
    const int fd = set->fd();
    SignalSet moved(std::move(*set));
    EXPECT_EQ(moved.fd(), fd);
    EXPECT_EQ(set->fd(), -1);  // NOLINT(bugprone-use-after-move): checking the moved-from state
    ASSERT_EQ(::kill(::getpid(), SIGHUP), 0);
    EXPECT_TRUE(moved.wait(1000).reload);
}

TEST(Lifecycle, SetsUpInOrderAndTearsDownInReverse) {
    std::vector<std::string> log;
    {
        Lifecycle lc;
        for (const char* name : {"config", "state", "sensor", "dds", "loop"}) {
            lc.add(
                name,
                [&log, name]() -> Result<void> {
                    log.push_back(std::string("up ") + name);
                    return {};
                },
                [&log, name] { log.push_back(std::string("down ") + name); });
        }
        ASSERT_TRUE(lc.start().has_value());
        EXPECT_EQ(lc.up().size(), 5U);
        lc.stop();
        lc.stop();  // idempotent
        EXPECT_TRUE(lc.up().empty());
    }
    EXPECT_EQ(log, (std::vector<std::string>{"up config", "up state", "up sensor", "up dds",
                                             "up loop", "down loop", "down dds", "down sensor",
                                             "down state", "down config"}));
}

TEST(Lifecycle, AFailedStageUndoesTheEarlierOnesAndNamesItself) {
    std::vector<std::string> log;
    std::vector<std::string> observed;
    Lifecycle lc;
    lc.setObserver([&](std::string_view stage, bool up) {
        observed.push_back(std::string(up ? "+" : "-") + std::string(stage));
    });
    lc.add(
        "config",
        [&]() -> Result<void> {
            log.push_back("up config");
            return {};
        },
        [&] { log.push_back("down config"); });
    lc.add(
        "sensor", [&]() -> Result<void> { return fail(ErrorCode::DEVICE_FAULT, "REVID 0x00"); },
        [&] { log.push_back("down sensor (must not run)"); });
    lc.add("dds",
           [&]() -> Result<void> {
               log.push_back("up dds (must not run)");
               return {};
           },
           {});
    auto r = lc.start();
    ASSERT_FALSE(r.has_value());
    EXPECT_EQ(r.error().code, ErrorCode::DEVICE_FAULT);
    EXPECT_EQ(r.error().message, "sensor: REVID 0x00");
    EXPECT_EQ(log, (std::vector<std::string>{"up config", "down config"}));
    EXPECT_EQ(observed, (std::vector<std::string>{"+config", "+sensor", "-config"}));
    EXPECT_TRUE(lc.up().empty());
}

TEST(Lifecycle, DestructorTearsDownWhatIsUp) {
    int downs = 0;
    {
        Lifecycle lc;
        lc.add(
            "a", [] { return Result<void>{}; }, [&] { ++downs; });
        lc.add(
            "b", [] { return Result<void>{}; }, [&] { ++downs; });
        ASSERT_TRUE(lc.start().has_value());
    }
    EXPECT_EQ(downs, 2);
}

}  // namespace
}  // namespace magcal::daemon
