#pragma once
/// @file child_process.hpp
/// @brief What the process-level tests share: a child (magcald, magcal) with its stdout and
/// stderr in files, bounded waits that never leave a child behind, reading a file whole, the
/// loopback Cyclone XML, and the rms column of magcald's end-of-run summary.

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

extern char** environ;

namespace magcal::test {

inline std::string slurp(const std::filesystem::path& p) {
    std::ifstream in(p);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
}

/// A child process with stdout/stderr in files.
struct Proc {
    pid_t pid{-1};
    std::filesystem::path out;
    std::filesystem::path err;
    bool done{false};
    int status{-1};
};

/// Starts `exe args...` with stdout and stderr written to the given files (created or
/// truncated; "/dev/null" to drop one). Returns the pid; the test fails when it cannot be
/// started (and −1 is returned).
inline pid_t spawnTo(const std::string& exe, const std::vector<std::string>& args,
                     const std::filesystem::path& out, const std::filesystem::path& err) {
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_addopen(&fa, 2, err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    std::vector<std::string> all = {exe};
    all.insert(all.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (auto& a : all) {
        argv.push_back(a.data());
    }
    argv.push_back(nullptr);
    pid_t pid = -1;
    EXPECT_EQ(posix_spawn(&pid, argv[0], &fa, nullptr, argv.data(), environ), 0) << exe;
    posix_spawn_file_actions_destroy(&fa);
    return pid;
}

/// Starts `exe args...` with stdout in dir/TAG.out and stderr in dir/TAG.err (the test fails
/// when it cannot be started).
inline Proc spawn(const std::string& exe, const std::vector<std::string>& args,
                  const std::filesystem::path& dir, const std::string& tag) {
    Proc p;
    p.out = dir / (tag + ".out");
    p.err = dir / (tag + ".err");
    p.pid = spawnTo(exe, args, p.out, p.err);
    return p;
}

/// False once the child has exited (its status is then in p.status: the exit code or
/// 128 + signal).
inline bool running(Proc& p) {
    if (p.done) {
        return false;
    }
    int st = 0;
    if (::waitpid(p.pid, &st, WNOHANG) == p.pid) {
        p.done = true;
        p.status = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
        return false;
    }
    return true;
}

/// Wait (bounded) for the child; SIGKILL when the bound passes. Returns the exit code,
/// 128 + signal, or −1 after a kill.
inline int waitFor(Proc& p, std::chrono::milliseconds bound) {
    using namespace std::chrono_literals;
    const auto end = std::chrono::steady_clock::now() + bound;
    while (std::chrono::steady_clock::now() < end) {
        if (!running(p)) {
            return p.status;
        }
        std::this_thread::sleep_for(10ms);
    }
    ::kill(p.pid, SIGKILL);
    ::waitpid(p.pid, nullptr, 0);
    p.done = true;
    p.status = -1;
    return -1;
}

/// SIGTERM, then a bounded wait.
inline int stop(Proc& p, std::chrono::milliseconds bound = std::chrono::seconds(15)) {
    if (running(p)) {
        ::kill(p.pid, SIGTERM);
    }
    return waitFor(p, bound);
}

/// Kills the child at scope exit (a failed ASSERT must not leave a daemon behind).
struct Reaper {
    Proc& p;
    ~Reaper() {
        if (running(p)) {
            ::kill(p.pid, SIGKILL);
            (void)waitFor(p, std::chrono::seconds(5));
        }
    }
};

/// Cyclone XML for an isolated loopback domain (only `lo`, unicast to 127.0.0.1).
/// @param[in] extra more elements of the Domain, e.g. an `<Internal>` block
inline std::string loopbackXml(const std::string& extra = "") {
    return "<CycloneDDS><Domain id=\"any\"><General><Interfaces><NetworkInterface "
           "name=\"lo\"/></Interfaces><AllowMulticast>false</AllowMulticast></General>"
           "<Discovery><ParticipantIndex>auto</ParticipantIndex>"
           "<MaxAutoParticipantIndex>30</MaxAutoParticipantIndex><Peers><Peer "
           "address=\"127.0.0.1\"/></Peers></Discovery>"
           "<Tracing><Verbosity>severe</Verbosity><OutputFile>stderr</OutputFile></Tracing>" +
           extra + "</Domain></CycloneDDS>";
}

/// The rms column (the second number) of a row of magcald's summary table
/// ("| name | ... | mean | rms | max |"); NaN when the row is absent.
inline double rmsOf(const std::string& out, const std::string& row) {
    const auto pos = out.find("| " + row);
    if (pos == std::string::npos) {
        return std::nan("");
    }
    const std::string line = out.substr(pos, out.find('\n', pos) - pos);
    std::vector<double> nums;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, '|')) {
        try {
            std::size_t used = 0;
            nums.push_back(std::stod(cell, &used));
        } catch (...) {
        }
    }
    return nums.size() >= 2 ? nums[1] : std::nan("");
}

}  // namespace magcal::test
