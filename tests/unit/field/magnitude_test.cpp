/// @file magnitude_test.cpp
/// @brief The magnitude-only entry points: `magnitudeAt` gives F bit for bit equal to `at()`,
/// `magnitudeAtItrs` (no geodetic conversion) agrees with `at()` at the geodetic point of the
/// same ITRS position to rounding, and both return `at()`'s status and warnings on every
/// validity path (time, height near and beyond both limits, NaN, the Earth's centre).

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "field/model_catalogue.hpp"
#include "field/reference_field.hpp"
#include "field_test_support.hpp"
#include "geo/geodetic.hpp"

namespace magcal::field {
namespace {

ModelSet loadSet(const std::string& name) {
    const std::vector<std::filesystem::path> dirs{test::dataDir()};
    auto s = ModelSet::load(name, dirs);
    EXPECT_TRUE(s.has_value()) << (s ? "" : s.error().message);
    if (!s) {
        std::abort();
    }
    return std::move(*s);
}

TEST(FieldMagnitude, GeodeticMagnitudeIsBitIdenticalToAt) {
    const ModelSet set = loadSet("auto");
    std::mt19937_64 rng(4);
    std::uniform_real_distribution<double> lat(-90.0, 90.0), lon(-540.0, 540.0),
        alt(-1000.0, 850000.0), year(2015.0, 2030.0);
    int ok = 0;
    for (int i = 0; i < 2000; ++i) {
        const FieldQuery q{year(rng), {lat(rng), lon(rng), alt(rng)}};
        FieldSample full;
        FieldMagnitude mag;
        const FieldStatus a = set.at(q, full);
        const FieldStatus b = set.magnitudeAt(q, mag);
        ASSERT_EQ(a, b) << "query " << i;
        ASSERT_EQ(a, FieldStatus::OK);
        EXPECT_EQ(mag.F_nT, full.F_nT) << "F must be the same bits, query " << i;
        EXPECT_EQ(mag.sigmaF_nT, full.sigmaF_nT);
        EXPECT_EQ(mag.model, full.model);
        EXPECT_EQ(mag.warnings, full.warnings);
        ++ok;
    }
    EXPECT_EQ(ok, 2000);
}

TEST(FieldMagnitude, GeodeticMagnitudeSharesAtsChecksAndWarnings) {
    const ModelSet set = loadSet("auto");
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const std::vector<FieldQuery> queries{
        {2040.0, {10.0, 20.0, 400000.0}}, {2026.0, {10.0, 20.0, 900000.0}},
        {2026.0, {10.0, 20.0, -2000.0}},  {2026.0, {91.0, 20.0, 400000.0}},
        {nan, {10.0, 20.0, 400000.0}},    {2026.0, {10.0, nan, 400000.0}},
        {2026.0, {10.0, 20.0, 850000.0}}, {2026.0, {10.0, 20.0, -1000.0}},
        {2030.0, {-90.0, 180.0, 1000.0}}, {2015.0, {90.0, -180.0, 0.0}}};
    for (const ExtrapolationPolicy policy :
         {ExtrapolationPolicy{}, ExtrapolationPolicy{true, false},
          ExtrapolationPolicy{true, true}}) {
        for (std::size_t i = 0; i < queries.size(); ++i) {
            FieldSample full;
            FieldMagnitude mag;
            const FieldStatus a = set.at(queries[i], full, policy);
            const FieldStatus b = set.magnitudeAt(queries[i], mag, policy);
            ASSERT_EQ(a, b) << "query " << i << " allowTime " << policy.allowTime;
            if (a == FieldStatus::OK) {
                EXPECT_EQ(mag.F_nT, full.F_nT);
                EXPECT_EQ(mag.warnings, full.warnings) << "query " << i;
            }
        }
    }
}

/// at() at the geodetic point of pos (what the replay used to do), for comparison.
FieldStatus viaGeodetic(const ModelSet& set, double year, const Eigen::Vector3d& pos,
                        FieldSample& out, const ExtrapolationPolicy& policy = {}) {
    auto g = geo::itrsToGeodetic(pos);
    if (!g) {
        return FieldStatus::NON_FINITE_INPUT;
    }
    return set.at(FieldQuery{year, *g}, out, policy);
}

TEST(FieldMagnitude, ItrsMagnitudeAgreesWithAtToRounding) {
    for (const char* name : {"auto", "igrf14"}) {
        SCOPED_TRACE(name);
        const ModelSet set = loadSet(name);
        std::mt19937_64 rng(7);
        std::uniform_real_distribution<double> lat(-90.0, 90.0), lon(-180.0, 180.0),
            alt(0.0, 590000.0), year(2015.0, 2030.0);  // igrf14 ends at 600 km
        double maxDiff = 0.0;
        for (int i = 0; i < 2000; ++i) {
            const geo::GeodeticPoint p{lat(rng), lon(rng), alt(rng)};
            const Eigen::Vector3d pos = *geo::geodeticToItrs(p);
            const double y = year(rng);
            FieldSample full;
            FieldMagnitude mag;
            ASSERT_EQ(viaGeodetic(set, y, pos, full), FieldStatus::OK);
            ASSERT_EQ(set.magnitudeAtItrs(y, pos, mag), FieldStatus::OK) << "point " << i;
            EXPECT_EQ(mag.model, full.model);
            EXPECT_EQ(mag.sigmaF_nT, full.sigmaF_nT);
            maxDiff = std::max(maxDiff, std::abs(mag.F_nT - full.F_nT));
        }
        // Both evaluate the same sums at the same point; only the axes of the final 3-vector
        // (and the position's round trip through geodetic) differ: a few ulps of ~50000 nT.
        EXPECT_LT(maxDiff, 1e-9) << "max |F_itrs - F_at| = " << maxDiff << " nT";
        std::printf("[ %s ] max |F_itrs - F_at| over 2000 points = %.3g nT\n", name, maxDiff);
    }
}

TEST(FieldMagnitude, ItrsMagnitudeHasAtsStatusAtEveryLimit) {
    const ModelSet set = loadSet("auto");
    std::vector<std::pair<double, geo::GeodeticPoint>> cases;
    // Heights around both limits (-1000 m, 850000 m) at latitudes where r - a and r - b differ
    // most from h (equator, pole, mid-latitude): the bounds straddle the limit and the exact
    // conversion decides.
    for (double latDeg : {0.0, 45.0, -60.0, 89.9, 90.0}) {
        for (double h : {-5000.0, -1000.5, -999.5, 0.0, 849999.5, 850000.5, 860000.0, 2.0e7}) {
            cases.push_back({2026.5, {latDeg, 33.0, h}});
        }
    }
    for (double y : {2014.9, 2015.0, 2029.99, 2030.0, 2030.01, 2045.0}) {
        cases.push_back({y, {10.0, 20.0, 500000.0}});
    }
    for (const ExtrapolationPolicy policy :
         {ExtrapolationPolicy{}, ExtrapolationPolicy{true, false}, ExtrapolationPolicy{false, true},
          ExtrapolationPolicy{true, true}}) {
        for (std::size_t i = 0; i < cases.size(); ++i) {
            const Eigen::Vector3d pos = *geo::geodeticToItrs(cases[i].second);
            FieldSample full;
            FieldMagnitude mag;
            const FieldStatus a = viaGeodetic(set, cases[i].first, pos, full, policy);
            const FieldStatus b = set.magnitudeAtItrs(cases[i].first, pos, mag, policy);
            ASSERT_EQ(a, b) << "case " << i << " lat " << cases[i].second.lat_deg << " h "
                            << cases[i].second.alt_m << " year " << cases[i].first;
            if (a == FieldStatus::OK) {
                EXPECT_EQ(mag.warnings, full.warnings) << "case " << i;
                EXPECT_NEAR(mag.F_nT, full.F_nT, 1e-9) << "case " << i;
            }
        }
    }
}

TEST(FieldMagnitude, ItrsMagnitudeRefusesNonFiniteAndTheCentre) {
    const ModelSet set = loadSet("wmm2025");
    FieldMagnitude mag;
    mag.F_nT = -1.0;
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const double inf = std::numeric_limits<double>::infinity();
    EXPECT_EQ(set.magnitudeAtItrs(2026.0, Eigen::Vector3d(nan, 0, 7e6), mag),
              FieldStatus::NON_FINITE_INPUT);
    EXPECT_EQ(set.magnitudeAtItrs(2026.0, Eigen::Vector3d(0, inf, 7e6), mag),
              FieldStatus::NON_FINITE_INPUT);
    EXPECT_EQ(set.magnitudeAtItrs(nan, Eigen::Vector3d(7e6, 0, 0), mag),
              FieldStatus::NON_FINITE_INPUT);
    EXPECT_EQ(set.magnitudeAtItrs(2026.0, Eigen::Vector3d(0, 0, 0), mag),
              FieldStatus::NON_FINITE_INPUT);
    EXPECT_EQ(mag.F_nT, -1.0) << "untouched on failure";
    EXPECT_EQ(set.magnitudeAtItrs(2026.0, Eigen::Vector3d(7e6, 0, 0), mag), FieldStatus::OK);
    EXPECT_GT(mag.F_nT, 10000.0);
    EXPECT_LT(mag.F_nT, 70000.0);
}

}  // namespace
}  // namespace magcal::field
