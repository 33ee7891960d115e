// SPDX-License-Identifier: Apache-2.0
#include "rm3100/emulator_monotonic_line.hpp"

#include <sys/timerfd.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <limits>
#include <string>

namespace magcal::rm3100 {

namespace {
constexpr std::int64_t NS_PER_S = 1'000'000'000;
}  // namespace

Result<std::unique_ptr<EmulatorMonotonicLine>> EmulatorMonotonicLine::create(Rm3100Emulator& emu) {
    if (emu.timeMode() != TimeMode::REAL_TIME || emu.speed() != 1.0) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    "EmulatorMonotonicLine needs a REAL_TIME emulator at speed 1 (speed " +
                        std::to_string(emu.speed()) + ")");
    }
    const int fd = ::timerfd_create(CLOCK_MONOTONIC, TFD_CLOEXEC | TFD_NONBLOCK);
    if (fd < 0) {
        const int err = errno;
        return fail(ErrorCode::IO_ERROR,
                    std::string("timerfd_create(CLOCK_MONOTONIC): ") + std::strerror(err));
    }
    std::unique_ptr<EmulatorMonotonicLine> line(new EmulatorMonotonicLine(emu, fd));
    line->rearm();
    return line;
}

EmulatorMonotonicLine::EmulatorMonotonicLine(Rm3100Emulator& emu, int timerFd) noexcept
    : m_emu(emu), m_timerFd(timerFd) {}

EmulatorMonotonicLine::~EmulatorMonotonicLine() {
    if (m_timerFd >= 0) {
        ::close(m_timerFd);
    }
}

std::int64_t EmulatorMonotonicLine::now_ns() const noexcept {
    timespec ts{};
    ::clock_gettime(CLOCK_MONOTONIC, &ts);
    return static_cast<std::int64_t>(ts.tv_sec) * NS_PER_S + ts.tv_nsec;
}

void EmulatorMonotonicLine::rearm() noexcept {
    // Target: now if an edge is queued, else the running conversion's end, else never.
    const std::int64_t end = m_emu.nextConversionEnd_ns();
    std::int64_t target = 0;  // 0: disarmed
    if (m_emu.pendingEdges() > 0) {
        target = 1;  // absolute 1 ns is in the past: readable at once
    } else if (end != std::numeric_limits<std::int64_t>::max()) {
        target = m_emu.realStart_ns() + end;
    }
    if (target == m_armed_ns) {
        return;  // unchanged (the common case on the sample path: 2 transfers per sample)
    }
    m_armed_ns = target;
    std::uint64_t expirations = 0;
    (void)::read(m_timerFd, &expirations, sizeof expirations);  // clear a past expiry
    itimerspec its{};
    its.it_value.tv_sec = static_cast<time_t>(target / NS_PER_S);
    its.it_value.tv_nsec = static_cast<long>(target % NS_PER_S);
    (void)::timerfd_settime(m_timerFd, TFD_TIMER_ABSTIME, &its, nullptr);
}

bus::BusResult<void> EmulatorMonotonicLine::transfer(std::span<const std::byte> tx,
                                                     std::span<std::byte> rx) noexcept {
    auto r = m_emu.transfer(tx, rx);
    rearm();
    return r;
}

bus::BusResult<std::optional<bus::EdgeEvent>> EmulatorMonotonicLine::waitEdge(
    std::chrono::nanoseconds timeout) noexcept {
    auto r = m_emu.waitEdge(timeout);
    rearm();
    if (!r || !r->has_value()) {
        return r;
    }
    return std::optional<bus::EdgeEvent>(bus::EdgeEvent{(*r)->t_ns + m_emu.realStart_ns()});
}

}  // namespace magcal::rm3100
