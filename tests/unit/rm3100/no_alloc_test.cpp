// SPDX-License-Identifier: Apache-2.0
// Proves the per-sample path allocates nothing: a counting global operator new
// (tests/support/counting_allocator.hpp) is armed around Rm3100::read() under normal
// operation and under faults.
#include <vector>

#include "counting_allocator.hpp"
#include "rm3100/rm3100.hpp"
#include "test_helpers.hpp"

namespace magcal::rm3100 {
namespace {

TEST(Rm3100NoAlloc, CounterSeesAllocations) {
    std::vector<int>* p = nullptr;
    std::size_t n = 0;
    {
        const ::magcal::test::AllocationScope scope;
        p = new std::vector<int>(100);
        n = scope.allocations();
    }
    delete p;
    EXPECT_GE(n, 1u);  // at least the buffer (new-expressions may be elided)
}

TEST(Rm3100NoAlloc, ReadAllocatesNothingInAnyModeOrFault) {
    for (Mode m : {Mode::CONTINUOUS, Mode::POLL}) {
        EmulatorConfig ecfg;
        ecfg.noise_nT = 15.0;
        auto emu = test::makeEmulator(ecfg, test::constantField({20'000.0, 1'000.0, -30'000.0}));
        Rm3100Config cfg;
        cfg.mode = m;
        cfg.maxConsecutiveFailures = 3;
        Rm3100 dev(*emu, *emu, cfg, emu.get());
        ASSERT_TRUE(dev.init().has_value());
        EmulatorFaults none{};
        EmulatorFaults stuck;
        stuck.drdy = EmulatorFaults::Drdy::STUCK_LOW;
        EmulatorFaults flips;
        flips.misoBitFlipProbability = 1e-3;
        EmulatorFaults dead;
        dead.bus = EmulatorFaults::Bus::DEAD_ONES;
        std::size_t n = 0;
        {
            const ::magcal::test::AllocationScope scope;
            for (EmulatorFaults* f : {&none, &stuck, &flips, &dead, &none}) {
                emu->setFaults(*f);
                emu->upsetRegister(addr(Reg::TMRC), 0x01);
                for (int i = 0; i < 100; ++i) {
                    (void)dev.read();
                }
            }
            n = scope.allocations();
        }
        EXPECT_EQ(n, 0u);
        EXPECT_GT(dev.health().samples, 200u);       // the loop really read samples
        EXPECT_GT(dev.health().readFailures, 0u);    // and really went through the faults
        EXPECT_GE(dev.health().registerUpsets, 1u);  // and the repair path
    }
}

}  // namespace
}  // namespace magcal::rm3100
