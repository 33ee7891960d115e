#pragma once
/// @file dds_test_util.hpp
/// @brief Helpers for the DDS integration tests: isolated loopback configuration, bounded child
/// processes (separate DDS identities, RouDi clients that must not outlive RouDi), RouDi control.

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <string>
#include <thread>

#include "dds/participant.hpp"

namespace magcal::dds::test {

/// Domain ids 150..199 are this module's (other modules' tests use other ranges).
constexpr std::uint32_t DOMAIN_BASE = 150;

/// Cyclone XML for an isolated loopback domain: only `lo`, unicast discovery to 127.0.0.1, quiet.
inline std::string loopbackConfig(const char* iface = "lo", const char* peer = "127.0.0.1") {
    return std::string(
               "<CycloneDDS><Domain id=\"any\"><General><Interfaces><NetworkInterface name=\"") +
           iface +
           "\"/></Interfaces><AllowMulticast>false</AllowMulticast></General>"
           "<Discovery><ParticipantIndex>auto</ParticipantIndex>"
           "<MaxAutoParticipantIndex>30</MaxAutoParticipantIndex><Peers><Peer address=\"" +
           peer +
           "\"/></Peers></Discovery>"
           "<Tracing><Verbosity>severe</Verbosity><OutputFile>stderr</OutputFile></Tracing>"
           "</Domain></CycloneDDS>";
}

inline ParticipantOptions loopbackOptions(std::uint32_t domain, ShmMode shm = ShmMode::OFF) {
    ParticipantOptions o;
    o.domainId = domain;
    o.config = loopbackConfig();
    o.shm = shm;
    o.onWarning = [](std::string_view w) {
        std::fprintf(stderr, "[dds warning] %.*s\n", static_cast<int>(w.size()), w.data());
    };
    return o;
}

/// A forked child running `body`; its exit code is body's return value. Never touches DDS in
/// the parent, so children start with a fresh Cyclone (and iceoryx runtime).
class Child {
public:
    explicit Child(const std::function<int()>& body) {
        std::fflush(nullptr);
        m_pid = ::fork();
        if (m_pid == 0) {
            ::alarm(20);  // a hung child cannot outlive the test by much
            const int code = body();
            // exit(), not _exit(): static destructors deregister the iceoryx runtime from
            // RouDi, which otherwise aborts at shutdown trying to kill vanished clients.
            std::exit(code);
        }
    }
    ~Child() {
        if (m_pid > 0 && !m_done) {
            ::kill(m_pid, SIGKILL);
            int st = 0;
            ::waitpid(m_pid, &st, 0);
        }
    }
    Child(const Child&) = delete;
    Child& operator=(const Child&) = delete;
    /// Exit code, or 128+signal, or -1 on timeout (the child is then killed).
    int wait(std::chrono::milliseconds timeout) {
        const auto deadline = std::chrono::steady_clock::now() + timeout;
        while (std::chrono::steady_clock::now() < deadline) {
            int st = 0;
            const pid_t r = ::waitpid(m_pid, &st, WNOHANG);
            if (r == m_pid) {
                m_done = true;
                return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
            }
            std::this_thread::sleep_for(std::chrono::milliseconds(10));
        }
        return -1;
    }
    [[nodiscard]] pid_t pid() const noexcept { return m_pid; }

private:
    pid_t m_pid{-1};
    bool m_done{false};
};

/// Starts iox-roudi with the project's systemd/roudi.toml unless one already runs (the machine
/// is shared: a running RouDi is used, never stopped). Stops only the one it started.
class RoudiGuard {
public:
    RoudiGuard() {
        if (roudiRunning()) {
            m_started = false;
            m_available = true;
            return;
        }
        const std::string config = std::string(MAGCAL_SOURCE_DIR) + "/systemd/roudi.toml";
        std::fflush(nullptr);
        m_pid = ::fork();
        if (m_pid == 0) {
            const int devnull = ::open("/dev/null", O_WRONLY);
            if (devnull >= 0) {
                ::dup2(devnull, 1);
            }
            ::execlp("iox-roudi", "iox-roudi", "-c", config.c_str(), "-l", "error",
                     static_cast<char*>(nullptr));
            ::_exit(127);
        }
        m_started = m_pid > 0;
        for (int i = 0; i < 300 && !roudiRunning(); ++i) {
            std::this_thread::sleep_for(std::chrono::milliseconds(10));
        }
        m_available = roudiRunning();
    }
    ~RoudiGuard() {
        if (m_started) {
            ::kill(m_pid, SIGTERM);
            int st = 0;
            for (int i = 0; i < 300; ++i) {
                if (::waitpid(m_pid, &st, WNOHANG) == m_pid) {
                    return;
                }
                std::this_thread::sleep_for(std::chrono::milliseconds(10));
            }
            ::kill(m_pid, SIGKILL);
            ::waitpid(m_pid, &st, 0);
        }
    }
    RoudiGuard(const RoudiGuard&) = delete;
    RoudiGuard& operator=(const RoudiGuard&) = delete;
    [[nodiscard]] bool available() const noexcept { return m_available; }
    [[nodiscard]] bool startedHere() const noexcept { return m_started; }

private:
    pid_t m_pid{-1};
    bool m_started{false};
    bool m_available{false};
};

}  // namespace magcal::dds::test
