// SPDX-License-Identifier: Apache-2.0
#include "app/spsc_queue.hpp"

#include <thread>

#include <gtest/gtest.h>

#include "app/orbit_buffer.hpp"
#include "counting_allocator.hpp"

namespace magcal::daemon {
namespace {

TEST(SpscQueue, FifoOrderFullAndEmpty) {
    SpscQueue<int, 4> q;
    int out = -1;
    EXPECT_FALSE(q.pop(out));
    EXPECT_EQ(out, -1);
    for (int i = 0; i < 4; ++i) {
        EXPECT_TRUE(q.push(i));
    }
    EXPECT_FALSE(q.push(99));  // full: rejected and counted, never blocks
    EXPECT_EQ(q.dropped(), 1U);
    EXPECT_EQ(q.size(), 4U);
    for (int i = 0; i < 4; ++i) {
        ASSERT_TRUE(q.pop(out));
        EXPECT_EQ(out, i);
    }
    EXPECT_FALSE(q.pop(out));
    // Wrap-around many times.
    for (int i = 0; i < 1000; ++i) {
        ASSERT_TRUE(q.push(i));
        ASSERT_TRUE(q.pop(out));
        ASSERT_EQ(out, i);
    }
    EXPECT_EQ(q.size(), 0U);
}

TEST(SpscQueue, CarriesOrbitStatesWithoutAllocating) {
    SpscQueue<OrbitState, 16> q;
    magcal::test::AllocationScope scope;
    OrbitState s;
    for (int i = 0; i < 1000; ++i) {
        s.t_unix_s = i;
        ASSERT_TRUE(q.push(s));
        OrbitState out;
        ASSERT_TRUE(q.pop(out));
        ASSERT_EQ(out.t_unix_s, i);
    }
    EXPECT_EQ(scope.allocations(), 0U);
}

TEST(SpscQueue, TwoThreadsDeliverEveryItemInOrder) {
    constexpr std::uint64_t N = 50'000;
    SpscQueue<std::uint64_t, 1024> q;  // large: few hand-offs on a loaded machine
    std::uint64_t received = 0;
    std::uint64_t outOfOrder = 0;
    std::thread consumer([&] {
        std::uint64_t expected = 0;
        std::uint64_t v = 0;
        while (expected < N) {
            if (q.pop(v)) {
                outOfOrder += (v != expected);
                expected = v + 1;
                ++received;
            } else {
                std::this_thread::yield();
            }
        }
    });
    std::uint64_t retries = 0;
    for (std::uint64_t i = 0; i < N; ++i) {
        while (!q.push(i)) {
            ++retries;
            std::this_thread::yield();
        }
    }
    consumer.join();
    EXPECT_EQ(received, N);
    EXPECT_EQ(outOfOrder, 0U);
    EXPECT_EQ(q.dropped(), retries);  // every rejected push was counted
}

}  // namespace
}  // namespace magcal::daemon
