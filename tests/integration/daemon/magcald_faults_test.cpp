// SPDX-License-Identifier: Apache-2.0
// kill -9 torture: magcald in simulation (manual mode) is killed at random moments, many times,
// some of them right after an operator's `load` + `activate` over DDS (loopback). After every
// kill the state directory is read as the next start reads it, and:
//   - every record loads from its current file (no fallback, no "no good copy", no refused set);
//   - the last acknowledged activation is the active set (same version, same numbers): an ack
//     is given only once the state is durable;
//   - every version a `load` is given is above every version acknowledged before (none reused);
//   - no `*.tmp` is left after the next start.
// MAGCAL_KILL_ITERATIONS (default 200) sets the number of kills; tools/bench/kill_torture.sh
// runs 1000 and prints the figures. MAGCAL_KILL_SEED fixes the random moments.
#include <fcntl.h>
#include <sched.h>
#include <signal.h>
#include <sys/mount.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "app/state_store.hpp"
#include "child_process.hpp"
#include "dds/participant.hpp"
#include "dds/reader.hpp"
#include "dds/writer.hpp"
#include "idl/magcal.h"

namespace magcal::daemon {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

/// Domains 200..230, pid-derived (so runs in other checkouts rarely meet); within one suite
/// run the tests that share these ids hold the `roudi` resource lock and never overlap.
std::uint32_t domain() {
    return 200U + static_cast<std::uint32_t>(::getpid() % 31);
}

std::string loopbackXml() {
    // The operator's writer is deleted right after its daemon was killed: do not wait
    // (default 1 s) for acks that reader will never send.
    return test::loopbackXml(
        "<Internal><WriterLingerDuration>0s</WriterLingerDuration></Internal>");
}

using magcal::test::slurp;

/// magcald with stdout dropped and stderr in `err`.
pid_t spawnDaemon(const std::vector<std::string>& args, const fs::path& err) {
    return test::spawnTo(MAGCALD_PATH, args, "/dev/null", err);
}

void killNow(pid_t pid) {
    ::kill(pid, SIGKILL);
    ::waitpid(pid, nullptr, 0);
}

/// The operator: a fresh participant per use (a killed daemon's reader would otherwise stay
/// matched until its lease expires and hold the reliable writer back).
class Operator {
public:
    static std::optional<Operator> connect(const std::string& xml) {
        dds::ParticipantOptions po;
        po.domainId = domain();
        po.config = xml;
        po.shm = dds::ShmMode::OFF;
        auto p = dds::Participant::create(po);
        if (!p) {
            ADD_FAILURE() << p.error().message;
            return std::nullopt;
        }
        Operator op(std::move(*p));
        auto w = dds::Writer<magcal_Command>::create(*op.m_p);
        auto r = dds::Reader<magcal_CommandAck>::create(*op.m_p);
        if (!w || !r) {
            ADD_FAILURE() << "command writer or ack reader";
            return std::nullopt;
        }
        op.m_w.emplace(std::move(*w));
        op.m_r.emplace(std::move(*r));
        return op;
    }
    /// The daemon's command reader and ack writer are matched.
    bool waitForDaemon(std::chrono::milliseconds bound) {
        return m_w->waitForReaders(1, bound).has_value() &&
               m_r->waitForWriters(1, bound).has_value();
    }
    bool send(const magcal_Command& c) { return m_w->write(c).ok(); }
    /// The ack of `id`, waiting at most `bound`.
    std::optional<magcal_CommandAck> ack(std::uint64_t id, std::chrono::milliseconds bound) {
        const auto end = Clock::now() + bound;
        std::optional<magcal_CommandAck> got;
        while (!got && Clock::now() < end) {
            (void)m_r->waitForData(10ms);
            m_r->take([&](const magcal_CommandAck& a, const dds_sample_info_t&) {
                if (a.command_id == id) {
                    got = a;
                }
            });
        }
        return got;
    }

    /// Hand every ack to `onAck` until it returned true `count` times or `bound` passed.
    template <typename F>
    void drain(std::chrono::milliseconds bound, int count, F&& onAck) {
        const auto end = Clock::now() + bound;
        int n = 0;
        while (n < count && Clock::now() < end) {
            (void)m_r->waitForData(20ms);
            m_r->take([&](const magcal_CommandAck& a,
                          const dds_sample_info_t&) { n += onAck(a) ? 1 : 0; },
                      64);
        }
    }

private:
    explicit Operator(dds::Participant p) : m_p(std::make_unique<dds::Participant>(std::move(p))) {}
    std::unique_ptr<dds::Participant> m_p;
    std::optional<dds::Writer<magcal_Command>> m_w;
    std::optional<dds::Reader<magcal_CommandAck>> m_r;
};

magcal_Command loadCommand(std::uint64_t id, double gain, double offset_nT) {
    magcal_Command c{};
    c.command_id = id;
    c.kind = magcal_COMMAND_LOAD;
    c.set_a.model = magcal_MODEL_SYM;
    for (int i = 0; i < 3; ++i) {
        c.set_a.matrix[4 * i] = gain;
        c.set_a.offset_S_nT[i] = offset_nT;
    }
    std::snprintf(c.issuer, sizeof c.issuer, "kill-test");
    return c;
}

magcal_Command activateCommand(std::uint64_t id, std::uint64_t version) {
    magcal_Command c{};
    c.command_id = id;
    c.kind = magcal_COMMAND_ACTIVATE;
    c.target_version = version;
    std::snprintf(c.issuer, sizeof c.issuer, "kill-test");
    return c;
}

struct Acked {
    std::uint64_t version{0};
    double gain{1.0};
    double offset_nT{0.0};
};

int envInt(const char* name, int fallback) {
    const char* v = std::getenv(name);
    return v != nullptr && *v != '\0' ? std::atoi(v) : fallback;
}

TEST(MagcaldKill, RandomKillsNeverLoseAnAckedActivationOrReuseAVersion) {
    const int iterations = envInt("MAGCAL_KILL_ITERATIONS", 200);
    const auto seed = static_cast<std::uint64_t>(envInt("MAGCAL_KILL_SEED", ::getpid()));
    std::mt19937_64 rng(seed);
    const fs::path dir = fs::path(MAGCAL_BINARY_DIR) / "test-tmp" / "magcald-kill";
    fs::remove_all(dir);
    fs::create_directories(dir);
    const fs::path xmlFile = dir / "cyclonedds.xml";
    std::ofstream(xmlFile) << loopbackXml();
    const std::string xml = "file://" + xmlFile.string();
    const fs::path cfg = dir / "magcald.toml";
    std::ofstream(cfg) << "[dds]\ndomain = " << domain() << "\nconfig_file = \"" << xml
                       << "\"\n[policy]\nmode = \"manual\"\n";
    const fs::path state = dir / "state";
    const std::vector<std::string> args = {"--config",     cfg.string(),   "--sim",
                                           "tumbling-leo", "--speed",      "50",
                                           "--state-dir",  state.string(), "--no-summary"};

    Acked acked;                     // the last acknowledged activation (v0: the factory set)
    std::uint64_t maxAcked = 0;      // the largest version any ack or restart has shown
    bool activationInDoubt = false;  // an activate was sent, the kill came before its ack
    std::uint64_t inDoubtVersion = 0;
    double inDoubtGain = 1.0;
    std::uint64_t nextId = (seed << 20) | 1U;
    int kills = 0, ackedActivations = 0, killedBeforeAck = 0, startupKills = 0;
    std::uniform_real_distribution<double> uni(0.0, 1.0);
    const auto t0 = Clock::now();

    for (int it = 0; it < iterations; ++it) {
        const fs::path err = dir / "magcald.err";
        const pid_t pid = spawnDaemon(args, err);
        ASSERT_GT(pid, 0);
        const bool withCommands = uni(rng) < 0.5;
        if (!withCommands) {
            // Anywhere in start-up or the first samples: opening the store, the DDS stage ...
            std::this_thread::sleep_for(
                std::chrono::microseconds(static_cast<std::int64_t>(uni(rng) * 250'000.0)));
            killNow(pid);
            ++startupKills;
        } else {
            auto op = Operator::connect(xml);
            ASSERT_TRUE(op.has_value());
            if (!op->waitForDaemon(10s)) {
                killNow(pid);
                FAIL() << "magcald never matched the operator (iteration " << it << ")\n"
                       << slurp(err);
            }
            const double gain = 1.0 + 0.001 * static_cast<double>(it % 97);
            const double offset = 10.0 * static_cast<double>(it % 89);
            const std::uint64_t loadId = nextId++;
            ASSERT_TRUE(op->send(loadCommand(loadId, gain, offset)));
            const auto la = op->ack(loadId, 10s);
            if (!la) {
                killNow(pid);
                FAIL() << "no ack of load (iteration " << it << ")\n" << slurp(err);
            }
            ASSERT_TRUE(la->accepted) << la->message;
            EXPECT_GT(la->param_version, maxAcked)
                << "iteration " << it << ": load got v" << la->param_version
                << ", a version already handed out (v" << maxAcked << " acked before)";
            maxAcked = std::max<std::uint64_t>(maxAcked, la->param_version);
            const std::uint64_t actId = nextId++;
            ASSERT_TRUE(op->send(activateCommand(actId, la->param_version)));
            // Half of the kills come while the activation is in flight, half just after its ack.
            if (uni(rng) < 0.5) {
                std::this_thread::sleep_for(
                    std::chrono::microseconds(static_cast<std::int64_t>(uni(rng) * 30'000.0)));
                killNow(pid);
                activationInDoubt = true;
                inDoubtVersion = la->param_version;  // the activation's version is above it
                inDoubtGain = gain;
                ++killedBeforeAck;
            } else {
                const auto aa = op->ack(actId, 10s);
                if (!aa) {
                    killNow(pid);
                    FAIL() << "no ack of activate (iteration " << it << ")\n" << slurp(err);
                }
                ASSERT_TRUE(aa->accepted) << aa->message;
                EXPECT_EQ(std::string(aa->message).find("NOT PERSISTED"), std::string::npos)
                    << aa->message;
                std::this_thread::sleep_for(
                    std::chrono::microseconds(static_cast<std::int64_t>(uni(rng) * 5'000.0)));
                killNow(pid);
                acked = {aa->param_version, gain, offset};
                maxAcked = std::max<std::uint64_t>(maxAcked, aa->param_version);
                activationInDoubt = false;
                ++ackedActivations;
            }
        }
        ++kills;

        // What the next start reads.
        PosixFileSystem posix;
        StateStore store(posix, {.dir = state.string(), .sensorId = 0});
        const bool clean = store.open();
        ASSERT_TRUE(clean) << "iteration " << it << ": " << store.summary();
        if (!store.active()) {
            ASSERT_EQ(acked.version, 0U) << "iteration " << it << ": acked v" << acked.version
                                         << " lost: no active set on disk";
            continue;
        }
        const StoredParameterSet& a = *store.active();
        if (acked.version == 0 && a.origin == ParamOrigin::FACTORY) {
            // No activation acked yet: the factory set, persisted (as v1) with the policy
            // state of the first load, is what the start-up would use anyway.
            continue;
        }
        if (a.version != acked.version) {
            // Only an activation killed before its ack may be newer than the last ack.
            ASSERT_TRUE(activationInDoubt && a.version > inDoubtVersion)
                << "iteration " << it << ": active v" << a.version << " (origin "
                << static_cast<int>(a.origin) << ") on disk, last ack v" << acked.version;
            ASSERT_GT(a.version, acked.version);
            EXPECT_DOUBLE_EQ(a.matrix[0], inDoubtGain);
            acked = {a.version, inDoubtGain, a.offset_S_nT[0]};  // it is the active one now
        } else {
            EXPECT_DOUBLE_EQ(a.matrix[0], acked.gain) << "iteration " << it;
            EXPECT_DOUBLE_EQ(a.offset_S_nT[0], acked.offset_nT) << "iteration " << it;
        }
        maxAcked = std::max(maxAcked, a.version);
        activationInDoubt = false;
    }
    // One clean start and stop: no temp file survives it.
    const pid_t pid =
        spawnDaemon({"--config", cfg.string(), "--sim", "tumbling-leo", "--speed", "100000",
                     "--orbits", "0.02", "--state-dir", state.string(), "--no-summary"},
                    dir / "last.err");
    int st = 0;
    ASSERT_EQ(::waitpid(pid, &st, 0), pid);
    EXPECT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 0) << slurp(dir / "last.err");
    for (const auto& e : fs::directory_iterator(state)) {
        EXPECT_NE(e.path().extension(), ".tmp") << e.path();
    }
    const double wall_s = std::chrono::duration<double>(Clock::now() - t0).count();
    std::printf(
        "kill torture: %d kills (%d at random in start-up, %d right after an acked "
        "activation, %d with the activation in flight), %d acked activations all "
        "durable, 0 corrupt loads, 0 versions reused, seed %llu, %.1f s\n",
        kills, startupKills, ackedActivations, killedBeforeAck, ackedActivations,
        static_cast<unsigned long long>(seed), wall_s);
    EXPECT_GE(kills, iterations);
}

long rssKiB(pid_t pid) {
    std::ifstream in("/proc/" + std::to_string(pid) + "/status");
    std::string line;
    while (std::getline(in, line)) {
        if (line.rfind("VmRSS:", 0) == 0) {
            return std::atol(line.c_str() + 6);
        }
    }
    return -1;
}

TEST(MagcaldCommands, AFloodIsRefusedBusyBoundedAndAnOperatorCommandIsStillAnswered) {
    const fs::path dir = fs::path(MAGCAL_BINARY_DIR) / "test-tmp" / "magcald-flood";
    fs::remove_all(dir);
    fs::create_directories(dir);
    const fs::path xmlFile = dir / "cyclonedds.xml";
    std::ofstream(xmlFile) << loopbackXml();
    const std::string xml = "file://" + xmlFile.string();
    const fs::path cfg = dir / "magcald.toml";
    std::ofstream(cfg) << "[dds]\ndomain = " << domain() << "\nconfig_file = \"" << xml
                       << "\"\n[policy]\nmode = \"manual\"\n";
    const fs::path err = dir / "magcald.err";
    const pid_t pid = spawnDaemon({"--config", cfg.string(), "--sim", "tumbling-leo", "--speed",
                                   "10", "--state-dir", (dir / "state").string(), "--no-summary"},
                                  err);
    ASSERT_GT(pid, 0);
    struct Killer {
        pid_t pid;
        ~Killer() { killNow(pid); }
    } killer{pid};
    auto flooder = Operator::connect(xml);
    auto op = Operator::connect(xml);
    ASSERT_TRUE(flooder && op);
    ASSERT_TRUE(flooder->waitForDaemon(20s)) << slurp(err);
    ASSERT_TRUE(op->waitForDaemon(20s)) << slurp(err);
    const long rssBefore = rssKiB(pid);

    // The flood: set-mode manual (accepted, persisted) as fast as the writer may write.
    constexpr int FLOOD = 5000;
    int written = 0, refusedByDds = 0;
    std::thread flood([&] {
        for (int i = 0; i < FLOOD; ++i) {
            magcal_Command c{};
            c.command_id = 1'000'000U + static_cast<std::uint64_t>(i);
            c.kind = magcal_COMMAND_SET_MODE;
            c.mode = magcal_MODE_MANUAL;
            std::snprintf(c.issuer, sizeof c.issuer, "flood");
            (flooder->send(c) ? written : refusedByDds) += 1;
        }
    });
    // The operator's command in the middle of it.
    std::this_thread::sleep_for(50ms);
    magcal_Command save{};
    save.command_id = 42;
    save.kind = magcal_COMMAND_SAVE;
    std::snprintf(save.issuer, sizeof save.issuer, "operator");
    ASSERT_TRUE(op->send(save));
    const auto answer = op->ack(42, 30s);
    flood.join();
    ASSERT_TRUE(answer.has_value()) << "the operator's save got no ack under the flood\n"
                                    << slurp(err);
    EXPECT_TRUE(answer->accepted) << answer->message;

    // Count the flood's answers: each written command is executed or refused BUSY, once.
    int busy = 0, accepted = 0, other = 0;
    flooder->drain(30s, written, [&](const magcal_CommandAck& a) {
        if (a.command_id < 1'000'000U) {
            return false;  // the operator's
        }
        (a.reason == magcal_ACK_BUSY ? busy : a.accepted ? accepted : other) += 1;
        return true;
    });
    std::printf("flood answers: %d executed, %d BUSY, %d other\n", accepted, busy, other);
    // Every written command is answered once, or its ack's write failed and was counted. Why an
    // ack can fail: the daemon answers up to 256 commands per 20 ms slot, and its ack writer
    // (reliable, keep-all, max_blocking_time 100 ms) is throttled by Cyclone once its unacked
    // history reaches the high-water mark (Internal/Watermarks: WhcHighInit 30 kB, adaptive up
    // to WhcHigh 500 kB; 46-127 kB in these runs). It waits for this process's DDS receive
    // thread to acknowledge; starved of CPU for 100 ms (a loaded -j2 machine), the write times
    // out and that ack is dropped. With Cyclone's "throttle" trace: four waits of 1-5 ms in a plain
    // run on this shared machine; with this process and the daemon at nice 19 beside a busy loop
    // on one core, waits of 155-620 ms, some ending with the history still full, and 1-2 acks
    // missing, each counted. Not a reader-side loss: the ack readers (this one, `magcal command`'s)
    // are keep-all without limits, and a reader's overflow would not be counted by the daemon. The
    // loss is bounded and loud by design (the sample thread must not block on a slow ground
    // subscriber); `magcal command` writes a command again every 2 s until answered, and the
    // daemon answers a repeated id with its first result.
    const int answered = accepted + busy + other;
    int failedWrites = 0;
    if (answered < written) {
        std::this_thread::sleep_for(2s);  // the daemon logs failed writes once per status period
        const std::string log = slurp(err);
        const std::string key = " write(s) failed since the last status (";
        for (auto at = log.find(key); at != std::string::npos; at = log.find(key, at + 1)) {
            failedWrites = std::max(failedWrites, std::atoi(log.c_str() + at + key.size()));
        }
        std::printf("flood: %d answer(s) missing, the daemon counted %d failed DDS write(s)\n",
                    written - answered, failedWrites);
    }
    EXPECT_LE(answered, written) << "a command was answered twice";
    EXPECT_GE(answered + failedWrites, written)
        << "a command was lost: no ack and no failed write counted\n"
        << slurp(err);
    EXPECT_GT(busy, 0) << "the flood never exceeded the per-slot share";
    EXPECT_GT(accepted, 0);
    EXPECT_EQ(other, 0);
    const long rssAfter = rssKiB(pid);
    std::printf(
        "flood: %d commands written, %d refused by the bounded DDS queue (writer timed "
        "out), operator ack '%s'; RSS %ld -> %ld KiB\n",
        written, refusedByDds, answer->message, rssBefore, rssAfter);
    EXPECT_EQ(written + refusedByDds, FLOOD);
    // A bounded queue: the process does not grow with the flood (499 905 commands once grew it
    // by 367 MB). 64 MiB is far above the queue's 1024 commands.
    EXPECT_LT(rssAfter - rssBefore, 64L * 1024)
        << "RSS grew from " << rssBefore << " to " << rssAfter << " KiB";
    // The refusals are logged in one line at the next status publication (dds.status_rate_hz,
    // 1 Hz by default) after them: wait for it rather than assume it came already.
    std::string log = slurp(err);
    for (const auto end = Clock::now() + 20s;
         log.find("refused BUSY") == std::string::npos && Clock::now() < end; log = slurp(err)) {
        std::this_thread::sleep_for(50ms);
    }
    EXPECT_NE(log.find("refused BUSY"), std::string::npos) << log.substr(0, 4000);
}

/// Run magcald to its end (bounded); returns the exit code (-1 after a kill) and its stderr.
std::pair<int, std::string> runToEnd(const std::vector<std::string>& args, const fs::path& err,
                                     std::chrono::seconds bound = 60s) {
    const pid_t pid = spawnDaemon(args, err);
    const auto end = Clock::now() + bound;
    int st = 0;
    while (Clock::now() < end) {
        if (::waitpid(pid, &st, WNOHANG) == pid) {
            return {WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st), slurp(err)};
        }
        std::this_thread::sleep_for(10ms);
    }
    killNow(pid);
    return {-1, slurp(err)};
}

fs::path faultsDir(const std::string& name) {
    const fs::path dir = fs::path(MAGCAL_BINARY_DIR) / "test-tmp" / "magcald-faults" / name;
    fs::remove_all(dir);
    fs::create_directories(dir);
    std::ofstream(dir / "cyclonedds.xml") << loopbackXml();
    std::ofstream(dir / "magcald.toml")
        << "[dds]\ndomain = " << domain() << "\nconfig_file = \"file://"
        << (dir / "cyclonedds.xml").string() << "\"\n";
    return dir;
}

std::size_t count(const std::string& text, const std::string& what) {
    std::size_t n = 0;
    for (auto at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) {
        ++n;
    }
    return n;
}

TEST(MagcaldFaults, TheSimulationRunsPastTheLeapSecondTableWithOneWarning) {
    const fs::path dir = faultsDir("leap");
    // tumbling-leo, dated two hours before the table's end (2027-01-01): 3 orbits cross it.
    std::string scenario = slurp(fs::path(MAGCAL_SOURCE_DIR) / "data/scenarios/tumbling-leo.toml");
    const auto at = scenario.find("epoch = \"2026-09-01T00:00:00Z\"");
    ASSERT_NE(at, std::string::npos) << "the scenario's epoch line changed";
    scenario.replace(at, 30, "epoch = \"2026-12-31T22:00:00Z\"");
    std::ofstream(dir / "late.toml") << scenario;
    const auto [code, err] = runToEnd(
        {"--config", (dir / "magcald.toml").string(), "--sim", (dir / "late.toml").string(),
         "--speed", "100000", "--orbits", "3", "--state-dir", (dir / "s").string(), "--no-summary"},
        dir / "err");
    EXPECT_EQ(code, 0) << err;
    EXPECT_EQ(count(err, "past the leap-second table's end"), 1U) << err;
    EXPECT_NE(err.find("TAI-UTC held at its last value"), std::string::npos) << err;
    // Without extrapolation the same run is refused at start, naming the table's end.
    std::ofstream(dir / "magcald.toml", std::ios::app)
        << "[frames]\nallow_leap_table_extrapolation = false\n";
    const auto [code2, err2] =
        runToEnd({"--config", (dir / "magcald.toml").string(), "--sim",
                  (dir / "late.toml").string(), "--speed", "100000", "--orbits", "3", "--state-dir",
                  (dir / "s2").string(), "--no-summary"},
                 dir / "err2");
    EXPECT_NE(code2, 0);
    EXPECT_NE(err2.find("leap-second table"), std::string::npos) << err2;
}

TEST(MagcaldFaults, ADirectoryOrADeviceAsConfigIsAConfigErrorNamingThePath) {
    const fs::path dir = faultsDir("config");
    const auto [code, err] = runToEnd({"--config", dir.string(), "--duration", "1"}, dir / "e1");
    EXPECT_NE(code, 0) << "a directory ran on the defaults";
    EXPECT_NE(err.find(dir.string() + " is a directory"), std::string::npos) << err;
    if (fs::exists("/dev/zero")) {
        const auto [code2, err2] =
            runToEnd({"--config", "/dev/zero", "--duration", "1"}, dir / "e2", 30s);
        EXPECT_NE(code2, -1) << "--config /dev/zero never ended";
        EXPECT_NE(code2, 0);
        EXPECT_NE(err2.find("/dev/zero is longer than"), std::string::npos) << err2;
    }
}

TEST(MagcaldFaults, ARestoredNanSetFallsBackLoudlyAndCalibrationGoesOn) {
    const fs::path dir = faultsDir("nan-state");
    const fs::path state = dir / "s";
    {
        // A good previous set, then an active set with a NaN and a correct CRC.
        PosixFileSystem posix;
        StateStore store(posix, {.dir = state.string()});
        store.open();
        StoredParameterSet good;
        good.version = 3;
        good.model = "sym";
        good.origin = ParamOrigin::GROUND;
        ASSERT_TRUE(store.activate(good, 0.0).has_value());
        StoredParameterSet bad = good;
        bad.version = 4;
        bad.matrix[4] = std::nan("");
        ASSERT_TRUE(store.activate(bad, 0.0).has_value());
        ASSERT_TRUE(store.waitForWrites(10.0));
    }
    const auto [code, err] =
        runToEnd({"--config", (dir / "magcald.toml").string(), "--sim", "tumbling-leo", "--speed",
                  "100000", "--orbits", "2", "--state-dir", state.string()},
                 dir / "err");
    EXPECT_EQ(code, 0) << err;
    EXPECT_NE(err.find("<4>state dir"), std::string::npos) << "not a warning:\n" << err;
    EXPECT_NE(err.find("active set v4: M22=nan"), std::string::npos) << err;
    EXPECT_NE(err.find("previous v3 is active"), std::string::npos) << err;
    EXPECT_NE(err.find("active parameter set v3"), std::string::npos) << err;
    // Calibration is alive: samples are accepted and the estimator learns.
    EXPECT_NE(err.find("activated: validation"), std::string::npos) << err;
}

/// magcal/status as an operator's console sees it (its own participant, loopback).
class StatusWatch {
public:
    static std::optional<StatusWatch> connect(const std::string& xml) {
        dds::ParticipantOptions po;
        po.domainId = domain();
        po.config = xml;
        po.shm = dds::ShmMode::OFF;
        auto p = dds::Participant::create(po);
        if (!p) {
            ADD_FAILURE() << p.error().message;
            return std::nullopt;
        }
        StatusWatch w(std::move(*p));
        auto r = dds::Reader<magcal_Status>::create(*w.m_p);
        if (!r) {
            ADD_FAILURE() << "status reader: " << r.error().message;
            return std::nullopt;
        }
        w.m_r.emplace(std::move(*r));
        return w;
    }
    /// The first status sample for which `pred` holds, waiting at most `bound`.
    template <typename P>
    std::optional<magcal_Status> until(std::chrono::milliseconds bound, P&& pred) {
        const auto end = Clock::now() + bound;
        std::optional<magcal_Status> got;
        while (!got && Clock::now() < end) {
            (void)m_r->waitForData(20ms);
            m_r->take([&](const magcal_Status& s, const dds_sample_info_t&) {
                if (!got && pred(s)) {
                    got = s;
                }
            });
        }
        return got;
    }

private:
    explicit StatusWatch(dds::Participant p)
        : m_p(std::make_unique<dds::Participant>(std::move(p))) {}
    std::unique_ptr<dds::Participant> m_p;
    std::optional<dds::Reader<magcal_Status>> m_r;
};

/// The reason this process cannot have a mount namespace of its own, or nothing once it has
/// one. Mounts made after it are private: they vanish with the process (and the daemons it
/// spawns, which inherit it) and no other process on the machine sees them.
std::optional<std::string> privateMountNamespace() {
    if (::geteuid() != 0) {
        return "needs root (CAP_SYS_ADMIN) for a private mount namespace";
    }
    if (::unshare(CLONE_NEWNS) != 0) {
        return std::string("unshare(CLONE_NEWNS) failed: ") + std::strerror(errno);
    }
    // Without this a mount under a shared "/" would propagate back to the machine's namespace.
    if (::mount(nullptr, "/", nullptr, MS_REC | MS_PRIVATE, nullptr) != 0) {
        return std::string("mount --make-rprivate / failed: ") + std::strerror(errno);
    }
    return std::nullopt;
}

/// The daemon of one test: manual mode, checkpoints every second, status at 5 Hz, loopback DDS.
struct CommandDaemon {
    fs::path dir;
    std::string xml;
    fs::path cfg;
    fs::path err;
};

CommandDaemon commandDaemonFiles(const std::string& name) {
    CommandDaemon d;
    d.dir = fs::path(MAGCAL_BINARY_DIR) / "test-tmp" / "magcald-faults" / name;
    fs::remove_all(d.dir);
    fs::create_directories(d.dir);
    std::ofstream(d.dir / "cyclonedds.xml") << loopbackXml();
    d.xml = "file://" + (d.dir / "cyclonedds.xml").string();
    d.cfg = d.dir / "magcald.toml";
    std::ofstream(d.cfg) << "[dds]\ndomain = " << domain() << "\nconfig_file = \"" << d.xml
                         << "\"\nstatus_rate_hz = 5.0\n[policy]\nmode = \"manual\"\n"
                            "[state]\ncheckpoint_s = 1.0\n";
    d.err = d.dir / "magcald.err";
    return d;
}

// daemon/app/README.md, "Faults" (unusable state dir) and "Durability": the daemon runs on its
// in-memory state, says it cannot persist (a warning naming the error, `storage failing` on
// magcal/status), acks with " [NOT PERSISTED: storage failing]", retries with backoff, and
// once the directory is writable again the retry persists everything it holds. As root, chmod
// does not stop a write: the directory is a read-only bind mount in a private mount namespace.
TEST(MagcaldFaults, AReadOnlyStateDirRunsOnMemoryAcksNotPersistedAndLosesNothingOnceWritable) {
    if (const auto why = privateMountNamespace()) {
        GTEST_SKIP() << *why;
    }
    const CommandDaemon d = commandDaemonFiles("read-only");
    const fs::path state = d.dir / "s";
    fs::create_directories(state);
    if (::mount(state.c_str(), state.c_str(), nullptr, MS_BIND, nullptr) != 0) {
        GTEST_SKIP() << "bind mount of " << state << " failed: " << std::strerror(errno);
    }
    struct Unmount {
        fs::path p;
        ~Unmount() { ::umount2(p.c_str(), MNT_DETACH); }
    } unmount{state};
    if (::mount(nullptr, state.c_str(), nullptr, MS_REMOUNT | MS_BIND | MS_RDONLY, nullptr) != 0) {
        GTEST_SKIP() << "read-only remount of " << state << " failed: " << std::strerror(errno);
    }
    {
        const int fd = ::open((state / "probe").c_str(), O_WRONLY | O_CREAT, 0644);
        const int e = errno;
        ASSERT_LT(fd, 0) << "root could still write to the read-only mount";
        ASSERT_EQ(e, EROFS) << std::strerror(e);
    }

    const pid_t pid = spawnDaemon({"--config", d.cfg.string(), "--sim", "tumbling-leo", "--speed",
                                   "50", "--state-dir", state.string(), "--no-summary"},
                                  d.err);
    ASSERT_GT(pid, 0);
    struct Killer {
        pid_t pid;
        ~Killer() {
            if (pid > 0) {
                killNow(pid);
            }
        }
    } killer{pid};
    auto op = Operator::connect(d.xml);
    auto watch = StatusWatch::connect(d.xml);
    ASSERT_TRUE(op && watch);
    ASSERT_TRUE(op->waitForDaemon(20s)) << slurp(d.err);
    const auto failing = watch->until(20s, [](const magcal_Status& s) {
        return (s.flags & magcal_STATUS_STATE_STORE_FAULT) != 0U;
    });
    ASSERT_TRUE(failing.has_value()) << "magcal/status never reported the store fault\n"
                                     << slurp(d.err);
    EXPECT_NE(std::string(failing->summary).find("storage failing"), std::string::npos)
        << failing->summary;

    // An operator's load and activate: executed in memory, acked, the ack says it is not on disk.
    const std::uint64_t loadId = 7001;
    ASSERT_TRUE(op->send(loadCommand(loadId, 1.0123, 45.0)));
    const auto la = op->ack(loadId, 10s);
    ASSERT_TRUE(la.has_value()) << "no ack of load\n" << slurp(d.err);
    ASSERT_TRUE(la->accepted) << la->message;
    EXPECT_NE(std::string(la->message).find("[NOT PERSISTED: storage failing]"), std::string::npos)
        << la->message;
    const std::uint64_t actId = 7002;
    ASSERT_TRUE(op->send(activateCommand(actId, la->param_version)));
    const auto aa = op->ack(actId, 10s);
    ASSERT_TRUE(aa.has_value()) << "no ack of activate\n" << slurp(d.err);
    ASSERT_TRUE(aa->accepted) << aa->message;
    EXPECT_NE(std::string(aa->message).find("[NOT PERSISTED: storage failing]"), std::string::npos)
        << aa->message;
    const std::uint64_t version = aa->param_version;

    // It runs on: samples keep coming, calibrated with the set it holds only in memory.
    const auto running = watch->until(10s, [&](const magcal_Status& s) {
        return s.active_param_version == version && s.samples_total > failing->samples_total;
    });
    ASSERT_TRUE(running.has_value())
        << "no status with the activated v" << version << " and samples after the fault\n"
        << slurp(d.err);
    EXPECT_NE((running->flags & magcal_STATUS_STATE_STORE_FAULT), 0U);
    EXPECT_EQ(::waitpid(pid, nullptr, WNOHANG), 0) << "magcald ended\n" << slurp(d.err);
    {
        const std::string log = slurp(d.err);
        EXPECT_NE(log.find("Read-only file system"), std::string::npos) << log;
        EXPECT_NE(log.find("<4>command " + std::to_string(actId) +
                           " acked before its state was persisted"),
                  std::string::npos)
            << log;
        EXPECT_FALSE(fs::exists(state / "params.bin"));
    }

    // Writable again: the store's retry (not a shutdown flush: the kill below gives none)
    // persists the set, the policy state and the command record.
    ASSERT_EQ(::mount(nullptr, state.c_str(), nullptr, MS_REMOUNT | MS_BIND, nullptr), 0)
        << std::strerror(errno);
    const auto ok = watch->until(90s, [](const magcal_Status& s) {
        return (s.flags & magcal_STATUS_STATE_STORE_FAULT) == 0U;
    });
    ASSERT_TRUE(ok.has_value()) << "the store never recovered once the directory was writable\n"
                                << slurp(d.err);
    EXPECT_NE(std::string(ok->summary).find("storage ok"), std::string::npos) << ok->summary;
    killNow(pid);
    killer.pid = -1;

    PosixFileSystem posix;
    StateStore store(posix, {.dir = state.string(), .sensorId = 0});
    ASSERT_TRUE(store.open()) << store.summary();
    ASSERT_TRUE(store.active().has_value()) << "the activated set was lost";
    EXPECT_EQ(store.active()->version, version);
    EXPECT_DOUBLE_EQ(store.active()->matrix[0], 1.0123);
    EXPECT_DOUBLE_EQ(store.active()->offset_S_nT[0], 45.0);
    bool loadRecorded = false, activateRecorded = false;
    for (const auto& c : store.commands()) {
        loadRecorded = loadRecorded || c.commandId == loadId;
        activateRecorded = activateRecorded || c.commandId == actId;
    }
    EXPECT_TRUE(loadRecorded && activateRecorded)
        << "the command record lost the load or the activate";
}

// daemon/app/README.md, "Faults" (text from outside in the log): an issuer carrying ESC and
// other control bytes, sent over DDS like any operator's command, is logged with every control
// byte as \xNN and the newline as a space.
TEST(MagcaldCommands, AnIssuerWithEscapeAndControlBytesIsLoggedEscaped) {
    const CommandDaemon d = commandDaemonFiles("issuer-escape");
    const pid_t pid = spawnDaemon({"--config", d.cfg.string(), "--sim", "tumbling-leo", "--speed",
                                   "50", "--state-dir", (d.dir / "s").string(), "--no-summary"},
                                  d.err);
    ASSERT_GT(pid, 0);
    struct Killer {
        pid_t pid;
        ~Killer() {
            if (pid > 0) {
                killNow(pid);
            }
        }
    } killer{pid};
    auto op = Operator::connect(d.xml);
    ASSERT_TRUE(op.has_value());
    ASSERT_TRUE(op->waitForDaemon(20s)) << slurp(d.err);
    magcal_Command c{};
    c.command_id = 9001;
    c.kind = magcal_COMMAND_SAVE;
    const char issuer[] = "op\x1b[2J\x1b]0;pwned\x07\x08\x7f\tend\nx";
    static_assert(sizeof issuer <= sizeof c.issuer);
    std::memcpy(c.issuer, issuer, sizeof issuer);
    ASSERT_TRUE(op->send(c));
    const auto a = op->ack(9001, 10s);
    ASSERT_TRUE(a.has_value()) << "no ack of save\n" << slurp(d.err);
    EXPECT_TRUE(a->accepted) << a->message;
    ::kill(pid, SIGTERM);
    int st = 0;
    ASSERT_EQ(::waitpid(pid, &st, 0), pid);
    killer.pid = -1;
    EXPECT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 0) << slurp(d.err);
    const std::string log = slurp(d.err);
    EXPECT_NE(log.find("command 9001 save from "
                       "'op\\x1b[2J\\x1b]0;pwned\\x07\\x08\\x7f\\x09end x'"),
              std::string::npos)
        << log;
    for (const char ch : log) {
        const auto u = static_cast<unsigned char>(ch);
        ASSERT_FALSE((u < 0x20 && ch != '\n') || u == 0x7f)
            << "raw control byte " << static_cast<int>(u) << " in the log:\n"
            << log;
    }
}

}  // namespace
}  // namespace magcal::daemon
