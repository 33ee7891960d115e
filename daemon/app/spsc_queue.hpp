// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file spsc_queue.hpp
/// @brief Bounded lock-free single-producer/single-consumer queue, for handing inputs from a DDS
/// listener thread (adcs/orbit, adcs/housekeeping, commands) to the sample thread without locks
/// or allocation. Capacity is fixed at compile time. A full queue rejects the push (the caller
/// counts the drop); it never blocks.

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <type_traits>

namespace magcal::daemon {

/// `Capacity` must be a power of two; one slot is not wasted (indices count monotonically).
template <typename T, std::size_t Capacity>
class SpscQueue {
    static_assert(Capacity >= 2 && (Capacity & (Capacity - 1)) == 0, "power of two");
    static_assert(std::is_trivially_copyable_v<T>, "copied by value across threads");

public:
    /// Producer thread only. False (and counted) when full. Wait-free, allocation-free.
    bool push(const T& value) noexcept {
        const std::uint64_t tail = m_tail.load(std::memory_order_relaxed);
        if (tail - m_head.load(std::memory_order_acquire) >= Capacity) {
            m_dropped.fetch_add(1, std::memory_order_relaxed);
            return false;
        }
        m_slots[tail & (Capacity - 1)] = value;
        m_tail.store(tail + 1, std::memory_order_release);
        return true;
    }

    /// Consumer thread only. False when empty. Wait-free, allocation-free.
    bool pop(T& out) noexcept {
        const std::uint64_t head = m_head.load(std::memory_order_relaxed);
        if (head == m_tail.load(std::memory_order_acquire)) {
            return false;
        }
        out = m_slots[head & (Capacity - 1)];
        m_head.store(head + 1, std::memory_order_release);
        return true;
    }

    /// Approximate from either thread.
    std::size_t size() const noexcept {
        return static_cast<std::size_t>(m_tail.load(std::memory_order_acquire) -
                                        m_head.load(std::memory_order_acquire));
    }
    static constexpr std::size_t capacity() noexcept { return Capacity; }
    /// Pushes rejected because the queue was full.
    std::uint64_t dropped() const noexcept { return m_dropped.load(std::memory_order_relaxed); }

private:
    // Producer and consumer indices on separate cache lines (no false sharing).
    alignas(64) std::atomic<std::uint64_t> m_head{0};
    alignas(64) std::atomic<std::uint64_t> m_tail{0};
    alignas(64) std::atomic<std::uint64_t> m_dropped{0};
    std::array<T, Capacity> m_slots{};
};

}  // namespace magcal::daemon
