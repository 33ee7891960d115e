/// @file dds_cli_test.cpp
/// @brief `magcal echo`, `magcal params` and `magcal command` against a fake daemon (a child
/// that answers commands, and publishes params and status), on an isolated loopback domain.

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <thread>
#include <vector>

#include "dds/names.hpp"
#include "dds/reader.hpp"
#include "dds/writer.hpp"
#include "dds_test_util.hpp"

namespace magcal::dds {
namespace {

using namespace std::chrono_literals;
using test::Child;

constexpr std::uint32_t DOMAIN = test::DOMAIN_BASE + 40;

struct CliResult {
    int code{-1};
    std::string out;
};

/// Run the magcal binary (stdout and stderr into out) with CYCLONEDDS_URI set to the loopback
/// configuration; bounded.
CliResult runCli(const std::vector<std::string>& args, std::chrono::milliseconds timeout = 15s) {
    int pipefd[2];
    if (::pipe(pipefd) != 0) {
        return {};
    }
    std::fflush(nullptr);
    const pid_t pid = ::fork();
    if (pid == 0) {
        ::dup2(pipefd[1], 1);
        ::dup2(pipefd[1], 2);  // out holds both streams, as an operator's terminal shows them
        ::close(pipefd[0]);
        ::close(pipefd[1]);
        ::setenv("CYCLONEDDS_URI", test::loopbackConfig().c_str(), 1);
        std::vector<char*> argv;
        const std::string exe = std::string(MAGCAL_BINARY_DIR) + "/tools/magcal";
        argv.push_back(const_cast<char*>(exe.c_str()));
        for (const auto& a : args) {
            argv.push_back(const_cast<char*>(a.c_str()));
        }
        argv.push_back(nullptr);
        ::execv(exe.c_str(), argv.data());
        ::_exit(127);
    }
    ::close(pipefd[1]);
    CliResult r;
    char buf[4096];
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    ::fcntl(pipefd[0], F_SETFL, O_NONBLOCK);
    int st = 0;
    bool exited = false;
    while (std::chrono::steady_clock::now() < deadline) {
        const ssize_t n = ::read(pipefd[0], buf, sizeof buf);
        if (n > 0) {
            r.out.append(buf, static_cast<std::size_t>(n));
            continue;
        }
        if (!exited && ::waitpid(pid, &st, WNOHANG) == pid) {
            exited = true;
        }
        if (exited && n <= 0) {
            break;
        }
        std::this_thread::sleep_for(5ms);
    }
    ::close(pipefd[0]);
    if (!exited) {
        ::kill(pid, SIGKILL);
        ::waitpid(pid, &st, 0);
        return r;
    }
    r.code = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
    return r;
}

volatile std::sig_atomic_t g_stop = 0;
extern "C" void onStop(int) {
    g_stop = 1;
}

/// The fake daemon: params for sensors 0 and 5 and a status (transient local); answers every
/// command with an ack whose message says what it understood; refuses "reset".
int fakeDaemon(std::chrono::milliseconds lifetime) {
    std::signal(SIGTERM, onStop);  // the test stops it when done
    auto pp = Participant::create(test::loopbackOptions(DOMAIN));
    if (!pp) {
        return 10;
    }
    auto commands = Reader<magcal_Command>::create(*pp);
    auto acks = Writer<magcal_CommandAck>::create(*pp);
    auto params = Writer<magcal_CalibrationParams>::create(*pp);
    auto status = Writer<magcal_Status>::create(*pp);
    auto calibrated = Writer<magcal_MagCalibrated>::create(*pp);
    if (!commands || !acks || !params || !status || !calibrated) {
        return 11;
    }
    for (unsigned sensor : {0U, 5U}) {
        magcal_CalibrationParams p{};
        p.sensor_id = sensor;
        p.version = 40 + sensor;
        p.origin = magcal_ORIGIN_GROUND;
        p.param_set.model = magcal_MODEL_DIAG;
        p.param_set.matrix[0] = 0.84;
        p.param_set.matrix[4] = 0.79;
        p.param_set.matrix[8] = 0.81;
        p.param_set.offset_S_nT[0] = -35766.7;
        (void)params->write(p);
    }
    magcal_Status s{};
    s.health = magcal_HEALTH_OK;
    s.mode = magcal_MODE_AUTO;
    s.active_param_version = 40;
    copyText(s.summary, "fake daemon");
    (void)status->write(s);
    const auto deadline = std::chrono::steady_clock::now() + lifetime;
    unsigned long long seq = 0;
    while (g_stop == 0 && std::chrono::steady_clock::now() < deadline) {
        (void)commands->waitForData(20ms);
        (void)calibrated->publish([&](magcal_MagCalibrated& c) {
            c.seq = ++seq;
            c.field_S_nT[2] = 42000.0;
        });
        commands->take([&](const magcal_Command& c, const dds_sample_info_t&) {
            magcal_CommandAck a{};
            a.command_id = c.command_id;
            a.sensor_id = c.sensor_id;
            a.kind = c.kind;
            a.accepted = c.kind != magcal_COMMAND_RESET;
            a.reason = a.accepted ? magcal_ACK_OK : magcal_ACK_WRONG_MODE;
            a.param_version = 40;
            char msg[96];
            switch (c.kind) {
                case magcal_COMMAND_SET_MODE:
                    std::snprintf(msg, sizeof msg, "mode=%s sensor=%u",
                                  std::string(toString(c.mode)).c_str(), c.sensor_id);
                    break;
                case magcal_COMMAND_LOAD:
                case magcal_COMMAND_COMPARE:
                    std::snprintf(msg, sizeof msg, "%s M=%.2f,%.2f,%.2f o0=%.1f b.M00=%.2f n=%u",
                                  std::string(toString(c.set_a.model)).c_str(), c.set_a.matrix[0],
                                  c.set_a.matrix[4], c.set_a.matrix[8], c.set_a.offset_S_nT[0],
                                  c.set_b.matrix[0], c.compare_orbits);
                    break;
                case magcal_COMMAND_REVERT:
                    std::snprintf(msg, sizeof msg, "revert=%s",
                                  std::string(toString(c.revert_target)).c_str());
                    break;
                default:
                    std::snprintf(msg, sizeof msg, "%s issuer=%s",
                                  std::string(toString(c.kind)).c_str(),
                                  std::string(textOf(c.issuer)).c_str());
            }
            copyText(a.message, msg);
            (void)acks->write(a);
        });
    }
    return 0;
}

TEST(DdsCli, CommandsParamsAndEchoAgainstFakeDaemon) {
    Child daemon([] { return fakeDaemon(20000ms); });
    const std::string domain = std::to_string(DOMAIN);

    auto r = runCli({"command", "set-mode", "frozen", "--sensor", "5", "--domain", domain});
    EXPECT_EQ(r.code, 0) << r.out;
    EXPECT_NE(r.out.find("accepted"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("mode=frozen sensor=5"), std::string::npos) << r.out;

    // The paper's Table 3 analytical set, in the paper form: M = diag(g), o = -b.
    r = runCli(
        {"command", "load", "g=0.84,0.79,0.81;b=35766.7,-5601.3,1037.5", "--domain", domain});
    EXPECT_EQ(r.code, 0) << r.out;
    EXPECT_NE(r.out.find("diag M=0.84,0.79,0.81 o0=-35766.7"), std::string::npos) << r.out;

    r = runCli({"command", "compare", "g=1,1,1;b=0,0,0", "M=2,0,0,0,1,0,0,0,1;o=0,0,0", "--orbits",
                "3", "--domain", domain, "--json"});
    EXPECT_EQ(r.code, 0) << r.out;
    EXPECT_NE(r.out.find("\"accepted\":true"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("bias M=1.00,1.00,1.00"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("b.M00=2.00 n=3"), std::string::npos) << r.out;

    r = runCli({"command", "revert", "ground", "--domain", domain});
    EXPECT_EQ(r.code, 0) << r.out;
    EXPECT_NE(r.out.find("revert=ground"), std::string::npos) << r.out;

    r = runCli({"command", "save", "--domain", domain});
    EXPECT_EQ(r.code, 0) << r.out;
    EXPECT_NE(r.out.find("issuer=magcal@"), std::string::npos) << r.out;

    r = runCli({"command", "reset", "--domain", domain});  // the fake daemon refuses it
    EXPECT_EQ(r.code, 1) << r.out;
    EXPECT_NE(r.out.find("rejected (wrong-mode)"), std::string::npos) << r.out;

    r = runCli({"params", "--json", "--sensor", "5", "--domain", domain});
    EXPECT_EQ(r.code, 0) << r.out;
    EXPECT_NE(r.out.find("\"version\": 45"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("\"origin\": \"ground\""), std::string::npos) << r.out;

    r = runCli({"params", "--domain", domain});
    EXPECT_EQ(r.code, 0) << r.out;
    EXPECT_NE(r.out.find("sensor 0 version 40"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("sensor 5 version 45"), std::string::npos) << r.out;

    r = runCli(
        {"echo", "magcal/status", "--count", "1", "--json", "--domain", domain, "--timeout", "5"});
    EXPECT_EQ(r.code, 0) << r.out;
    EXPECT_NE(r.out.find("\"summary\":\"fake daemon\""), std::string::npos) << r.out;

    r = runCli({"echo", "magcal/calibrated", "--count", "3", "--domain", domain, "--timeout", "5"});
    EXPECT_EQ(r.code, 0) << r.out;
    EXPECT_NE(r.out.find("field_S_nT [0.0, 0.0, 42000.0]"), std::string::npos) << r.out;

    ::kill(daemon.pid(), SIGTERM);
    EXPECT_EQ(daemon.wait(5s), 0);
}

/// A daemon whose reader loses the first command it is sent (as a secure reader does before it
/// has the writer's crypto tokens): it drops the first sample and acks the ones after it once
/// per command id, as magcald does.
int lossyFirstCommandDaemon(std::uint32_t domain, std::chrono::milliseconds lifetime) {
    std::signal(SIGTERM, onStop);
    auto pp = Participant::create(test::loopbackOptions(domain));
    if (!pp) {
        return 10;
    }
    auto commands = Reader<magcal_Command>::create(*pp);
    auto acks = Writer<magcal_CommandAck>::create(*pp);
    if (!commands || !acks) {
        return 11;
    }
    bool dropped = false;
    unsigned long long executed = 0;
    const auto deadline = std::chrono::steady_clock::now() + lifetime;
    while (g_stop == 0 && std::chrono::steady_clock::now() < deadline) {
        (void)commands->waitForData(20ms);
        commands->take([&](const magcal_Command& c, const dds_sample_info_t&) {
            if (!dropped) {
                dropped = true;
                return;
            }
            magcal_CommandAck a{};
            a.command_id = c.command_id;
            a.sensor_id = c.sensor_id;
            a.kind = c.kind;
            a.accepted = true;
            a.reason = executed == c.command_id ? magcal_ACK_DUPLICATE : magcal_ACK_OK;
            executed = c.command_id;
            copyText(a.message, "executed once");
            (void)acks->write(a);
        });
    }
    return 0;
}

// At-least-once delivery: a command whose first write is lost is written again with the same id
// until it is acked, so the operator gets the answer instead of "no ack".
TEST(DdsCli, CommandLostOnceIsWrittenAgainUntilAcked) {
    constexpr std::uint32_t domain = test::DOMAIN_BASE + 42;
    Child daemon([] { return lossyFirstCommandDaemon(domain, 30000ms); });
    const auto r = runCli(
        {"command", "set-mode", "frozen", "--domain", std::to_string(domain), "--timeout", "10"},
        20s);
    EXPECT_EQ(r.code, 0) << r.out;
    EXPECT_NE(r.out.find("writing it again (same id"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("accepted"), std::string::npos) << r.out;
    ::kill(daemon.pid(), SIGTERM);
    EXPECT_EQ(daemon.wait(5s), 0);
}

TEST(DdsCli, UsageErrorsExitTwoAndBadSetsExitOne) {
    EXPECT_EQ(runCli({"command", "set-mode", "sideways", "--domain", "199"}).code, 2);
    EXPECT_EQ(runCli({"command", "launch", "--domain", "199"}).code, 2);
    EXPECT_EQ(
        runCli({"command", "compare", "g=1,1,1;b=0,0,0", "g=1,1,1;b=0,0,0", "--domain", "199"})
            .code,
        2);  // no --orbits
    EXPECT_EQ(runCli({"command", "load", "g=1,1;b=0,0,0", "--domain", "199"}).code, 1);
    EXPECT_EQ(runCli({"echo", "magcal/nope", "--domain", "199"}).code, 1);
}

TEST(DdsCli, CommandWithoutDaemonTimesOutWithExitOne) {
    const auto t0 = std::chrono::steady_clock::now();
    const auto r = runCli(
        {"command", "save", "--timeout", "1", "--domain", std::to_string(test::DOMAIN_BASE + 41)});
    EXPECT_EQ(r.code, 1);
    EXPECT_LT(std::chrono::steady_clock::now() - t0, 5s);
    const auto p =
        runCli({"params", "--timeout", "1", "--domain", std::to_string(test::DOMAIN_BASE + 41)});
    EXPECT_EQ(p.code, 1);
}

}  // namespace
}  // namespace magcal::dds
