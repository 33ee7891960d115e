// The streaming hot path (SgdStream::update, RlsEstimator::update/estimate, Screening::check,
// linearise, apply) must not allocate: a counting global operator new proves it.
#include <atomic>
#include <cstdlib>
#include <new>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "counting_allocator.hpp"

#include "calib/calib.hpp"
#include "synthetic.hpp"

namespace {
// Counting on for the whole run: the tests compare readings taken before and after.
const magcal::test::AllocationScope g_countingScope;
long allocationsSoFar() {
    return static_cast<long>(magcal::test::allocationCount());
}
}  // namespace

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
    const long before = allocationsSoFar();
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
    const long after = allocationsSoFar();
    EXPECT_EQ(after - before, 0) << "allocations on the streaming path";
    EXPECT_TRUE(ok);
    EXPECT_TRUE(std::isfinite(sink));
    EXPECT_EQ(sgd.samples(), data.size());
    // Sanity: the counter works.
    const long b2 = allocationsSoFar();
    std::vector<int>* v = new std::vector<int>(10);
    delete v;
    EXPECT_GE(allocationsSoFar() - b2, 2);
}

TEST(NoAlloc, RlsWithHkTermsDoesNotAllocate) {
    // The daemon's shadow RLS with housekeeping channels: update, estimate, state and restore.
    std::mt19937_64 rng(2);
    test::SynthConfig cfg;
    cfg.n = 500;
    cfg.hkCount = 3;
    const ModelSpec spec{ModelKind::SYM, 3};
    const std::vector<Observation> data = test::synthesize(test::standardTruth(spec), cfg, rng);
    RlsEstimator rls(spec, Eigen::Matrix3d::Identity(), RlsHk::ESTIMATE);
    RlsEstimator copy(spec, Eigen::Matrix3d::Identity(), RlsHk::ESTIMATE);
    RlsEstimator bias(ModelSpec{ModelKind::BIAS, 1}, Eigen::Matrix3d::Identity(), RlsHk::ESTIMATE);
    CalibrationParams est;
    CalibrationParams estBias;
    const long before = allocationsSoFar();
    for (const Observation& o : data) {
        rls.update(o);
        bias.update(o);
    }
    const bool ok = rls.estimate(est);
    const bool okBias = bias.estimate(estBias);
    const bool restored = copy.restore(rls.state());
    const long after = allocationsSoFar();
    EXPECT_EQ(after - before, 0) << "allocations on the +hk rls path";
    EXPECT_TRUE(ok);
    EXPECT_TRUE(okBias);
    EXPECT_TRUE(restored);
    EXPECT_EQ(est.hkCount, 3);
}

TEST(NoAlloc, ColdStartWindowAndCalibratedCovarianceDoNotAllocate) {
    // The daemon's per-sample work for the cold start and the published covariance.
    std::mt19937_64 rng(3);
    test::SynthConfig cfg;
    cfg.n = 600;
    const ModelSpec spec{ModelKind::SYM, 0};
    const std::vector<Observation> data = test::synthesize(test::standardTruth(spec), cfg, rng);
    const Eigen::MatrixXd cov = Eigen::MatrixXd::Identity(9, 9) * 1e-6;
    BootstrapWindow window(500, spec);  // allocated here, at "start-up"
    Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
    std::size_t added = 0;
    const long before = allocationsSoFar();
    for (const Observation& o : data) {
        added += window.add(o) ? 1U : 0U;
        sum += calibratedCovariance(spec, test::standardTruth(spec), cov, o);
    }
    const long after = allocationsSoFar();
    EXPECT_EQ(after - before, 0) << "allocations in BootstrapWindow::add / calibratedCovariance";
    EXPECT_EQ(added, 500u);
    EXPECT_TRUE(sum.allFinite());
    EXPECT_GT(sum.trace(), 0.0);
}

}  // namespace
}  // namespace magcal::calib
