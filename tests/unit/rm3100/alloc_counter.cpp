// SPDX-License-Identifier: Apache-2.0
// A counting global operator new for this test binary. In its own translation unit so the
// compiler cannot inline new/delete pairs across it (GCC's -Wmismatched-new-delete).
#include "alloc_counter.hpp"

#include <atomic>
#include <cstdlib>
#include <new>

namespace {
std::atomic<bool> g_armed{false};
std::atomic<std::size_t> g_allocations{0};
}  // namespace

namespace magcal::rm3100::test {
void armAllocationCounter(bool on) noexcept {
    g_armed.store(on, std::memory_order_relaxed);
}
void resetAllocationCount() noexcept {
    g_allocations.store(0, std::memory_order_relaxed);
}
std::size_t allocationCount() noexcept {
    return g_allocations.load(std::memory_order_relaxed);
}
}  // namespace magcal::rm3100::test

void* operator new(std::size_t n) {
    if (g_armed.load(std::memory_order_relaxed)) {
        g_allocations.fetch_add(1, std::memory_order_relaxed);
    }
    if (void* p = std::malloc(n == 0 ? 1 : n)) {
        return p;
    }
    throw std::bad_alloc();
}
void operator delete(void* p) noexcept {
    std::free(p);
}
void operator delete(void* p, std::size_t) noexcept {
    std::free(p);
}
