// SPDX-License-Identifier: Apache-2.0
// Policy::onSample must not allocate, also on the samples where it activates a set, rolls one
// back, publishes a candidate, blocks an activation or switches a comparison phase: a counting
// global operator new proves it (own executable so the replacement does not affect the others).
#include <atomic>
#include <cstdlib>
#include <new>
#include <vector>

#include <gtest/gtest.h>

#include "counting_allocator.hpp"

#include "synthetic.hpp"

namespace {
// Counting on for the whole run: the tests compare readings taken before and after.
const magcal::test::AllocationScope g_countingScope;
long allocationsSoFar() {
    return static_cast<long>(magcal::test::allocationCount());
}
}  // namespace

namespace {
using namespace policy_test;

pol::PolicyConfig cfg(pol::Mode mode) {
    pol::PolicyConfig c;
    c.mode = mode;
    c.holdoutEvery = 5;
    c.minValidationSamples = 50;
    return c;
}

std::vector<pol::SampleInput> stream(std::uint64_t seed, std::size_t n, bool degenerate = false) {
    Generator g(seed);
    g.degenerate = degenerate;
    std::vector<pol::SampleInput> v;
    v.reserve(n);
    for (std::size_t i = 0; i < n; ++i) {
        v.push_back(g.next());
    }
    return v;
}

/// Run the samples with allocation counting; count the events of each kind.
long run(pol::Policy& p, const std::vector<pol::SampleInput>& samples,
         const CalibrationParams* learned, std::array<int, 16>& kinds) {
    pol::Event e;
    const long before = allocationsSoFar();
    for (const pol::SampleInput& s : samples) {
        pol::SampleInput in = s;
        in.learned = learned;
        const pol::SampleOutcome o = p.onSample(in);
        if (o.inUse == nullptr) {
            ++kinds[15];
        }
        while (p.popEvent(e)) {
            ++kinds[static_cast<std::size_t>(e.kind)];
        }
    }
    return allocationsSoFar() - before;
}

TEST(PolicyNoAlloc, OnSampleAllocatesNothingOnAnyPath) {
    const auto good = stream(1, 3000);
    const auto degenerate = stream(2, 1000, true);
    const CalibrationParams learned = truthSet();
    std::array<int, 16> kinds{};

    // auto: activation, then probation
    pol::Policy a(cfg(pol::Mode::AUTO), wrongSet());
    a.setLearnedObservability(pol::ObservabilitySummary{true, 10.0, 0, {}});
    EXPECT_EQ(run(a, good, &learned, kinds), 0);
    EXPECT_GE(kinds[static_cast<std::size_t>(pol::EventKind::ACTIVATED)], 1);

    // manual: candidate; then a bad activation rolled back
    pol::Policy m(cfg(pol::Mode::MANUAL), truthSet());
    m.setLearnedObservability(pol::ObservabilitySummary{true, 10.0, 0, {}});
    const CalibrationParams better = truthSet();
    pol::Command load;
    load.commandId = 1;
    load.kind = pol::CommandKind::LOAD;
    load.setA = truthSet();
    load.setA.offset_nT.x() += 9000.0;
    ASSERT_TRUE(m.handle(load, 0.0).accepted);
    pol::Command act;
    act.commandId = 2;
    act.kind = pol::CommandKind::ACTIVATE;
    ASSERT_TRUE(m.handle(act, 0.0).accepted);
    EXPECT_EQ(run(m, good, &better, kinds), 0);
    EXPECT_GE(kinds[static_cast<std::size_t>(pol::EventKind::ROLLED_BACK)], 1);
    EXPECT_GE(kinds[static_cast<std::size_t>(pol::EventKind::CANDIDATE)], 1);

    // blocked by the gate (message formatting with the weak parameter names)
    pol::Policy b(cfg(pol::Mode::AUTO), wrongSet());
    pol::ObservabilitySummary weak{true, 1e9, 2, {}};
    std::snprintf(weak.weakParameters.data(), weak.weakParameters.size(), "M22,o_y");
    b.setLearnedObservability(weak);
    EXPECT_EQ(run(b, degenerate, &learned, kinds), 0);
    EXPECT_GE(kinds[static_cast<std::size_t>(pol::EventKind::ACTIVATION_BLOCKED)], 1);

    // comparison phases and the final figures
    pol::Policy c(cfg(pol::Mode::AUTO), wrongSet());
    pol::Command cmp;
    cmp.commandId = 3;
    cmp.kind = pol::CommandKind::COMPARE;
    cmp.setA = wrongSet();
    cmp.setB = truthSet();
    cmp.compareOrbits = 2;
    ASSERT_TRUE(c.handle(cmp, 0.0).accepted);
    EXPECT_EQ(run(c, good, &learned, kinds), 0);
    EXPECT_EQ(kinds[static_cast<std::size_t>(pol::EventKind::COMPARE_DONE)], 1);
    EXPECT_EQ(kinds[15], 0);
}

}  // namespace
