/// @file dds_roudi_race_test.cpp
/// @brief RouDi vanishing between the liveness check and participant creation (platform-notes
/// §0.3) must not hang: Participant::create returns ErrorCode::TIMEOUT within its bound.
///
/// Stand-in for "RouDi answered the check, then vanished": a fake RouDi, a UNIX datagram socket
/// bound at /tmp/roudi that never answers. The check succeeds (connect works), so shared memory
/// is enabled, and iceoryx's runtime then waits for a registration reply that never comes,
/// exactly as with a RouDi that died after the check. The fake lives in a private /tmp (mount
/// namespace, tmpfs) of a forked child, so no other process on the machine sees it.

#include <gtest/gtest.h>
#include <sched.h>
#include <sys/mount.h>
#include <sys/socket.h>
#include <sys/un.h>

#include <cstring>

#include "dds_test_util.hpp"

namespace magcal::dds {
namespace {

using namespace std::chrono_literals;

constexpr int SKIP_NO_NAMESPACE = 77;

TEST(DdsRoudiRace, RoudiVanishedAfterCheckGivesTimeoutNotHang) {
    if (::geteuid() != 0) {
        GTEST_SKIP() << "needs root for a private /tmp (mount namespace) for the fake RouDi";
    }
    test::Child child([]() -> int {
        if (::unshare(CLONE_NEWNS) != 0 ||
            ::mount(nullptr, "/", nullptr, MS_REC | MS_PRIVATE, nullptr) != 0 ||
            ::mount("tmpfs", "/tmp", "tmpfs", 0, "size=1m") != 0) {
            std::perror("private /tmp");
            std::_Exit(SKIP_NO_NAMESPACE);
        }
        const int fake = ::socket(AF_UNIX, SOCK_DGRAM, 0);
        sockaddr_un addr{};
        addr.sun_family = AF_UNIX;
        std::strncpy(addr.sun_path, "/tmp/roudi", sizeof(addr.sun_path) - 1);
        if (fake < 0 || ::bind(fake, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
            std::perror("fake RouDi");
            std::_Exit(10);
        }
        if (!roudiRunning()) {
            std::_Exit(11);  // the check must see the fake as a live RouDi
        }
        auto o = test::loopbackOptions(test::DOMAIN_BASE + 36, ShmMode::AUTO);
        o.createTimeout = 1500ms;
        const auto t0 = std::chrono::steady_clock::now();
        auto pp = Participant::create(o);
        const auto waited = std::chrono::steady_clock::now() - t0;
        if (pp) {
            std::fprintf(stderr, "created a participant against a RouDi that never answers?\n");
            std::_Exit(12);
        }
        std::fprintf(stderr, "after %lld ms: %s: %s\n",
                     static_cast<long long>(
                         std::chrono::duration_cast<std::chrono::milliseconds>(waited).count()),
                     std::string(toString(pp.error().code)).c_str(), pp.error().message.c_str());
        if (pp.error().code != ErrorCode::TIMEOUT) {
            std::_Exit(13);
        }
        if (pp.error().message.find("RouDi") == std::string::npos) {
            std::_Exit(14);
        }
        if (waited < 1400ms || waited > 5s) {
            std::_Exit(15);  // bounded by createTimeout, not by iceoryx's own waits
        }
        // A Cyclone thread is still blocked in iceoryx's wait for RouDi: leave without exit
        // handlers, as participant.hpp tells callers to.
        std::_Exit(0);
    });
    const int rc = child.wait(15000ms);
    if (rc == SKIP_NO_NAMESPACE) {
        GTEST_SKIP() << "no mount namespace / tmpfs here (container without CAP_SYS_ADMIN)";
    }
    EXPECT_EQ(rc, 0) << "10 fake socket, 11 check missed it, 12 created, 13 wrong code, "
                        "14 message, 15 not bounded by createTimeout, -1 hung";
}

}  // namespace
}  // namespace magcal::dds
