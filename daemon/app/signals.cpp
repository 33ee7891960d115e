// SPDX-License-Identifier: Apache-2.0
#include "app/signals.hpp"

#include <cerrno>
#include <cstring>
#include <string>

#include <poll.h>
#include <pthread.h>
#include <sys/signalfd.h>
#include <unistd.h>

namespace magcal::daemon {

Result<SignalSet> SignalSet::create() {
    sigset_t mask;
    sigemptyset(&mask);
    sigaddset(&mask, SIGTERM);
    sigaddset(&mask, SIGINT);
    sigaddset(&mask, SIGHUP);
    sigset_t previous;
    if (const int err = pthread_sigmask(SIG_BLOCK, &mask, &previous); err != 0) {
        return fail(ErrorCode::IO_ERROR, std::string("pthread_sigmask: ") + std::strerror(err));
    }
    const int fd = signalfd(-1, &mask, SFD_NONBLOCK | SFD_CLOEXEC);
    if (fd < 0) {
        const int err = errno;
        pthread_sigmask(SIG_SETMASK, &previous, nullptr);
        return fail(ErrorCode::IO_ERROR, std::string("signalfd: ") + std::strerror(err));
    }
    return SignalSet(fd, previous);
}

SignalSet::SignalSet(int fd, const sigset_t& previous) noexcept : m_fd(fd), m_previous(previous) {}

SignalSet::SignalSet(SignalSet&& other) noexcept
    : m_fd(other.m_fd), m_previous(other.m_previous), m_stop(other.m_stop) {
    other.m_fd = -1;
}

SignalSet::~SignalSet() {
    if (m_fd < 0) {
        return;
    }
    (void)poll();  // consume what is pending, so unblocking does not run the default action
    ::close(m_fd);
    pthread_sigmask(SIG_SETMASK, &m_previous, nullptr);
}

SignalEvents SignalSet::poll() noexcept {
    SignalEvents ev;
    signalfd_siginfo info[8];
    for (;;) {
        const ssize_t n = ::read(m_fd, info, sizeof info);
        if (n < 0 && errno == EINTR) {
            continue;
        }
        if (n <= 0) {
            break;  // EAGAIN: nothing more pending
        }
        const auto k = static_cast<std::size_t>(n) / sizeof(signalfd_siginfo);
        for (std::size_t i = 0; i < k; ++i) {
            const int sig = static_cast<int>(info[i].ssi_signo);
            ev.lastSignal = sig;
            ++ev.count;
            if (sig == SIGTERM || sig == SIGINT) {
                ev.stop = true;
            } else if (sig == SIGHUP) {
                ev.reload = true;
            }
        }
    }
    m_stop = m_stop || ev.stop;
    return ev;
}

SignalEvents SignalSet::wait(int timeoutMs) noexcept {
    pollfd p{m_fd, POLLIN, 0};
    int r = 0;
    do {
        r = ::poll(&p, 1, timeoutMs);
    } while (r < 0 && errno == EINTR);
    return poll();
}

SignalEvents SignalSet::waitFor(double timeout_s) noexcept {
    if (timeout_s > 0.0) {
        pollfd p{m_fd, POLLIN, 0};
        const auto whole = static_cast<long>(timeout_s);
        timespec ts{whole, static_cast<long>((timeout_s - static_cast<double>(whole)) * 1e9)};
        // The mask argument is null: the signals stay blocked; they are read from the signalfd.
        (void)::ppoll(&p, 1, &ts, nullptr);
    }
    return poll();
}

}  // namespace magcal::daemon
