// SPDX-License-Identifier: Apache-2.0
#include "app/clock_map.hpp"

#include <time.h>

#include <algorithm>
#include <chrono>

namespace magcal::daemon {

namespace {
std::int64_t read(clockid_t id) noexcept {
    timespec ts{};
    ::clock_gettime(id, &ts);
    return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}
}  // namespace

double monotonic_s() noexcept {
    using namespace std::chrono;
    return duration<double>(steady_clock::now().time_since_epoch()).count();
}

double wallclock_s() noexcept {
    using namespace std::chrono;
    return duration<double>(system_clock::now().time_since_epoch()).count();
}

ClockPair tightestPair(std::span<const ClockSample> tries) noexcept {
    ClockPair best;
    for (const ClockSample& s : tries) {
        const std::int64_t bracket = s.mono1_ns - s.mono0_ns;
        if (bracket < 0) {
            continue;  // not a monotonic bracket: discard
        }
        if (best.bracket_ns < 0 || bracket < best.bracket_ns) {
            best.bracket_ns = bracket;
            best.mono_ns = s.mono0_ns + bracket / 2;
            best.real_ns = s.real_ns;
        }
    }
    return best;
}

ClockSample readClocks() noexcept {
    ClockSample s;
    s.mono0_ns = read(CLOCK_MONOTONIC);
    s.real_ns = read(CLOCK_REALTIME);
    s.mono1_ns = read(CLOCK_MONOTONIC);
    return s;
}

void MonotonicToUtc::update(const ClockPair& p) noexcept {
    if (p.bracket_ns < 0) {
        return;
    }
    if (valid()) {
        m_lastChange_ns = (p.real_ns - p.mono_ns) - (m_pair.real_ns - m_pair.mono_ns);
    }
    m_pair = p;
    ++m_updates;
}

std::int64_t MonotonicToUtc::refresh(int tries) noexcept {
    ClockSample samples[8];
    const int n = std::clamp(tries, 1, 8);
    for (int i = 0; i < n; ++i) {
        samples[i] = readClocks();
    }
    const ClockPair p =
        tightestPair(std::span<const ClockSample>(samples, static_cast<std::size_t>(n)));
    update(p);
    return p.bracket_ns;
}

}  // namespace magcal::daemon
