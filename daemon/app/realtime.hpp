// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file realtime.hpp
/// @brief The `[realtime]` settings for the sample thread: mlockall, SCHED_FIFO, CPU pinning.
/// Each step fails as a value naming the call and errno (EPERM without LimitRTPRIO /
/// CAP_SYS_NICE, ENOMEM without LimitMEMLOCK); the caller decides whether that is fatal.

#include <cstdint>
#include <initializer_list>
#include <string>
#include <string_view>

#include "core/result.hpp"

namespace magcal::daemon {

/// mlockall(MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT): no page faults to disk in the loop.
Result<void> lockMemory();
/// munlockall() (tests, tear-down).
Result<void> unlockMemory();

/// SCHED_FIFO at `priority` (1..99) for the calling thread.
Result<void> setFifoPriority(int priority);
/// Back to SCHED_OTHER for the calling thread.
Result<void> setNormalScheduling();

/// prctl(PR_SET_TIMERSLACK, slack_ns) for the calling thread (and threads it creates later).
/// A SCHED_OTHER thread's timers may fire up to its slack late (default 50 µs); the sample
/// loop's pacing and DRDY waits want 1 ns. SCHED_FIFO threads have no slack anyway.
Result<void> setTimerSlack(unsigned long slack_ns);
/// prctl(PR_GET_TIMERSLACK) [ns] of the calling thread; -1 on error.
long currentTimerSlack() noexcept;

/// Pin the calling thread to one CPU (`cpu` >= 0); -1 does nothing.
Result<void> pinToCpu(int cpu);

/// The calling thread's policy and priority, e.g. for STATUS= and tests.
struct SchedulingInfo {
    int policy{0};    ///< SCHED_OTHER, SCHED_FIFO, ...
    int priority{0};  ///< sched_priority
};
SchedulingInfo currentScheduling() noexcept;

/// Whether this process may use SCHED_FIFO at `priority`: tried on the calling thread, whose
/// scheduling is then put back as it was.
Result<void> fifoPermitted(int priority);

/// SCHED_FIFO at `priority` for this process's threads named (comm) one of `names`; returns
/// how many were set, the last failure in `err`.
int fifoThreadsNamed(std::initializer_list<std::string_view> names, int priority, std::string& err);

}  // namespace magcal::daemon
