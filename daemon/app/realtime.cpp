// SPDX-License-Identifier: Apache-2.0
#include "app/realtime.hpp"

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/prctl.h>

#ifndef MCL_ONFAULT
#define MCL_ONFAULT 4  // Linux >= 4.4; glibc headers may predate it
#endif

namespace magcal::daemon {
namespace {
tl::unexpected<Error> sysFail(const std::string& call, int err) {
    return fail(err == EPERM ? ErrorCode::UNSUPPORTED : ErrorCode::IO_ERROR,
                call + ": " + std::strerror(err));
}
}  // namespace

Result<void> lockMemory() {
    if (::mlockall(MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT) != 0) {
        return sysFail("mlockall(MCL_CURRENT|MCL_FUTURE|MCL_ONFAULT)", errno);
    }
    return {};
}

Result<void> unlockMemory() {
    if (::munlockall() != 0) {
        return sysFail("munlockall", errno);
    }
    return {};
}

Result<void> setFifoPriority(int priority) {
    const int lo = sched_get_priority_min(SCHED_FIFO);
    const int hi = sched_get_priority_max(SCHED_FIFO);
    if (priority < lo || priority > hi) {
        return fail(ErrorCode::INVALID_ARGUMENT, "SCHED_FIFO priority " + std::to_string(priority) +
                                                     " outside [" + std::to_string(lo) + ", " +
                                                     std::to_string(hi) + "]");
    }
    sched_param sp{};
    sp.sched_priority = priority;
    if (const int err = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp); err != 0) {
        return sysFail("pthread_setschedparam(SCHED_FIFO, " + std::to_string(priority) + ")", err);
    }
    return {};
}

Result<void> setNormalScheduling() {
    sched_param sp{};
    sp.sched_priority = 0;
    if (const int err = pthread_setschedparam(pthread_self(), SCHED_OTHER, &sp); err != 0) {
        return sysFail("pthread_setschedparam(SCHED_OTHER)", err);
    }
    return {};
}

Result<void> setTimerSlack(unsigned long slack_ns) {
    if (slack_ns == 0) {
        // 0 would mean "back to the default slack", not "no slack".
        return fail(ErrorCode::INVALID_ARGUMENT, "timer slack 0 ns: use 1 ns for the least slack");
    }
    if (::prctl(PR_SET_TIMERSLACK, slack_ns, 0, 0, 0) != 0) {
        return sysFail("prctl(PR_SET_TIMERSLACK, " + std::to_string(slack_ns) + ")", errno);
    }
    return {};
}

long currentTimerSlack() noexcept {
    const int r = ::prctl(PR_GET_TIMERSLACK, 0, 0, 0, 0);
    return r < 0 ? -1L : static_cast<long>(r);
}

Result<void> pinToCpu(int cpu) {
    if (cpu < 0) {
        return {};
    }
    if (cpu >= CPU_SETSIZE) {
        return fail(ErrorCode::INVALID_ARGUMENT, "CPU " + std::to_string(cpu) + " out of range");
    }
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(static_cast<std::size_t>(cpu), &set);
    if (const int err = pthread_setaffinity_np(pthread_self(), sizeof set, &set); err != 0) {
        return sysFail("pthread_setaffinity_np(CPU " + std::to_string(cpu) + ")", err);
    }
    return {};
}

SchedulingInfo currentScheduling() noexcept {
    SchedulingInfo info;
    sched_param sp{};
    if (pthread_getschedparam(pthread_self(), &info.policy, &sp) == 0) {
        info.priority = sp.sched_priority;
    }
    return info;
}

/// Whether this process may use SCHED_FIFO at `priority`: tried on the calling thread, whose
/// scheduling is then put back as it was (a unit with CPUSchedulingPolicy=fifo starts FIFO).
Result<void> fifoPermitted(int priority) {
    const SchedulingInfo before = currentScheduling();
    if (auto r = setFifoPriority(priority); !r) {
        return r;
    }
    return before.policy == SCHED_FIFO ? setFifoPriority(before.priority) : setNormalScheduling();
}

/// SCHED_FIFO at `priority` for this process's threads named (comm) one of `names`; returns
/// how many were set, the last failure in `err`.
int fifoThreadsNamed(std::initializer_list<std::string_view> names, int priority,
                     std::string& err) {
    int n = 0;
    std::error_code ec;
    for (const auto& task : std::filesystem::directory_iterator("/proc/self/task", ec)) {
        std::ifstream commFile(task.path() / "comm");
        std::string comm;
        std::getline(commFile, comm);
        if (std::find(names.begin(), names.end(), comm) == names.end()) {
            continue;
        }
        const int tid = std::atoi(task.path().filename().c_str());
        sched_param sp{};
        sp.sched_priority = priority;
        if (::sched_setscheduler(tid, SCHED_FIFO, &sp) == 0) {
            ++n;
        } else {
            err = "sched_setscheduler(" + comm + "): " + std::strerror(errno);
        }
    }
    if (ec) {
        err = "/proc/self/task: " + ec.message();
    }
    return n;
}

}  // namespace magcal::daemon
