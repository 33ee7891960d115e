/// @file no_allocation_test.cpp
/// @brief Proves that evaluation allocates nothing: this binary replaces the global operator
/// new with a counting one and evaluates every kind of model many times.

#include <gtest/gtest.h>

#include "counting_allocator.hpp"

#include <atomic>
#include <cstdlib>
#include <new>
#include <vector>

#include "field/model_catalogue.hpp"
#include "field_test_support.hpp"
#include "geo/geodetic.hpp"

namespace {
// Counting on for the whole run: the tests compare readings taken before and after.
const magcal::test::AllocationScope g_countingScope;
long allocationsSoFar() {
    return static_cast<long>(magcal::test::allocationCount());
}
}  // namespace

namespace magcal::field {
namespace {

TEST(NoAllocation, CountingOperatorNewSeesAllocations) {
    const long before = allocationsSoFar();
    auto* v = new std::vector<int>(10);
    delete v;
    // >= 1: GCC may elide the new-expression of the vector object itself, never its buffer.
    EXPECT_GE(allocationsSoFar() - before, 1) << "the counter must work for the proof to hold";
}

TEST(NoAllocation, EvaluationAllocatesNothing) {
    const std::vector<std::filesystem::path> dirs{test::dataDir()};
    auto autoSet = ModelSet::load("auto", dirs);
    auto hr = ModelSet::load("wmmhr2025", dirs);
    auto igrf = ModelSet::load("igrf14", dirs);
    ASSERT_TRUE(autoSet && hr && igrf);
    FieldSample s;
    long ok = 0;
    const long before = allocationsSoFar();
    for (int i = 0; i < 300; ++i) {
        const double lat = -89.0 + 0.59 * i;
        const double lon = -180.0 + 1.2 * i;
        const double alt = (i % 60) * 10000.0;  // 0 .. 590 km, inside every model
        ok += autoSet->at({2016.0 + 0.045 * i, {lat, lon, alt}}, s) == FieldStatus::OK;
        ok += igrf->at({1900.0 + 0.4 * i, {lat, lon, alt}}, s) == FieldStatus::OK;
        if (i % 10 == 0) {
            ok += hr->at({2026.0, {lat, lon, alt}}, s) == FieldStatus::OK;
        }
        // Error paths and extrapolation must not allocate either.
        (void)autoSet->at({2040.0, {lat, lon, alt}}, s);
        (void)autoSet->at({2026.0, {lat, lon, 1.0e7}}, s, {true, true});
        // The magnitude-only entry points, also on their exact-height fallback path.
        FieldMagnitude m;
        ok += autoSet->magnitudeAt({2016.0 + 0.045 * i, {lat, lon, alt}}, m) == FieldStatus::OK;
        const Eigen::Vector3d pos = *geo::geodeticToItrs({lat, lon, alt});
        ok += autoSet->magnitudeAtItrs(2016.0 + 0.045 * i, pos, m) == FieldStatus::OK;
        const Eigen::Vector3d high = *geo::geodeticToItrs({lat, lon, 850000.0});
        (void)autoSet->magnitudeAtItrs(2026.0, high, m);
    }
    const long allocations = allocationsSoFar() - before;
    EXPECT_EQ(ok, 1230);
    EXPECT_EQ(allocations, 0);
}

}  // namespace
}  // namespace magcal::field
