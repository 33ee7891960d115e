// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file wake_lead.hpp
/// @brief How long before a sample is due the sample thread stops sleeping and starts to
/// busy-poll (`realtime.spin_us`, `realtime.spin_adaptive`). A timed sleep ends late by the
/// scheduler's wake-up latency (≈ 50 µs p50 on the Firecracker VM at 1 kHz, more when the vCPU
/// idles longer); a lead at least that long makes the sample start on time, and every µs of lead
/// beyond the actual lateness is spun, i.e. CPU. Fixed: the lead is `spin_us`. Adaptive: the
/// lead is the 95th percentile of the last WINDOW measured wake-up latenesses plus MARGIN, at
/// most `spin_us` (the cap; also the lead until MIN_SAMPLES have been measured), so the CPU
/// spent spinning follows what this machine's wake-ups need. Real-time: no allocation, the
/// percentile is recomputed every RECOMPUTE_EVERY samples (nth_element over WINDOW values).

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>

namespace magcal::daemon {

class WakeLead {
public:
    static constexpr std::size_t WINDOW = 128;
    static constexpr std::size_t MIN_SAMPLES = 32;
    static constexpr std::size_t RECOMPUTE_EVERY = 16;
    static constexpr std::int64_t MARGIN_NS = 10'000;
    static constexpr double QUANTILE = 0.95;

    WakeLead() noexcept = default;
    /// @param[in] cap_ns [ns] the longest lead (`spin_us`); ≤ 0: no spinning at all
    /// @param[in] adaptive false: the lead is always cap_ns
    WakeLead(std::int64_t cap_ns, bool adaptive) noexcept
        : m_cap_ns(std::max<std::int64_t>(0, cap_ns)), m_adaptive(adaptive), m_lead_ns(m_cap_ns) {}

    /// [ns] sleep until this long before the due time, then busy-poll.
    [[nodiscard]] std::int64_t lead_ns() const noexcept { return m_lead_ns; }
    [[nodiscard]] std::int64_t cap_ns() const noexcept { return m_cap_ns; }
    [[nodiscard]] bool adaptive() const noexcept { return m_adaptive; }
    /// Wake-ups measured so far.
    [[nodiscard]] std::uint64_t samples() const noexcept { return m_count; }

    /// A timed sleep asked to end at t ended `late_ns` later (negative: early; clamped to 0).
    /// Only sleeps that ran to their timeout count (not those an event cut short).
    void onTimedWake(std::int64_t late_ns) noexcept {
        if (!m_adaptive || m_cap_ns <= 0) {
            return;
        }
        m_ring[m_head] = std::max<std::int64_t>(0, late_ns);
        m_head = (m_head + 1) % WINDOW;
        ++m_count;
        const std::size_t n = m_count < WINDOW ? static_cast<std::size_t>(m_count) : WINDOW;
        if (n >= MIN_SAMPLES && m_count % RECOMPUTE_EVERY == 0) {
            std::array<std::int64_t, WINDOW> v = m_ring;
            const auto k = static_cast<std::size_t>(QUANTILE * static_cast<double>(n - 1) + 0.5);
            // The first n entries hold the samples until the ring is full, then all of it does.
            std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k),
                             v.begin() + static_cast<std::ptrdiff_t>(n));
            m_lead_ns = std::min(m_cap_ns, v[k] + MARGIN_NS);
        }
    }

private:
    std::int64_t m_cap_ns{0};
    bool m_adaptive{false};
    std::int64_t m_lead_ns{0};
    std::array<std::int64_t, WINDOW> m_ring{};
    std::size_t m_head{0};
    std::uint64_t m_count{0};
};

}  // namespace magcal::daemon
