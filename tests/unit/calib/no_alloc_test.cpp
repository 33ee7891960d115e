// The streaming hot path (SgdStream::update, RlsEstimator::update/estimate, Screening::check,
// linearise, apply) must not allocate: a counting global operator new proves it.
#include <atomic>
#include <cstdlib>
#include <new>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "calib/calib.hpp"
#include "synthetic.hpp"

// The replacement operators pair malloc with free; GCC cannot see that across inlining.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"

namespace {
std::atomic<long> g_allocations{0};
}  // namespace

void* operator new(std::size_t n) {
    ++g_allocations;
    if (void* p = std::malloc(n == 0 ? 1 : n)) {
        return p;
    }
    throw std::bad_alloc();
}
void* operator new[](std::size_t n) {
    ++g_allocations;
    if (void* p = std::malloc(n == 0 ? 1 : n)) {
        return p;
    }
    throw std::bad_alloc();
}
void operator delete(void* p) noexcept {
    std::free(p);
}
void operator delete[](void* p) noexcept {
    std::free(p);
}
void operator delete(void* p, std::size_t) noexcept {
    std::free(p);
}
void operator delete[](void* p, std::size_t) noexcept {
    std::free(p);
}

namespace magcal::calib {
namespace {

TEST(NoAlloc, StreamingUpdatesDoNotAllocate) {
    std::mt19937_64 rng(1);
    test::SynthConfig cfg;
    cfg.n = 500;
    cfg.hkCount = 2;
    const ModelSpec spec{ModelKind::SYM, 2};
    const std::vector<Observation> data = test::synthesize(test::standardTruth(spec), cfg, rng);
    SgdStream sgd(spec, SgdStreamConfig{});
    SgdStreamConfig pre;
    pre.preconditioned = true;
    pre.biasLearningRate = 0.05;
    SgdStream sgdPre(spec, pre);
    RlsEstimator rls(ModelSpec{ModelKind::SYM, 0});
    Screening screen;
    CalibrationParams current;
    CalibrationParams est;
    Linearisation lin;
    double sink = 0.0;
    const long before = g_allocations.load();
    for (const Observation& o : data) {
        sgd.update(o);
        sgdPre.update(o);
        rls.update(o);
        ScreenInput in;
        in.obs = o;
        screen.check(in, current);
        linearise(spec, current, o, lin);
        sink += apply(sgd.params(), o).norm();
    }
    sgd.flush();
    const bool ok = rls.estimate(est);
    const long after = g_allocations.load();
    EXPECT_EQ(after - before, 0) << "allocations on the streaming path";
    EXPECT_TRUE(ok);
    EXPECT_TRUE(std::isfinite(sink));
    EXPECT_EQ(sgd.samples(), data.size());
    // Sanity: the counter works.
    const long b2 = g_allocations.load();
    std::vector<int>* v = new std::vector<int>(10);
    delete v;
    EXPECT_GE(g_allocations.load() - b2, 2);
}

}  // namespace
}  // namespace magcal::calib
