// SPDX-License-Identifier: Apache-2.0
#include "counting_allocator.hpp"

#include <atomic>
#include <cstdlib>
#include <new>

namespace {

std::atomic<int> g_active{0};
std::atomic<std::size_t> g_count{0};
std::atomic<std::size_t> g_bytes{0};
std::atomic<std::size_t> g_frees{0};

void* allocate(std::size_t size, std::size_t alignment) {
    if (g_active.load(std::memory_order_relaxed) > 0) {
        g_count.fetch_add(1, std::memory_order_relaxed);
        g_bytes.fetch_add(size, std::memory_order_relaxed);
    }
    if (size == 0) {
        size = 1;
    }
    void* p = nullptr;
    if (alignment > alignof(std::max_align_t)) {
        const std::size_t rounded = (size + alignment - 1) / alignment * alignment;
        p = std::aligned_alloc(alignment, rounded);
    } else {
        p = std::malloc(size);
    }
    return p;
}

void release(void* p) noexcept {
    if (p != nullptr && g_active.load(std::memory_order_relaxed) > 0) {
        g_frees.fetch_add(1, std::memory_order_relaxed);
    }
    std::free(p);
}

void* allocateOrThrow(std::size_t size, std::size_t alignment) {
    void* p = allocate(size, alignment);
    if (p == nullptr) {
        throw std::bad_alloc();
    }
    return p;
}

}  // namespace

// The replaceable global allocation functions ([new.delete]).
void* operator new(std::size_t size) {
    return allocateOrThrow(size, 0);
}
void* operator new[](std::size_t size) {
    return allocateOrThrow(size, 0);
}
void* operator new(std::size_t size, std::align_val_t al) {
    return allocateOrThrow(size, static_cast<std::size_t>(al));
}
void* operator new[](std::size_t size, std::align_val_t al) {
    return allocateOrThrow(size, static_cast<std::size_t>(al));
}
void* operator new(std::size_t size, const std::nothrow_t&) noexcept {
    return allocate(size, 0);
}
void* operator new[](std::size_t size, const std::nothrow_t&) noexcept {
    return allocate(size, 0);
}
void* operator new(std::size_t size, std::align_val_t al, const std::nothrow_t&) noexcept {
    return allocate(size, static_cast<std::size_t>(al));
}
void* operator new[](std::size_t size, std::align_val_t al, const std::nothrow_t&) noexcept {
    return allocate(size, static_cast<std::size_t>(al));
}
void operator delete(void* p) noexcept {
    release(p);
}
void operator delete[](void* p) noexcept {
    release(p);
}
void operator delete(void* p, std::size_t) noexcept {
    release(p);
}
void operator delete[](void* p, std::size_t) noexcept {
    release(p);
}
void operator delete(void* p, std::align_val_t) noexcept {
    release(p);
}
void operator delete[](void* p, std::align_val_t) noexcept {
    release(p);
}
void operator delete(void* p, std::size_t, std::align_val_t) noexcept {
    release(p);
}
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept {
    release(p);
}
void operator delete(void* p, const std::nothrow_t&) noexcept {
    release(p);
}
void operator delete[](void* p, const std::nothrow_t&) noexcept {
    release(p);
}
void operator delete(void* p, std::align_val_t, const std::nothrow_t&) noexcept {
    release(p);
}
void operator delete[](void* p, std::align_val_t, const std::nothrow_t&) noexcept {
    release(p);
}

namespace magcal::test {

std::size_t allocationCount() noexcept {
    return g_count.load();
}
std::size_t allocatedBytes() noexcept {
    return g_bytes.load();
}
std::size_t deallocationCount() noexcept {
    return g_frees.load();
}

AllocationScope::AllocationScope() noexcept
    : m_startCount(g_count.load()), m_startBytes(g_bytes.load()), m_startFrees(g_frees.load()) {
    g_active.fetch_add(1);
}

AllocationScope::~AllocationScope() {
    g_active.fetch_sub(1);
}

std::size_t AllocationScope::allocations() const noexcept {
    return g_count.load() - m_startCount;
}
std::size_t AllocationScope::bytes() const noexcept {
    return g_bytes.load() - m_startBytes;
}
std::size_t AllocationScope::deallocations() const noexcept {
    return g_frees.load() - m_startFrees;
}

}  // namespace magcal::test
