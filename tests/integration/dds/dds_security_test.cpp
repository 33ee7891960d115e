/// @file dds_security_test.cpp
/// @brief DDS Security (authentication + access control) with the project's governance and
/// permissions (systemd/security/) and a test CA made by tools/dds/make-test-ca.sh:
/// only the operator may publish commands, only magcald params/status; unauthorised and
/// unauthenticated participants can neither publish commands nor read.

#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <thread>

#include "dds/reader.hpp"
#include "dds/writer.hpp"
#include "dds_test_util.hpp"

namespace magcal::dds {
namespace {

using namespace std::chrono_literals;
using test::Child;

#define CHILD_CHECK(cond, code)                                                 \
    do {                                                                        \
        if (!(cond)) {                                                          \
            std::fprintf(stderr, "child check failed (%d): %s\n", code, #cond); \
            return code;                                                        \
        }                                                                       \
    } while (0)

constexpr unsigned long long COMMAND_ID = 0x5EC0001ULL;

class DdsSecurity : public ::testing::Test {
protected:
    static void SetUpTestSuite() {
        s_dir = std::filesystem::temp_directory_path() /
                ("magcal-dds-ca-" + std::to_string(::getpid()));
        const std::string cmd = std::string(MAGCAL_SOURCE_DIR) + "/tools/dds/make-test-ca.sh " +
                                s_dir.string() + " >/dev/null";
        s_ok = std::system(cmd.c_str()) == 0;
    }
    static void TearDownTestSuite() {
        std::error_code ec;
        std::filesystem::remove_all(s_dir, ec);
    }
    void SetUp() override {
        if (!s_ok) {
            GTEST_SKIP() << "tools/dds/make-test-ca.sh failed (openssl missing?)";
        }
    }
    static ParticipantOptions as(const std::string& identity, std::uint32_t domain) {
        auto o = test::loopbackOptions(domain);
        const auto f = [](const std::string& name) { return (s_dir / name).string(); };
        o.security.identityCa = f("ca.pem");
        o.security.permissionsCa = f("ca.pem");
        o.security.identityCertificate = f(identity + ".pem");
        o.security.privateKey = f(identity + "_key.pem");
        o.security.governance = f("governance.p7s");
        o.security.permissions = f("permissions.p7s");
        return o;
    }
    static inline std::filesystem::path s_dir;
    static inline bool s_ok = false;
};

/// magcald: publishes status (transient local) and counts commands for `listen`.
/// Exit 0 when the number of commands with COMMAND_ID received equals `expected`.
int daemonChild(std::uint32_t domain, int expected, std::chrono::milliseconds listen,
                const ParticipantOptions& o) {
    auto pp = Participant::create(o);
    CHILD_CHECK(pp, 10);
    CHILD_CHECK(pp->secured(), 11);
    auto ws = Writer<magcal_Status>::create(*pp);
    CHILD_CHECK(ws, 12);
    magcal_Status st{};
    st.sensor_id = 1;
    st.active_param_version = 77;
    CHILD_CHECK(ws->write(st).ok(), 13);
    auto rc = Reader<magcal_Command>::create(*pp);
    CHILD_CHECK(rc, 14);
    int got = 0;
    const auto deadline = std::chrono::steady_clock::now() + listen;
    while (std::chrono::steady_clock::now() < deadline) {
        (void)rc->waitForData(100ms);
        got += rc->take([&](const magcal_Command& c, const dds_sample_info_t&) { (void)c; }) > 0
                   ? 1
                   : 0;
        if (expected > 0 && got >= expected) {
            // Stay up a little: the peer may still be fetching the transient-local status,
            // which leaves with this participant.
            std::this_thread::sleep_for(1500ms);
            break;
        }
    }
    (void)domain;
    std::fprintf(stderr, "daemon: %d command(s) received\n", got);
    CHILD_CHECK(got == expected, 15);
    return 0;
}

TEST_F(DdsSecurity, OperatorCommandReachesDaemonAndOperatorReadsStatus) {
    const std::uint32_t domain = test::DOMAIN_BASE + 20;
    const auto daemonOpts = as("magcald", domain);
    Child daemon([&] { return daemonChild(domain, 1, 8000ms, daemonOpts); });
    const auto operatorOpts = as("operator", domain);
    Child op([&] {
        auto pp = Participant::create(operatorOpts);
        CHILD_CHECK(pp, 20);
        auto rs = Reader<magcal_Status>::create(*pp);
        CHILD_CHECK(rs, 21);
        auto wc = Writer<magcal_Command>::create(*pp);
        CHILD_CHECK(wc, 22);
        CHILD_CHECK(wc->waitForReaders(1, 6000ms), 23);
        magcal_Command c{};
        c.command_id = COMMAND_ID;
        c.kind = magcal_COMMAND_SAVE;
        CHILD_CHECK(wc->write(c).ok(), 24);
        unsigned long long version = 0;
        const auto deadline = std::chrono::steady_clock::now() + 4s;
        while (version == 0 && std::chrono::steady_clock::now() < deadline) {
            (void)rs->waitForData(100ms);
            rs->take([&](const magcal_Status& s, const dds_sample_info_t&) {
                version = s.active_param_version;
            });
        }
        CHILD_CHECK(version == 77, 25);
        std::this_thread::sleep_for(300ms);  // let the reliable command be acknowledged
        return 0;
    });
    EXPECT_EQ(op.wait(12s), 0);
    EXPECT_EQ(daemon.wait(12s), 0);
}

TEST_F(DdsSecurity, ObserverMayReadStatusButNeitherPublishNorReadCommands) {
    const auto o = as("observer", test::DOMAIN_BASE + 21);
    Child observer([&] {
        auto pp = Participant::create(o);
        CHILD_CHECK(pp, 30);
        auto wc = Writer<magcal_Command>::create(*pp);
        CHILD_CHECK(!wc, 31);
        std::fprintf(stderr, "observer writer: %s\n", wc.error().message.c_str());
        CHILD_CHECK(wc.error().message.find("Not Allowed By Security") != std::string::npos, 32);
        auto rc = Reader<magcal_Command>::create(*pp);
        CHILD_CHECK(!rc, 33);
        auto wp = Writer<magcal_CalibrationParams>::create(*pp);
        CHILD_CHECK(!wp, 34);  // only magcald publishes params
        auto rs = Reader<magcal_Status>::create(*pp);
        CHILD_CHECK(rs, 35);  // positive control: the grant works at all
        return 0;
    });
    EXPECT_EQ(observer.wait(10s), 0);
    // And the operator may not publish status (only the daemon's identity may).
    const auto op = as("operator", test::DOMAIN_BASE + 21);
    Child opChild([&] {
        auto pp = Participant::create(op);
        CHILD_CHECK(pp, 36);
        CHILD_CHECK(!Writer<magcal_Status>::create(*pp), 37);
        CHILD_CHECK(!Writer<magcal_CalibrationParams>::create(*pp), 38);
        return 0;
    });
    EXPECT_EQ(opChild.wait(10s), 0);
}

TEST_F(DdsSecurity, CertificateWithoutGrantCannotPublishCommands) {
    const auto o = as("intruder", test::DOMAIN_BASE + 22);
    Child intruder([&] {
        auto pp = Participant::create(o);
        if (!pp) {  // join access control may refuse the participant outright
            std::fprintf(stderr, "intruder refused: %s\n", pp.error().message.c_str());
            return 0;
        }
        CHILD_CHECK(!Writer<magcal_Command>::create(*pp), 40);
        CHILD_CHECK(!Reader<magcal_Status>::create(*pp), 41);
        return 0;
    });
    EXPECT_EQ(intruder.wait(10s), 0);
}

TEST_F(DdsSecurity, UnauthenticatedParticipantIsIgnoredAndReadsNothing) {
    const std::uint32_t domain = test::DOMAIN_BASE + 23;
    const auto daemonOpts = as("magcald", domain);
    Child daemon([&] { return daemonChild(domain, 0, 3500ms, daemonOpts); });
    Child plain([&] {
        auto pp = Participant::create(test::loopbackOptions(domain));
        CHILD_CHECK(pp && !pp->secured(), 50);
        auto wc = Writer<magcal_Command>::create(*pp);  // allowed locally: no security here
        CHILD_CHECK(wc, 51);
        auto rs = Reader<magcal_Status>::create(*pp);
        CHILD_CHECK(rs, 52);
        int statuses = 0;
        for (int i = 0; i < 20; ++i) {
            magcal_Command c{};
            c.command_id = COMMAND_ID + static_cast<unsigned long long>(i);
            (void)wc->write(c);
            (void)rs->waitForData(150ms);
            statuses += rs->take([](const magcal_Status&, const dds_sample_info_t&) {});
        }
        std::fprintf(stderr, "unauthenticated: matched %d reader(s), %d status sample(s)\n",
                     wc->matchedReaders(), statuses);
        CHILD_CHECK(wc->matchedReaders() == 0, 53);
        CHILD_CHECK(statuses == 0, 54);
        return 0;
    });
    EXPECT_EQ(plain.wait(10s), 0);
    EXPECT_EQ(daemon.wait(10s), 0);
}

}  // namespace
}  // namespace magcal::dds
