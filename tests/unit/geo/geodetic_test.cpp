// ITRS <-> WGS84 geodetic round trips and the NED frame.
#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <Eigen/Dense>

#include "geo/geodetic.hpp"
#include "geo/transformer.hpp"

namespace {

using magcal::geo::FrameFault;
using magcal::geo::GeodeticPoint;

constexpr double WGS84_A_M = 6378137.0;
constexpr double WGS84_B_M = 6356752.314245179;

TEST(Geodetic, KnownPoints) {
    auto eq = magcal::geo::geodeticToItrs({0.0, 0.0, 0.0});
    ASSERT_TRUE(eq);
    EXPECT_NEAR((*eq - Eigen::Vector3d(WGS84_A_M, 0, 0)).norm(), 0.0, 1e-9);
    auto np = magcal::geo::geodeticToItrs({90.0, 123.0, 0.0});
    ASSERT_TRUE(np);
    EXPECT_NEAR((*np - Eigen::Vector3d(0, 0, WGS84_B_M)).norm(), 0.0, 1e-6);
    auto sp = magcal::geo::itrsToGeodetic(Eigen::Vector3d(0, 0, -WGS84_B_M - 500e3));
    ASSERT_TRUE(sp);
    EXPECT_EQ(sp->lat_deg, -90.0);
    EXPECT_EQ(sp->lon_deg, 0.0);  // documented: longitude 0 on the axis
    EXPECT_NEAR(sp->alt_m, 500e3, 1e-6);
    auto east = magcal::geo::itrsToGeodetic(Eigen::Vector3d(0, WGS84_A_M + 400e3, 0));
    ASSERT_TRUE(east);
    EXPECT_NEAR(east->lat_deg, 0.0, 1e-12);
    EXPECT_NEAR(east->lon_deg, 90.0, 1e-12);
    EXPECT_NEAR(east->alt_m, 400e3, 1e-6);
    auto dateLine = magcal::geo::itrsToGeodetic(Eigen::Vector3d(-WGS84_A_M, -0.0, 0));
    ASSERT_TRUE(dateLine);
    EXPECT_EQ(dateLine->lon_deg, 180.0);  // (−180, 180]
}

TEST(Geodetic, RoundTripOverAGridIncludingPolesAndTheWmmHeightRange) {
    double maxAngle = 0.0;
    double maxHeight = 0.0;
    int n = 0;
    for (double lat = -90.0; lat <= 90.0; lat += 2.5) {
        for (double lon = -180.0; lon <= 180.0; lon += 7.5) {
            for (double h : {-1000.0, 0.0, 1.0, 1000.0, 100e3, 400e3, 550e3, 850e3}) {
                auto r = magcal::geo::geodeticToItrs({lat, lon, h});
                ASSERT_TRUE(r);
                auto p = magcal::geo::itrsToGeodetic(*r);
                ASSERT_TRUE(p);
                maxHeight = std::max(maxHeight, std::fabs(p->alt_m - h));
                maxAngle = std::max(maxAngle, std::fabs(p->lat_deg - lat));
                if (std::fabs(lat) < 90.0) {
                    const double dLon = std::remainder(p->lon_deg - lon, 360.0);
                    maxAngle = std::max(maxAngle, std::fabs(dLon) * std::cos(lat * M_PI / 180.0));
                    EXPECT_GT(p->lon_deg, -180.0);
                    EXPECT_LE(p->lon_deg, 180.0);
                } else {
                    EXPECT_EQ(p->lon_deg, 0.0);
                }
                auto r2 = magcal::geo::geodeticToItrs(*p);
                ASSERT_TRUE(r2);
                EXPECT_LT((*r2 - *r).norm(), 1e-6);
                ++n;
            }
        }
    }
    EXPECT_EQ(n, 73 * 49 * 8);
    EXPECT_LT(maxAngle, 1e-11);  // degrees: ~1 µm on the ground
    EXPECT_LT(maxHeight, 1e-6);  // metres
}

TEST(Geodetic, RoundTripFromRandomCartesianPoints) {
    std::mt19937_64 rng(42);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    std::uniform_real_distribution<double> radius(10e3, 42164e3);  // deep inside to GEO
    for (int i = 0; i < 20000; ++i) {
        Eigen::Vector3d dir(u(rng), u(rng), u(rng));
        if (dir.norm() < 1e-3) {
            continue;
        }
        const Eigen::Vector3d r = radius(rng) * dir.normalized();
        auto p = magcal::geo::itrsToGeodetic(r);
        ASSERT_TRUE(p);
        auto back = magcal::geo::geodeticToItrs(*p);
        ASSERT_TRUE(back);
        EXPECT_LT((*back - r).norm(), 1e-6) << r.transpose();
    }
}

TEST(Geodetic, NedFrameIsARightHandedLocalFrame) {
    const Eigen::Matrix3d atOrigin = magcal::geo::dcmItrsNed({0.0, 0.0, 0.0});
    EXPECT_LT((atOrigin.col(0) - Eigen::Vector3d(0, 0, 1)).norm(), 1e-15);   // north = +z
    EXPECT_LT((atOrigin.col(1) - Eigen::Vector3d(0, 1, 0)).norm(), 1e-15);   // east = +y
    EXPECT_LT((atOrigin.col(2) - Eigen::Vector3d(-1, 0, 0)).norm(), 1e-15);  // down = −x
    for (double lat : {-90.0, -45.0, 0.0, 33.3, 90.0}) {
        for (double lon : {-170.0, 0.0, 65.0}) {
            const GeodeticPoint p{lat, lon, 400e3};
            const Eigen::Matrix3d m = magcal::geo::dcmItrsNed(p);
            EXPECT_LT((m * m.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(),
                      1e-15);
            EXPECT_NEAR(m.determinant(), 1.0, 1e-15);
            // Down is the ellipsoid normal: moving along it lowers the height and nothing else.
            auto r = magcal::geo::geodeticToItrs(p);
            ASSERT_TRUE(r);
            auto lower = magcal::geo::itrsToGeodetic(*r + 1000.0 * m.col(2));
            ASSERT_TRUE(lower);
            EXPECT_NEAR(lower->alt_m, 399e3, 1e-6);
            EXPECT_NEAR(lower->lat_deg, lat, 1e-9);
        }
    }
}

TEST(Geodetic, BadInputIsAFaultNotACrash) {
    const double nan = std::nan("");
    const double inf = INFINITY;
    EXPECT_EQ(magcal::geo::geodeticToItrs({nan, 0, 0}).error(), FrameFault::NON_FINITE_POSITION);
    EXPECT_EQ(magcal::geo::geodeticToItrs({0, inf, 0}).error(), FrameFault::NON_FINITE_POSITION);
    EXPECT_EQ(magcal::geo::geodeticToItrs({0, 0, -inf}).error(), FrameFault::NON_FINITE_POSITION);
    EXPECT_EQ(magcal::geo::geodeticToItrs({90.0001, 0, 0}).error(),
              FrameFault::LATITUDE_OUT_OF_RANGE);
    EXPECT_EQ(magcal::geo::geodeticToItrs({-91, 0, 0}).error(), FrameFault::LATITUDE_OUT_OF_RANGE);
    EXPECT_EQ(magcal::geo::itrsToGeodetic(Eigen::Vector3d(nan, 0, 0)).error(),
              FrameFault::NON_FINITE_POSITION);
    EXPECT_EQ(magcal::geo::itrsToGeodetic(Eigen::Vector3d(1e7, inf, 0)).error(),
              FrameFault::NON_FINITE_POSITION);
    EXPECT_EQ(magcal::geo::itrsToGeodetic(Eigen::Vector3d::Zero()).error(),
              FrameFault::AT_EARTH_CENTRE);
    EXPECT_EQ(magcal::geo::itrsToGeodetic(Eigen::Vector3d(0.3, -0.2, 0.1)).error(),
              FrameFault::AT_EARTH_CENTRE);
    EXPECT_TRUE(magcal::geo::itrsToGeodetic(Eigen::Vector3d(1.5, 0, 0)));  // odd but defined
}

}  // namespace
