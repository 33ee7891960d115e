// SPDX-License-Identifier: Apache-2.0
#pragma once
#include <cstddef>

namespace magcal::rm3100::test {
/// Count calls of the global operator new while armed (this test binary only).
void armAllocationCounter(bool on) noexcept;
void resetAllocationCount() noexcept;
std::size_t allocationCount() noexcept;
}  // namespace magcal::rm3100::test
