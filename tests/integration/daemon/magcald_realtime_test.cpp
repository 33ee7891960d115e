// SPDX-License-Identifier: Apache-2.0
// realtime.sched_fifo reaches Cyclone DDS's threads: magcald runs as a process with
// `[realtime] sched_fifo = true, priority = 20`, and /proc/<pid>/task/*/stat shows the main
// (sample) thread at SCHED_FIFO 20 and Cyclone's recv, recvMC, recvUC, tev, dq.builtins and
// dq.user at SCHED_FIFO 19, while the state writer and Cyclone's gc stay SCHED_OTHER; without
// the key every thread is SCHED_OTHER. Skipped, saying why, where SCHED_FIFO is not permitted.
#include <fcntl.h>
#include <sched.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

extern char** environ;

namespace {

namespace fs = std::filesystem;

struct ThreadSched {
    int policy{-1};
    int rtPriority{-1};
};

/// comm → scheduling of every thread of `pid` (the last one of a name wins).
std::map<std::string, ThreadSched> threadsOf(pid_t pid) {
    std::map<std::string, ThreadSched> out;
    std::error_code ec;
    for (const auto& task : fs::directory_iterator("/proc/" + std::to_string(pid) + "/task", ec)) {
        std::ifstream commFile(task.path() / "comm");
        std::string comm;
        std::getline(commFile, comm);
        std::ifstream statFile(task.path() / "stat");
        std::string stat((std::istreambuf_iterator<char>(statFile)),
                         std::istreambuf_iterator<char>());
        const auto close = stat.rfind(')');
        if (comm.empty() || close == std::string::npos) {
            continue;
        }
        // Fields after "(comm)" start at field 3; rt_priority is field 40, policy field 41.
        std::istringstream rest(stat.substr(close + 2));
        std::vector<std::string> f;
        for (std::string t; rest >> t;) {
            f.push_back(t);
        }
        if (f.size() < 39) {
            continue;
        }
        out[comm] = ThreadSched{std::stoi(f[38]), std::stoi(f[37])};
    }
    return out;
}

/// Why SCHED_FIFO cannot be used here, or empty when it can (tried on this thread, undone).
std::string fifoRefusal() {
    sched_param sp{};
    sp.sched_priority = 20;
    if (::sched_setscheduler(0, SCHED_FIFO, &sp) != 0) {
        return std::string("sched_setscheduler(SCHED_FIFO, 20): ") + std::strerror(errno);
    }
    sp.sched_priority = 0;
    (void)::sched_setscheduler(0, SCHED_OTHER, &sp);
    return {};
}

/// magcald with `config` on tumbling-leo at real speed; returns the threads once Cyclone's
/// and the realtime step's work is done (the main thread FIFO, or 1.5 s), then stops it.
std::map<std::string, ThreadSched> runAndSample(const fs::path& dir, const std::string& config) {
    const fs::path cfg = dir / "magcald.toml";
    std::ofstream(cfg) << config;
    const std::string state = (dir / "state").string();
    fs::create_directories(state);
    const std::string domain = std::to_string(200 + ::getpid() % 20);
    std::vector<std::string> args = {
        MAGCALD_PATH, "--config", cfg.string(),  "--sim", "tumbling-leo", "--speed", "1",
        "--duration", "8",        "--state-dir", state,   "--domain",     domain};
    std::vector<char*> argv;
    for (auto& a : args) {
        argv.push_back(a.data());
    }
    argv.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
    posix_spawn_file_actions_addopen(&fa, 2, (dir / "stderr.txt").c_str(),
                                     O_WRONLY | O_CREAT | O_TRUNC, 0644);
    pid_t pid = -1;
    EXPECT_EQ(posix_spawn(&pid, argv[0], &fa, nullptr, argv.data(), environ), 0);
    posix_spawn_file_actions_destroy(&fa);
    std::map<std::string, ThreadSched> threads;
    const bool wantFifo = config.find("sched_fifo = true") != std::string::npos;
    for (int i = 0; i < 60; ++i) {  // up to 6 s
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
        threads = threadsOf(pid);
        const bool ddsUp = threads.count("tev") > 0 && threads.count("recv") > 0;
        const bool rtDone = !wantFifo || threads["magcald"].policy == SCHED_FIFO;
        if (ddsUp && rtDone && i >= 15) {
            break;
        }
    }
    ::kill(pid, SIGTERM);
    int status = 0;
    ::waitpid(pid, &status, 0);
    return threads;
}

fs::path tempDir(const std::string& name) {
    const fs::path d =
        fs::temp_directory_path() / ("magcald_rt_" + name + "_" + std::to_string(::getpid()));
    fs::remove_all(d);
    fs::create_directories(d);
    return d;
}

const char* const CYCLONE_RT[] = {"recv", "recvMC", "recvUC", "tev", "dq.builtins", "dq.user"};

TEST(MagcaldRealtime, SchedFifoAppliesToCycloneThreads) {
    if (const std::string why = fifoRefusal(); !why.empty()) {
        GTEST_SKIP() << "SCHED_FIFO not permitted for this user here (" << why
                     << "); run as root or with RLIMIT_RTPRIO >= 20";
    }
    const fs::path dir = tempDir("fifo");
    const auto t = runAndSample(dir, "[realtime]\nsched_fifo = true\npriority = 20\n");
    ASSERT_TRUE(t.count("magcald")) << "no magcald main thread seen";
    EXPECT_EQ(t.at("magcald").policy, SCHED_FIFO);
    EXPECT_EQ(t.at("magcald").rtPriority, 20);
    int seen = 0;
    for (const char* name : CYCLONE_RT) {
        const auto it = t.find(name);
        if (it == t.end()) {
            continue;  // e.g. recvMC/recvUC exist only with multiple receive threads
        }
        ++seen;
        EXPECT_EQ(it->second.policy, SCHED_FIFO) << name;
        EXPECT_EQ(it->second.rtPriority, 19) << name;
    }
    EXPECT_GE(seen, 4) << "recv, tev, dq.builtins, dq.user at least";
    // File I/O and garbage collection stay out of the real-time class.
    if (t.count("magcald-state")) {
        EXPECT_EQ(t.at("magcald-state").policy, SCHED_OTHER);
    }
    if (t.count("gc")) {
        EXPECT_EQ(t.at("gc").policy, SCHED_OTHER);
    }
    std::ifstream err(dir / "stderr.txt");
    const std::string log((std::istreambuf_iterator<char>(err)), std::istreambuf_iterator<char>());
    EXPECT_NE(log.find("Cyclone DDS threads"), std::string::npos) << log;
    fs::remove_all(dir);
}

TEST(MagcaldRealtime, WithoutSchedFifoCycloneThreadsStayNormal) {
    const fs::path dir = tempDir("other");
    const auto t = runAndSample(dir, "[realtime]\nsched_fifo = false\n");
    int seen = 0;
    for (const char* name : CYCLONE_RT) {
        const auto it = t.find(name);
        if (it != t.end()) {
            ++seen;
            EXPECT_EQ(it->second.policy, SCHED_OTHER) << name;
        }
    }
    EXPECT_GE(seen, 4);
    fs::remove_all(dir);
}

}  // namespace
