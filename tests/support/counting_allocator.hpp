// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file counting_allocator.hpp
/// @brief Test helper: counts heap allocations made through global operator new (every form,
/// including aligned and nothrow) while a scope is active. Link `magcal_test_counting_allocator`
/// (an OBJECT library) into the test executable; it replaces the global operators.
///
///     magcal::test::AllocationScope scope;
///     hotPath();
///     EXPECT_EQ(scope.allocations(), 0U);
///
/// Counting is process-wide but only on while at least one scope is alive, so gtest's own
/// allocations outside the scope do not count. Not thread-aware: keep other threads quiet.

#include <cstddef>

namespace magcal::test {

/// Total allocations since the process started (counted only while a scope is active).
std::size_t allocationCount() noexcept;
/// Total bytes requested by those allocations.
std::size_t allocatedBytes() noexcept;
/// Deallocations counted while a scope is active.
std::size_t deallocationCount() noexcept;

/// Turns counting on for its lifetime and reports what happened inside it.
class AllocationScope {
public:
    AllocationScope() noexcept;
    ~AllocationScope();
    AllocationScope(const AllocationScope&) = delete;
    AllocationScope& operator=(const AllocationScope&) = delete;

    /// Allocations made since this scope began.
    std::size_t allocations() const noexcept;
    /// Bytes requested since this scope began.
    std::size_t bytes() const noexcept;
    /// Deallocations since this scope began.
    std::size_t deallocations() const noexcept;

private:
    std::size_t m_startCount;
    std::size_t m_startBytes;
    std::size_t m_startFrees;
};

}  // namespace magcal::test
