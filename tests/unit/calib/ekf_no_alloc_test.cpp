// The EKF's update/inflate/state/restore and the change detector's update are on the daemon's
// hot path: a counting global operator new proves they do not allocate.
#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "counting_allocator.hpp"

#include "calib/calib.hpp"
#include "calib/change_detector.hpp"
#include "calib/ekf.hpp"
#include "synthetic.hpp"

namespace {
const magcal::test::AllocationScope g_countingScope;
long allocationsSoFar() {
    return static_cast<long>(magcal::test::allocationCount());
}
}  // namespace

namespace magcal::calib {
namespace {

TEST(EkfNoAlloc, UpdateInflateCheckpointAndDetectorDoNotAllocate) {
    std::mt19937_64 rng(4);
    test::SynthConfig cfg;
    cfg.n = 500;
    cfg.hkCount = 3;
    const ModelSpec spec{ModelKind::SYM, 3};
    const std::vector<Observation> data = test::synthesize(test::standardTruth(spec), cfg, rng);
    EkfConfig iterated;
    iterated.iterations = 3;
    EkfEstimator ekf(spec);
    EkfEstimator ekfIterated(spec, iterated);
    EkfEstimator bias(ModelSpec{ModelKind::BIAS, 0});
    EkfEstimator copy(spec);
    ChangeDetector det;
    int accepted = 0;
    int events = 0;
    const long before = allocationsSoFar();
    for (const Observation& o : data) {
        accepted += ekf.update(o) == UpdateCode::ACCEPTED ? 1 : 0;
        ekfIterated.update(o);
        bias.update(o);
        events += det.update(ekf.lastInnovation_nT(), std::sqrt(ekf.lastInnovationVariance_nT2()),
                             o.t_unix_s)
                      ? 1
                      : 0;
    }
    ekf.inflate(10.0, EKF_OFFSETS | EKF_HK);
    const bool restored = copy.restore(ekf.state());
    const long after = allocationsSoFar();
    EXPECT_EQ(after - before, 0) << "allocations on the EKF / detector hot path";
    EXPECT_EQ(accepted, 500);
    EXPECT_TRUE(restored);
    EXPECT_TRUE(std::isfinite(det.cusumSpread())) << events << " events";
    EXPECT_TRUE(ekfIterated.values().allFinite());
    // Sanity: the counter works.
    const long b2 = allocationsSoFar();
    std::vector<int>* v = new std::vector<int>(10);
    delete v;
    EXPECT_GE(allocationsSoFar() - b2, 2);
}

}  // namespace
}  // namespace magcal::calib
