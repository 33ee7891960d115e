// SPDX-License-Identifier: Apache-2.0
/// @file wake_floor.cpp
/// @brief The platform's own timed wake-up floor: a thread that does nothing but sleep to an
/// absolute CLOCK_MONOTONIC deadline every period (what magcald's pacing and DRDY wait do
/// before any magcald code runs) and records how late it wakes. bench-magcald.sh runs it at the
/// same rate and priority as magcald, in the same run, so the daemon's latency excess can be read
/// against what the machine gives any program.
///
/// Usage: magcald_wake_floor SECONDS PERIOD_US
/// Prints: `wake_floor period_us P n N p50_us A p99_us B p999_us C max_ms D stalls_95ms S`.
/// A wake-up later than one period re-anchors the schedule (no catch-up burst).

#include <time.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <vector>

namespace {

std::int64_t monotonicNs() {
    timespec t{};
    clock_gettime(CLOCK_MONOTONIC, &t);
    return static_cast<std::int64_t>(t.tv_sec) * 1'000'000'000 + t.tv_nsec;
}

}  // namespace

int main(int argc, char** argv) {
    if (argc != 3) {
        std::fprintf(stderr, "usage: %s SECONDS PERIOD_US\n", argv[0]);
        return 2;
    }
    const double seconds = std::atof(argv[1]);
    const std::int64_t period_ns = std::atoll(argv[2]) * 1000;
    if (!(seconds > 0.0) || period_ns <= 0) {
        std::fprintf(stderr, "bad SECONDS '%s' or PERIOD_US '%s'\n", argv[1], argv[2]);
        return 2;
    }
    const auto n = std::max<std::size_t>(
        1, static_cast<std::size_t>(seconds * 1e9 / static_cast<double>(period_ns)));
    std::vector<std::int64_t> late_ns;
    late_ns.reserve(n);
    std::int64_t due = monotonicNs();
    int stalls = 0;
    while (late_ns.size() < n) {
        due += period_ns;
        const timespec t{static_cast<time_t>(due / 1'000'000'000), due % 1'000'000'000};
        clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &t, nullptr);
        const std::int64_t late = monotonicNs() - due;
        late_ns.push_back(late);
        stalls += late > 95'000'000 ? 1 : 0;
        if (late > period_ns) {
            due = monotonicNs();
        }
    }
    std::sort(late_ns.begin(), late_ns.end());
    const auto at = [&](double q) {
        return static_cast<double>(
            late_ns[static_cast<std::size_t>(q * static_cast<double>(n - 1))]);
    };
    std::printf(
        "wake_floor period_us %lld n %zu p50_us %.1f p99_us %.1f p999_us %.1f max_ms %.2f "
        "stalls_95ms %d\n",
        static_cast<long long>(period_ns / 1000), n, at(0.5) / 1e3, at(0.99) / 1e3, at(0.999) / 1e3,
        static_cast<double>(late_ns.back()) / 1e6, stalls);
    return 0;
}
