// SPDX-License-Identifier: Apache-2.0
// The magcald executable as a process: flags and exit codes (interfaces.md), --dump-config,
// bad configuration, and the systemd protocol with a fake notify socket, SIGHUP and SIGTERM.
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/mount.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "app/config.hpp"
#include "app/file_system.hpp"
#include "app/orbit_buffer.hpp"
#include "app/state_store.hpp"

extern char** environ;

namespace {

namespace fs = std::filesystem;
using namespace magcal::daemon;

struct Child {
    pid_t pid{-1};
    int outFd{-1};
    int errFd{-1};
};

/// This test's DDS domain: 120..149, pid-derived so parallel runs do not meet, clear of the e2e
/// test's 20..119 and the DDS tests' 150.. (and of the default domain 0).
std::string processDomain() {
    return std::to_string(120 + ::getpid() % 30);
}

/// Start `exe` with `args` and extra environment entries ("K=V"); stdout/stderr piped.
Child spawnProgram(const std::string& exe, const std::vector<std::string>& args,
                   const std::vector<std::string>& env = {}) {
    int out[2];
    int err[2];
    EXPECT_EQ(::pipe2(out, O_CLOEXEC), 0);
    EXPECT_EQ(::pipe2(err, O_CLOEXEC), 0);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, out[1], 1);
    posix_spawn_file_actions_adddup2(&fa, err[1], 2);
    std::vector<std::string> all = {exe};
    all.insert(all.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (auto& a : all) {
        argv.push_back(a.data());
    }
    argv.push_back(nullptr);
    std::vector<std::string> envStore;
    for (char** e = environ; *e; ++e) {
        const std::string s(*e);
        if (s.rfind("NOTIFY_SOCKET=", 0) != 0 && s.rfind("STATE_DIRECTORY=", 0) != 0) {
            envStore.push_back(s);
        }
    }
    envStore.insert(envStore.end(), env.begin(), env.end());
    std::vector<char*> envp;
    for (auto& e : envStore) {
        envp.push_back(e.data());
    }
    envp.push_back(nullptr);
    Child c;
    EXPECT_EQ(posix_spawn(&c.pid, argv[0], &fa, nullptr, argv.data(), envp.data()), 0);
    posix_spawn_file_actions_destroy(&fa);
    ::close(out[1]);
    ::close(err[1]);
    c.outFd = out[0];
    c.errFd = err[0];
    return c;
}

/// Start magcald with `args` (plus `--domain`, except for --dump-config whose output the tests
/// compare with the defaults) and extra environment entries ("K=V").
Child spawn(std::vector<std::string> args, const std::vector<std::string>& env = {}) {
    if (std::find(args.begin(), args.end(), "--dump-config") == args.end() &&
        std::find(args.begin(), args.end(), "--domain") == args.end()) {
        args.insert(args.end(), {"--domain", processDomain()});
    }
    return spawnProgram(MAGCALD_PATH, args, env);
}

std::string readAll(int fd) {
    std::string s;
    char buf[4096];
    ssize_t n;
    while ((n = ::read(fd, buf, sizeof buf)) > 0) {
        s.append(buf, static_cast<std::size_t>(n));
    }
    ::close(fd);
    return s;
}

struct Finished {
    int status{-1};
    std::string out;
    std::string err;
};

Finished finish(Child c) {
    Finished f;
    f.out = readAll(c.outFd);
    f.err = readAll(c.errFd);
    int st = 0;
    ::waitpid(c.pid, &st, 0);
    f.status = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
    return f;
}

Finished runMagcald(const std::vector<std::string>& args) {
    return finish(spawn(args));
}

fs::path tempDir(const std::string& name) {
    const fs::path p = fs::path(MAGCAL_BINARY_DIR) / "test-tmp" / "magcald" / name;
    fs::remove_all(p);
    fs::create_directories(p);
    return p;
}

/// A fake systemd notify socket (AF_UNIX datagram) bound at a per-test path.
struct NotifySocket {
    std::string path;
    int fd{-1};
    explicit NotifySocket(const std::string& tag)
        : path("/tmp/magcald-" + tag + "-" + std::to_string(::getpid()) + ".sock") {
        ::unlink(path.c_str());
        fd = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
        sockaddr_un addr{};
        addr.sun_family = AF_UNIX;
        std::strncpy(addr.sun_path, path.c_str(), sizeof addr.sun_path - 1);
        if (fd < 0 || ::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
            ADD_FAILURE() << "cannot bind " << path;
        }
    }
    ~NotifySocket() {
        ::close(fd);
        ::unlink(path.c_str());
    }
    NotifySocket(const NotifySocket&) = delete;
    NotifySocket& operator=(const NotifySocket&) = delete;
    /// One datagram, or "" after timeoutMs.
    std::string receive(int timeoutMs) const {
        pollfd p{fd, POLLIN, 0};
        if (::poll(&p, 1, timeoutMs) <= 0) {
            return {};
        }
        char buf[4096];
        const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
        return n > 0 ? std::string(buf, static_cast<std::size_t>(n)) : std::string{};
    }
};

bool exited(Child& c) {
    int st = 0;
    if (c.pid > 0 && ::waitpid(c.pid, &st, WNOHANG) == c.pid) {
        c.pid = -1;
        return true;
    }
    return c.pid <= 0;
}

/// Collect the streams of a child that has already been reaped.
Finished collect(Child c) {
    Finished f;
    f.out = readAll(c.outFd);
    f.err = readAll(c.errFd);
    f.status = 0;
    return f;
}

TEST(Magcald, HelpExitsZero) {
    const auto f = runMagcald({"--help"});
    EXPECT_EQ(f.status, 0);
    EXPECT_NE(f.out.find("--dump-config"), std::string::npos);
    EXPECT_NE(f.out.find("--state-dir"), std::string::npos);
}

TEST(Magcald, UsageErrorsExitTwo) {
    EXPECT_EQ(runMagcald({"--no-such-flag"}).status, 2);
    EXPECT_EQ(runMagcald({"--orbits", "3", "--duration", "10"}).status, 2);
    EXPECT_EQ(runMagcald({"--speed", "-1"}).status, 2);
}

TEST(Magcald, DumpConfigIsTheWholeSchemaAsValidToml) {
    const auto f = runMagcald({"--dump-config"});
    ASSERT_EQ(f.status, 0) << f.err;
    auto parsed = parseConfig(f.out, "dump");
    ASSERT_TRUE(parsed.has_value()) << parsed.error().message;
    EXPECT_TRUE(diffConfig(*parsed, defaultConfig()).changed.empty());
    for (const auto& spec : configSchema()) {
        EXPECT_NE(f.out.find("\n" + std::string(spec.name) + " = "), std::string::npos)
            << spec.key();
    }
    // With --config and overrides it shows the effective values.
    const auto dir = tempDir("dump");
    std::ofstream(dir / "c.toml") << "[policy]\nmode = \"manual\"\n";
    const auto g = runMagcald(
        {"--config", (dir / "c.toml").string(), "--log-level", "debug", "--dump-config"});
    ASSERT_EQ(g.status, 0) << g.err;
    auto eff = parseConfig(g.out, "dump");
    ASSERT_TRUE(eff.has_value());
    EXPECT_EQ(eff->policy.mode, "manual");
    EXPECT_EQ(eff->log.level, "debug");
}

TEST(Magcald, BadConfigFailsAtStartNamingKeyValueAndRange) {
    const auto dir = tempDir("bad");
    std::ofstream(dir / "bad.toml") << "[sensor]\ndriver = \"emulator\"\ncycle_count = 5000\n";
    const auto f = runMagcald({"--config", (dir / "bad.toml").string(), "--duration", "5"});
    EXPECT_EQ(f.status, 78) << "EX_CONFIG, which magcald.service does not restart on";
    EXPECT_NE(f.err.find("bad.toml:3"), std::string::npos) << f.err;
    EXPECT_NE(f.err.find("sensor.cycle_count = 5000"), std::string::npos) << f.err;
    EXPECT_NE(f.err.find("[30, 800]"), std::string::npos) << f.err;
    EXPECT_EQ(f.err.rfind("<3>", 0), 0U) << "sd-daemon error prefix: " << f.err;

    std::ofstream(dir / "unknown.toml") << "[state]\nhistory = 3\n";
    const auto g = runMagcald({"--config", (dir / "unknown.toml").string()});
    EXPECT_EQ(g.status, 78);
    EXPECT_NE(g.err.find("unknown key state.history"), std::string::npos) << g.err;

    const auto h = runMagcald({"--config", (dir / "missing.toml").string()});
    EXPECT_EQ(h.status, 78);
    EXPECT_NE(h.err.find("missing.toml"), std::string::npos) << h.err;
}

TEST(Magcald, RunsUnderAFakeSystemdAndStopsGracefullyOnSigterm) {
    const auto dir = tempDir("systemd");
    const std::string sockPath = "/tmp/magcald-test-" + std::to_string(::getpid()) + ".sock";
    ::unlink(sockPath.c_str());
    const int sock = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    ASSERT_GE(sock, 0);
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    std::strncpy(addr.sun_path, sockPath.c_str(), sizeof addr.sun_path - 1);
    ASSERT_EQ(::bind(sock, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
    const auto receive = [&](int timeoutMs) {
        pollfd p{sock, POLLIN, 0};
        if (::poll(&p, 1, timeoutMs) <= 0) {
            return std::string{};
        }
        char buf[4096];
        const ssize_t n = ::recv(sock, buf, sizeof buf, 0);
        return n > 0 ? std::string(buf, static_cast<std::size_t>(n)) : std::string{};
    };

    const fs::path state = dir / "state";
    Child c = spawn({"--log-level", "debug"},
                    {"NOTIFY_SOCKET=" + sockPath, "STATE_DIRECTORY=" + state.string()});
    // Wait (bounded) for a notification that contains `what`; periodic STATUS= come between.
    const auto receiveUntil = [&](std::string_view what, int timeoutMs) {
        const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeoutMs);
        std::string seen;
        while (std::chrono::steady_clock::now() < end) {
            const std::string m = receive(500);
            if (m.find(what) != std::string::npos) {
                return m;
            }
            seen += m + "|";
        }
        return "not seen; got: " + seen;
    };
    const std::string first = receive(10000);
    EXPECT_EQ(first.rfind("READY=1\nSTATUS=", 0), 0U)
        << "READY=1 after the probe, BIST and DDS set-up: " << first;
    EXPECT_TRUE(fs::is_directory(state)) << "the state store uses $STATE_DIRECTORY";

    ASSERT_EQ(::kill(c.pid, SIGHUP), 0);
    const std::string reload = receiveUntil("STATUS=reloaded", 5000);
    EXPECT_NE(reload.find("STATUS=reloaded"), std::string::npos) << reload;
    ASSERT_EQ(::kill(c.pid, SIGTERM), 0);
    const std::string stop = receiveUntil("STOPPING=1", 5000);
    EXPECT_EQ(stop.rfind("STOPPING=1", 0), 0U) << stop;
    const auto f = finish(c);
    ::close(sock);
    ::unlink(sockPath.c_str());
    EXPECT_EQ(f.status, 0) << f.err;
    EXPECT_NE(f.err.find("<5>stop requested by signal 15"), std::string::npos) << f.err;
    EXPECT_NE(f.err.find("<6>SIGHUP: reloading configuration"), std::string::npos) << f.err;
    EXPECT_NE(f.err.find("<7>tear down: state"), std::string::npos) << f.err;
    // Every stderr line carries an sd-daemon priority prefix.
    std::size_t pos = 0;
    while (pos < f.err.size()) {
        EXPECT_EQ(f.err[pos], '<') << f.err.substr(pos, 40);
        pos = f.err.find('\n', pos);
        pos = pos == std::string::npos ? f.err.size() : pos + 1;
    }
}

TEST(Magcald, WatchdogIsPetWhileSamplesFlow) {
    const auto dir = tempDir("watchdog");
    const std::string sockPath = "/tmp/magcald-wd-" + std::to_string(::getpid()) + ".sock";
    ::unlink(sockPath.c_str());
    const int sock = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    ASSERT_GE(sock, 0);
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    std::strncpy(addr.sun_path, sockPath.c_str(), sizeof addr.sun_path - 1);
    ASSERT_EQ(::bind(sock, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
    // 100 Hz of samples (speed 200, 2 s interval), watchdog 0.2 s: pets every ~0.1 s.
    Child c = spawn({"--sim", "tumbling-leo", "--speed", "200", "--duration", "1.5", "--state-dir",
                     (dir / "s").string()},
                    {"NOTIFY_SOCKET=" + sockPath, "WATCHDOG_USEC=200000"});
    int pets = 0;
    const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    while (std::chrono::steady_clock::now() < end) {
        pollfd p{sock, POLLIN, 0};
        if (::poll(&p, 1, 200) <= 0) {
            int st = 0;
            if (::waitpid(c.pid, &st, WNOHANG) == c.pid) {
                c.pid = -1;
                break;
            }
            continue;
        }
        char buf[4096];
        const ssize_t n = ::recv(sock, buf, sizeof buf, 0);
        if (n > 0 &&
            std::string(buf, static_cast<std::size_t>(n)).find("WATCHDOG=1") != std::string::npos) {
            ++pets;
        }
    }
    ::close(sock);
    ::unlink(sockPath.c_str());
    if (c.pid > 0) {
        (void)finish(c);
    } else {
        ::close(c.outFd);
        ::close(c.errFd);
    }
    EXPECT_GE(pets, 3) << "WATCHDOG=1 is sent from the sample path while samples flow";
}

TEST(Magcald, UnusableStateDirIsReportedAndTheDaemonKeepsRunning) {
    // Root ignores permissions: make the state dir's parent a regular file (ENOTDIR).
    const auto dir = tempDir("unusable");
    std::ofstream(dir / "blocker") << "x";
    const auto f =
        runMagcald({"--state-dir", (dir / "blocker" / "state").string(), "--duration", "0.3"});
    EXPECT_EQ(f.status, 0) << f.err;
    EXPECT_NE(f.err.find("<4>state dir"), std::string::npos) << f.err;
    EXPECT_NE(f.err.find("Not a directory"), std::string::npos) << f.err;
    EXPECT_NE(f.err.find("<6>magcald stopped"), std::string::npos) << f.err;
}

TEST(Magcald, DurationEndsTheRun) {
    const auto dir = tempDir("duration");
    const auto t0 = std::chrono::steady_clock::now();
    const auto f = runMagcald({"--state-dir", (dir / "s").string(), "--duration", "0.3"});
    const double elapsed =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    EXPECT_EQ(f.status, 0) << f.err;
    EXPECT_LT(elapsed, 5.0);  // generous: a sanity bound on termination, not a timing test
    EXPECT_TRUE(fs::is_directory(dir / "s"));
}

// A stop saves the estimators whenever the run learned from a sample, also before the SGD's
// first step (at 1x the simulator gives a sample every 2 s, far fewer than a step needs), so
// `systemctl stop` always leaves the state in $STATE_DIRECTORY.
TEST(Magcald, StopSavesTheEstimatorsBeforeTheFirstSgdStep) {
    const auto dir = tempDir("stop-saves");
    const auto f = runMagcald({"--sim", "tumbling-leo", "--speed", "1", "--duration", "3",
                               "--state-dir", (dir / "s").string()});
    ASSERT_EQ(f.status, 0) << f.err;
    const auto pos = f.out.find(" samples (");
    ASSERT_NE(pos, std::string::npos) << f.out;
    const unsigned long accepted = std::stoul(f.out.substr(pos + 10));
    ASSERT_GE(accepted, 1UL) << "the first sample comes at the start of the run: " << f.out;
    EXPECT_TRUE(fs::exists(dir / "s" / "estimators.bin")) << f.err;
    EXPECT_EQ(f.err.find("state not saved"), std::string::npos) << f.err;
}

TEST(Magcald, DomainFlagSetsTheDdsDomain) {
    const auto f = runMagcald({"--domain", "7", "--dump-config"});
    ASSERT_EQ(f.status, 0) << f.err;
    auto parsed = parseConfig(f.out, "dump");
    ASSERT_TRUE(parsed.has_value()) << parsed.error().message;
    EXPECT_EQ(parsed->dds.domain, 7);
    const auto g = runMagcald({"--domain", "231", "--dump-config"});
    EXPECT_EQ(g.status, 78);
    EXPECT_NE(g.err.find("--domain"), std::string::npos) << g.err;
    EXPECT_NE(g.err.find("dds.domain = 231"), std::string::npos) << g.err;
    // A run logs the domain it joined.
    const auto dir = tempDir("domain");
    const auto h =
        runMagcald({"--state-dir", (dir / "s").string(), "--duration", "0.3", "--domain", "121"});
    EXPECT_EQ(h.status, 0) << h.err;
    EXPECT_NE(h.err.find("dds domain 121"), std::string::npos) << h.err;
}

TEST(Magcald, WatchdogStopsWhenTheSensorDiesWhileTheDaemonRunsOnCountingFaults) {
    const auto dir = tempDir("sensor-dead");
    NotifySocket sock("dead");
    // 100 Hz of samples (2 s interval at speed 200); the emulated bus dies after 200 simulated
    // seconds (~1 s); STATUS= at 5 Hz. Watchdog 0.2 s: pets every ~0.1 s while samples flow.
    std::ofstream(dir / "c.toml") << "[sim]\nsensor_dead_after_s = 200.0\n[dds]\nstatus_rate_hz = "
                                     "5.0\n";
    Child c = spawn({"--config", (dir / "c.toml").string(), "--sim", "tumbling-leo", "--speed",
                     "200", "--duration", "3.5", "--state-dir", (dir / "s").string()},
                    {"NOTIFY_SOCKET=" + sock.path, "WATCHDOG_USEC=200000"});
    int petsBefore = 0;
    int petsAfterIdle = 0;
    int statusAfterIdle = 0;
    bool idle = false;  // a STATUS= has reported 0 samples/s: the sensor is dead
    const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(15);
    while (std::chrono::steady_clock::now() < end && !exited(c)) {
        const std::string m = sock.receive(200);
        if (m.find("WATCHDOG=1") != std::string::npos) {
            (idle ? petsAfterIdle : petsBefore) += 1;
        }
        if (m.find("STATUS=") != std::string::npos && idle) {
            ++statusAfterIdle;
        }
        if (m.find("STATUS=0 samples/s") != std::string::npos) {
            idle = true;
        }
    }
    if (c.pid > 0) {
        ::kill(c.pid, SIGKILL);
        (void)finish(c);
        FAIL() << "magcald did not end after --duration";
    }
    const Finished f = collect(c);
    EXPECT_GE(petsBefore, 3) << "WATCHDOG=1 while samples flow";
    ASSERT_TRUE(idle) << "no STATUS= reported the dead sensor (0 samples/s)\n" << f.err;
    EXPECT_EQ(petsAfterIdle, 0) << "WATCHDOG=1 must stop once samples stop";
    EXPECT_GE(statusAfterIdle, 1) << "the daemon keeps running (and reporting) without samples";
    EXPECT_NE(f.err.find("sensor fault (1 so far)"), std::string::npos) << f.err;
    EXPECT_NE(f.err.find("<6>magcald stopped"), std::string::npos) << f.err;
    // The summary's fault count: far more than one failed read was counted.
    const auto pos = f.out.find("sensor faults ");
    ASSERT_NE(pos, std::string::npos) << f.out;
    EXPECT_GT(std::stoull(f.out.substr(pos + 14)), 10U) << f.out;
}

TEST(Magcald, DiskFullIsReportedRetriedAndPersistedWhenSpaceReturns) {
    if (::geteuid() != 0) {
        GTEST_SKIP() << "needs root to mount a 64 KiB tmpfs as the state directory";
    }
    const auto dir = tempDir("disk-full");
    const fs::path state = dir / "state";
    fs::create_directories(state);
    if (::mount("tmpfs", state.c_str(), "tmpfs", 0, "size=64k") != 0) {
        GTEST_SKIP() << "mount -t tmpfs -o size=64k failed: " << std::strerror(errno);
    }
    struct Unmount {
        fs::path p;
        ~Unmount() { ::umount2(p.c_str(), MNT_DETACH); }
    } unmount{state};
    // Fill it: write until ENOSPC.
    {
        const int fd = ::open((state / "filler").c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
        ASSERT_GE(fd, 0);
        char block[4096] = {};
        while (::write(fd, block, sizeof block) > 0) {
        }
        ::close(fd);
    }
    NotifySocket sock("full");
    std::ofstream(dir / "c.toml") << "[state]\ncheckpoint_s = 1.0\n[dds]\nstatus_rate_hz = 5.0\n";
    Child c = spawn({"--config", (dir / "c.toml").string(), "--sim", "tumbling-leo", "--speed",
                     "2000", "--duration", "12", "--state-dir", state.string()},
                    {"NOTIFY_SOCKET=" + sock.path});
    bool failing = false;
    bool recovered = false;
    const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(25);
    while (std::chrono::steady_clock::now() < end && !exited(c)) {
        const std::string m = sock.receive(200);
        if (!failing && m.find("storage failing") != std::string::npos) {
            failing = true;
            fs::remove(state / "filler");  // space returns
        } else if (failing && m.find("storage ok") != std::string::npos) {
            recovered = true;
            ::kill(c.pid, SIGTERM);
        }
    }
    if (c.pid > 0) {
        ::kill(c.pid, SIGKILL);
        (void)finish(c);
        FAIL() << "magcald did not end";
    }
    const Finished f = collect(c);
    EXPECT_TRUE(failing) << "STATUS= reports the storage fault\n" << f.err;
    EXPECT_NE(f.err.find("No space left on device"), std::string::npos) << f.err;
    // Logged when the status first shows it, whatever the timing of the next persist().
    const auto failingLine = f.err.find("<4>storage failing: state: ");
    EXPECT_NE(failingLine, std::string::npos) << f.err;
    EXPECT_NE(f.err.find("No space left on device", failingLine), std::string::npos) << f.err;
    EXPECT_NE(f.err.find("<5>storage ok again: "), std::string::npos) << f.err;
    EXPECT_TRUE(recovered) << "a retry persisted once space returned\n" << f.err;
    EXPECT_TRUE(fs::exists(state / "params.bin")) << f.err;
    EXPECT_TRUE(fs::exists(state / "estimators.bin")) << f.err;
    EXPECT_NE(f.err.find("<6>magcald stopped"), std::string::npos) << f.err;
}

TEST(Magcald, Rm3100DriverFailsAtStartNamingTheDeviceAndTheKey) {
    const auto dir = tempDir("rm3100");
    if (fs::exists("/dev/spidev9.9") || fs::exists("/dev/gpiochip77")) {
        GTEST_SKIP() << "this machine has /dev/spidev9.9 or /dev/gpiochip77";
    }
    // 1. No spidev node.
    std::ofstream(dir / "a.toml") << "[sensor]\ndriver = \"rm3100\"\nspi_device = "
                                     "\"/dev/spidev9.9\"\n";
    const auto a = runMagcald({"--config", (dir / "a.toml").string(), "--duration", "1"});
    EXPECT_EQ(a.status, 69) << "EX_UNAVAILABLE, which magcald.service does not restart on: "
                            << a.err;
    EXPECT_NE(a.err.find("sensor.spi_device = \"/dev/spidev9.9\""), std::string::npos) << a.err;
    EXPECT_NE(a.err.find("No such file"), std::string::npos) << a.err;
    // 2. The SPI node exists, the DRDY gpiochip does not: named before anything is opened.
    std::ofstream(dir / "spidev") << "";
    std::ofstream(dir / "b.toml") << "[sensor]\ndriver = \"rm3100\"\nspi_device = \""
                                  << (dir / "spidev").string()
                                  << "\"\ndrdy_chip = \"gpiochip77\"\n";
    const auto b = runMagcald({"--config", (dir / "b.toml").string(), "--duration", "1"});
    EXPECT_EQ(b.status, 69) << "EX_UNAVAILABLE, which magcald.service does not restart on: "
                            << b.err;
    EXPECT_NE(b.err.find("sensor.drdy_chip"), std::string::npos) << b.err;
    EXPECT_NE(b.err.find("/dev/gpiochip77"), std::string::npos) << b.err;
    // 3. A node that is not a spidev (a regular file; the chip given as a label is looked up by
    //    libgpiod later): the SPI ioctl fails, named with its key.
    std::ofstream(dir / "c.toml") << "[sensor]\ndriver = \"rm3100\"\nspi_device = \""
                                  << (dir / "spidev").string()
                                  << "\"\ndrdy_chip = \"no-such-label\"\n";
    const auto c = runMagcald({"--config", (dir / "c.toml").string(), "--duration", "1"});
    EXPECT_EQ(c.status, 69) << "EX_UNAVAILABLE, which magcald.service does not restart on: "
                            << c.err;
    // (BusError keeps the first 47 characters of the path: hot-path safe, no allocation.)
    EXPECT_NE(c.err.find("sensor.spi_device: open "), std::string::npos) << c.err;
    EXPECT_NE(c.err.find("CONFIG_FAILED"), std::string::npos) << c.err;
    EXPECT_EQ(c.err.rfind("<3>", 0), 0U) << c.err;
}

}  // namespace

namespace {

/// The count after "NAME=" in a "rejects by reason:" line, 0 when absent.
unsigned long long rejectCount(const std::string& out, const std::string& name) {
    const auto pos = out.find(" " + name + "=");
    return pos == std::string::npos ? 0ULL : std::stoull(out.substr(pos + name.size() + 2));
}

}  // namespace

// The hardware path end to end without hardware: sensor.driver = "rm3100-emulated" runs
// Rm3100Source (poll on the DRDY timerfd + signalfd, CONTINUOUS mode, CLOCK_MONOTONIC edge
// stamps mapped to UTC) and the shared per-sample pipeline; adcs/orbit and adcs/housekeeping
// come only from a separate publisher process over DDS.
TEST(Magcald, HardwarePathRunsOnTheEmulatedChipWithOrbitFromAnotherProcess) {
    const auto dir = tempDir("hw-emulated");
    NotifySocket sock("hw");
    const std::string domain = processDomain();
    Child pub = spawnProgram(MAGCALD_ADCS_PUBLISHER_PATH, {domain, "8", "20"});
    // TMRC 0x94 (150 Hz) at CC 200 (capped at ~147 Hz); status at 5 Hz.
    std::ofstream(dir / "c.toml") << "[sensor]\ndriver = \"rm3100-emulated\"\ntmrc = 148\n"
                                     "[dds]\nstatus_rate_hz = 5.0\n";
    Child c = spawn({"--config", (dir / "c.toml").string(), "--duration", "3", "--state-dir",
                     (dir / "s").string(), "--domain", domain},
                    {"NOTIFY_SOCKET=" + sock.path, "WATCHDOG_USEC=200000"});
    int pets = 0;
    bool ready = false;
    const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(20);
    while (std::chrono::steady_clock::now() < end && !exited(c)) {
        const std::string m = sock.receive(200);
        pets += m.find("WATCHDOG=1") != std::string::npos ? 1 : 0;
        ready = ready || m.find("READY=1") != std::string::npos;
    }
    if (c.pid > 0) {
        ::kill(c.pid, SIGKILL);
        (void)finish(c);
        FAIL() << "magcald did not end after --duration";
    }
    const Finished f = collect(c);
    ::kill(pub.pid, SIGTERM);
    (void)finish(pub);
    EXPECT_TRUE(ready) << f.err;
    EXPECT_GE(pets, 3) << "WATCHDOG=1 while samples flow\n" << f.err;
    EXPECT_NE(f.err.find("DRDY-driven; adcs/orbit and adcs/housekeeping from DDS"),
              std::string::npos)
        << f.err;
    const auto pos = f.out.find("magcald summary: rm3100-emulated, ");
    ASSERT_NE(pos, std::string::npos) << f.out << f.err;
    const unsigned long long samples = std::stoull(f.out.substr(pos + 34));
    // ~147 Hz for 3 s; loose, this machine is shared.
    EXPECT_GT(samples, 150U) << f.out;
    EXPECT_NE(f.out.find("sensor faults 0"), std::string::npos) << f.out;
    // The orbit came from the other process: only the first samples (before discovery) can
    // lack a position.
    const unsigned long long noPosition =
        rejectCount(f.out, "POSITION_MISSING") + rejectCount(f.out, "POSITION_STALE");
    EXPECT_LT(noPosition, samples / 2) << f.out;
}

/// The rms [nT] column of the summary table's row whose name starts with `row` (which must
/// hold every '|' of the name), or -1 if absent.
double summaryRms_nT(const std::string& out, const std::string& row) {
    const auto at = out.find("| " + row);
    if (at == std::string::npos) {
        return -1.0;
    }
    // | name | mean abs | rms | max abs |: the rms follows the second bar after the name.
    std::size_t p = at + 2 + row.size();
    for (int bar = 0; bar < 2; ++bar) {
        p = out.find('|', p + 1);
        if (p == std::string::npos) {
            return -1.0;
        }
    }
    return std::stod(out.substr(p + 1));
}

// +hk at process level, payload-heavy with its three bias-driving channels (~1.2 s
// per run): the summary scores the sets with their hk terms (without them the learned set read
// ~900 nT; measured with them 28.5 nT learned, 29.0 nT truth, 24.4 nT floor), and the learned-set
// record keeps the hk terms with their channels, so a restart resumes from them.
TEST(Magcald, HkRunScoresTheSummaryWithHkTermsAndRecordsThemInTheLearnedSet) {
    const auto dir = tempDir("hk");
    const fs::path config = dir / "hk.toml";
    std::ofstream(config) << "[calibration]\nhk_channels = [\"payload_current_A\", "
                             "\"array_current_A\", \"sensor_temperature_C\"]\n";
    const std::string state = (dir / "s").string();
    const std::vector<std::string> args = {
        "--config", config.string(), "--sim",       "payload-heavy",
        "--speed",  "100000",        "--state-dir", state};
    const auto f = runMagcald(args);
    ASSERT_EQ(f.status, 0) << f.err;
    const double learned = summaryRms_nT(f.out, "learned set");
    const double truth = summaryRms_nT(f.out, "truth set");
    const double floor = summaryRms_nT(f.out, "floor (|B_true| - |B_ref|)");
    ASSERT_GT(floor, 0.0) << f.out;
    // Bound: twice the floor (measured 1.2x); the summary without hk terms is > 30x.
    EXPECT_GT(learned, 0.0) << f.out;
    EXPECT_LT(learned, 2.0 * floor) << f.out;
    EXPECT_GT(truth, 0.0) << f.out;
    EXPECT_LT(truth, 2.0 * floor) << f.out;

    PosixFileSystem posix;
    {
        StateStore store(posix, {.dir = state, .backgroundWrites = false});
        (void)store.open();
        ASSERT_TRUE(store.learned().has_value()) << store.summary();
        const StoredParameterSet& s = *store.learned();
        EXPECT_EQ(s.model, "sym+hk");
        ASSERT_EQ(s.hk.size(), 3U);
        EXPECT_EQ(s.hk[0].channel, hkChannelFromName("payload_current_A"));
        EXPECT_EQ(s.hk[1].channel, hkChannelFromName("array_current_A"));
        EXPECT_EQ(s.hk[2].channel, hkChannelFromName("sensor_temperature_C"));
        // payload-heavy's payload coefficient (lib/sim truth) -850, 1240, 560 nT/A; the unit
        // test's learned value is within 6 nT/A (hk_regressors_test), 50 is generous.
        EXPECT_NEAR(s.hk[0].coeff_S_nT_per_unit[0], -850.0, 50.0);
        EXPECT_NEAR(s.hk[0].coeff_S_nT_per_unit[1], 1240.0, 50.0);
        EXPECT_NEAR(s.hk[0].coeff_S_nT_per_unit[2], 560.0, 50.0);
    }
    // Restart on the same state: resumes from the recorded set and still scores at the floor.
    const auto g = runMagcald(args);
    ASSERT_EQ(g.status, 0) << g.err;
    EXPECT_NE(g.err.find("resuming learning from persisted set"), std::string::npos) << g.err;
    EXPECT_LT(summaryRms_nT(g.out, "learned set"),
              2.0 * summaryRms_nT(g.out, "floor (|B_true| - |B_ref|)"))
        << g.out;
}
