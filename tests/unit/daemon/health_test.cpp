// SPDX-License-Identifier: Apache-2.0
// sd_notify without systemd (platform-notes §5 "Testing without systemd"): a UNIX datagram
// socket stands in for systemd's notify socket.
#include "app/health.hpp"

#include <cstdlib>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

namespace magcal::daemon {
namespace {

/// A bound AF_UNIX datagram socket with NOTIFY_SOCKET (and optionally WATCHDOG_USEC) pointing
/// at it for the lifetime of the fixture.
class NotifySocket : public ::testing::Test {
protected:
    void SetUp() override {
        char tmpl[] = "/tmp/magcal-notify-XXXXXX";
        ASSERT_NE(::mkdtemp(tmpl), nullptr);
        m_dir = tmpl;
        m_path = m_dir + "/notify.sock";
        m_fd = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
        ASSERT_GE(m_fd, 0);
        sockaddr_un addr{};
        addr.sun_family = AF_UNIX;
        ASSERT_LT(m_path.size(), sizeof addr.sun_path);
        std::copy(m_path.begin(), m_path.end(), addr.sun_path);
        ASSERT_EQ(::bind(m_fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
        timeval tv{1, 0};
        ::setsockopt(m_fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
        ::setenv("NOTIFY_SOCKET", m_path.c_str(), 1);
        ::unsetenv("WATCHDOG_USEC");
        ::unsetenv("WATCHDOG_PID");
    }
    void TearDown() override {
        ::unsetenv("NOTIFY_SOCKET");
        ::unsetenv("WATCHDOG_USEC");
        if (m_fd >= 0) {
            ::close(m_fd);
        }
        ::unlink(m_path.c_str());
        ::rmdir(m_dir.c_str());
    }
    /// Next datagram, or "" after the 1 s timeout.
    std::string receive() {
        char buf[4096];
        const ssize_t n = ::recv(m_fd, buf, sizeof buf, 0);
        return n > 0 ? std::string(buf, static_cast<std::size_t>(n)) : std::string{};
    }
    /// Every datagram already queued.
    std::vector<std::string> drain() {
        std::vector<std::string> out;
        char buf[4096];
        for (;;) {
            const ssize_t n = ::recv(m_fd, buf, sizeof buf, MSG_DONTWAIT);
            if (n <= 0) {
                break;
            }
            out.emplace_back(buf, static_cast<std::size_t>(n));
        }
        return out;
    }

    std::string m_dir;
    std::string m_path;
    int m_fd{-1};
};

TEST_F(NotifySocket, SendsTheProtocolInOrder) {
    Notifier n;
    ASSERT_TRUE(n.enabled());
    EXPECT_EQ(n.watchdogUsec(), 0U);
    ASSERT_TRUE(n.ready("probe ok, BIST ok, DDS up").has_value());
    EXPECT_EQ(receive(), "READY=1\nSTATUS=probe ok, BIST ok, DDS up");
    ASSERT_TRUE(n.status("75.0 Hz, 0 rejects\nsecond line").has_value());
    EXPECT_EQ(receive(), "STATUS=75.0 Hz, 0 rejects second line");  // one line
    ASSERT_TRUE(n.watchdog().has_value());
    EXPECT_EQ(receive(), "WATCHDOG=1");
    ASSERT_TRUE(n.reloading().has_value());
    EXPECT_EQ(receive(), "RELOADING=1");
    ASSERT_TRUE(n.stopping("SIGTERM: saving state").has_value());
    EXPECT_EQ(receive(), "STOPPING=1\nSTATUS=SIGTERM: saving state");
    ASSERT_TRUE(n.failure(19, "no RM3100 on /dev/spidev0.0").has_value());
    EXPECT_EQ(receive(), "ERRNO=19\nSTATUS=no RM3100 on /dev/spidev0.0");
    EXPECT_EQ(n.sent(), 6U);
}

TEST_F(NotifySocket, StatusIsBounded) {
    Notifier n;
    ASSERT_TRUE(n.status(std::string(1000, 'x')).has_value());
    EXPECT_EQ(receive().size(), std::string("STATUS=").size() + 200);
}

TEST_F(NotifySocket, ReadsTheWatchdogInterval) {
    ::setenv("WATCHDOG_USEC", "200000", 1);
    Notifier n;
    EXPECT_EQ(n.watchdogUsec(), 200000U);
    WatchdogPolicy policy(n.watchdogUsec(), 0.5);
    EXPECT_DOUBLE_EQ(policy.petInterval_s(), 0.1);
}

TEST_F(NotifySocket, WatchdogIsPettedOnlyWhileSamplesFlow) {
    ::setenv("WATCHDOG_USEC", "200000", 1);
    Notifier n;
    WatchdogPolicy policy(n.watchdogUsec(), 0.05);
    // 1 s of samples at 100 Hz (simulated time): a pet every 0.1 s, i.e. 10 or 11.
    double t = 1000.0;
    for (int i = 0; i < 100; ++i, t += 0.01) {
        if (policy.onSample(t)) {
            ASSERT_TRUE(n.watchdog().has_value());
        }
    }
    const auto pets = drain();
    EXPECT_GE(pets.size(), 10U);
    EXPECT_LE(pets.size(), 11U);
    for (const auto& p : pets) {
        EXPECT_EQ(p, "WATCHDOG=1");
    }
    EXPECT_TRUE(policy.flowing(t));
    // Samples stop: nothing is sent however long we wait, so systemd will restart us.
    EXPECT_FALSE(policy.flowing(t + 1.0));
    EXPECT_TRUE(drain().empty());
    // Samples resume: the first one pets at once.
    EXPECT_TRUE(policy.onSample(t + 5.0));
}

TEST(Notifier, WithoutNotifySocketEverythingIsANoOp) {
    ::unsetenv("NOTIFY_SOCKET");
    ::unsetenv("WATCHDOG_USEC");
    ::unsetenv("WATCHDOG_PID");
    Notifier n;
    EXPECT_FALSE(n.enabled());
    EXPECT_EQ(n.watchdogUsec(), 0U);
    EXPECT_TRUE(n.ready("x").has_value());
    EXPECT_TRUE(n.watchdog().has_value());
    EXPECT_TRUE(n.stopping("x").has_value());
    EXPECT_EQ(n.sent(), 0U);
}

TEST(Notifier, UnreachableSocketIsAnErrorValue) {
    ::setenv("NOTIFY_SOCKET", "/nonexistent/dir/notify.sock", 1);
    Notifier n;
    auto r = n.ready("x");
    ::unsetenv("NOTIFY_SOCKET");
    ASSERT_FALSE(r.has_value());
    EXPECT_EQ(r.error().code, ErrorCode::IO_ERROR);
    EXPECT_NE(r.error().message.find("sd_notify"), std::string::npos);
}

TEST(WatchdogPolicy, DisabledNeverPets) {
    WatchdogPolicy policy(0, 1.0);
    for (int i = 0; i < 100; ++i) {
        EXPECT_FALSE(policy.onSample(i * 0.1));
    }
    EXPECT_EQ(policy.pets(), 0U);
    EXPECT_TRUE(policy.flowing(9.9));
}

TEST(WatchdogPolicy, PetsAtHalfTheTimeoutAndSurvivesAClockStep) {
    WatchdogPolicy policy(2'000'000, 0.5);  // WatchdogSec=2s
    EXPECT_TRUE(policy.onSample(10.0));
    EXPECT_FALSE(policy.onSample(10.5));
    EXPECT_FALSE(policy.onSample(10.99));
    EXPECT_TRUE(policy.onSample(11.0));
    EXPECT_TRUE(policy.onSample(5.0));  // clock went backwards: resynchronise, keep petting
    EXPECT_FALSE(policy.onSample(5.5));
    EXPECT_TRUE(policy.onSample(6.0));
    EXPECT_EQ(policy.pets(), 4U);
    EXPECT_FALSE(WatchdogPolicy(2'000'000, 0.5).flowing(0.0));  // no sample yet
}

}  // namespace
}  // namespace magcal::daemon
