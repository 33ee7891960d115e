// Frame names, configuration checks and the bad-input contract of the per-sample entry points.
#include <cmath>
#include <limits>
#include <string>

#include <gtest/gtest.h>

#include "geo/geodetic.hpp"
#include "geo/transformer.hpp"

namespace {

using magcal::ErrorCode;
using magcal::geo::FrameConfig;
using magcal::geo::FrameFault;
using magcal::geo::FrameTransformer;
using magcal::geo::PositionFrame;
using magcal::geo::PosVel;

constexpr double T0 = 1797206400.0;  // 2026-12-14T00:00:00Z
constexpr double NAN_D = std::numeric_limits<double>::quiet_NaN();
constexpr double INF_D = std::numeric_limits<double>::infinity();
const Eigen::Vector3d LEO{6878e3, 0.0, 0.0};

bool contains(const std::string& s, const std::string& what) {
    return s.find(what) != std::string::npos;
}

TEST(PositionFrameNames, RoundTripAndAliases) {
    for (auto f : {PositionFrame::GCRS, PositionFrame::EME2000, PositionFrame::TEME,
                   PositionFrame::ITRS, PositionFrame::GEODETIC}) {
        auto p = magcal::geo::parsePositionFrame(magcal::geo::toString(f));
        ASSERT_TRUE(p);
        EXPECT_EQ(*p, f);
    }
    EXPECT_EQ(magcal::geo::toString(PositionFrame::GCRS), "gcrs");
    EXPECT_EQ(magcal::geo::toString(PositionFrame::TEME), "teme");
    EXPECT_EQ(magcal::geo::toString(PositionFrame::ITRS), "itrs");
    EXPECT_EQ(magcal::geo::toString(PositionFrame::GEODETIC), "geodetic");
    EXPECT_EQ(*magcal::geo::parsePositionFrame("ECI"), PositionFrame::GCRS);
    EXPECT_EQ(*magcal::geo::parsePositionFrame("j2000"), PositionFrame::GCRS);
    EXPECT_EQ(*magcal::geo::parsePositionFrame("ecef"), PositionFrame::ITRS);
    EXPECT_EQ(*magcal::geo::parsePositionFrame("Geodetic"), PositionFrame::GEODETIC);
    auto bad = magcal::geo::parsePositionFrame("icrf2");
    ASSERT_FALSE(bad);
    EXPECT_EQ(bad.error().code, ErrorCode::INVALID_ARGUMENT);
    EXPECT_TRUE(contains(bad.error().message, "\"icrf2\""));
    EXPECT_TRUE(contains(bad.error().message, "gcrs, eme2000, teme, itrs, geodetic"));
}

TEST(FrameConfigCheck, DefaultsAreValidAndBadValuesAreNamed) {
    EXPECT_TRUE(magcal::geo::validate(FrameConfig{}));
    EXPECT_EQ(FrameConfig{}.refreshInterval_s, 60.0);
    EXPECT_EQ(FrameConfig{}.xp_rad, 0.0);
    EXPECT_EQ(FrameConfig{}.time.dut1_s, 0.0);
    EXPECT_EQ(FrameConfig{}.anchorInterval_s, 3600.0);
    struct Case {
        FrameConfig cfg;
        const char* name;
    };
    FrameConfig xp;
    xp.xp_rad = 0.33;  // arcseconds passed as radians
    FrameConfig yp;
    yp.yp_rad = NAN_D;
    FrameConfig ri;
    ri.refreshInterval_s = -1.0;
    FrameConfig ri2;
    ri2.refreshInterval_s = INF_D;
    FrameConfig dut;
    dut.time.dut1_s = 3.0;
    FrameConfig an;
    an.anchorInterval_s = 0.5;
    FrameConfig an2;
    an2.anchorInterval_s = 86400.0;
    for (const Case& c : {Case{xp, "xp_rad"}, Case{yp, "yp_rad"}, Case{ri, "refreshInterval_s"},
                          Case{ri2, "refreshInterval_s"}, Case{dut, "dut1_s"},
                          Case{an, "anchorInterval_s"}, Case{an2, "anchorInterval_s"}}) {
        auto r = magcal::geo::validate(c.cfg);
        ASSERT_FALSE(r) << c.name;
        EXPECT_TRUE(contains(r.error().message, c.name)) << r.error().message;
        auto t = FrameTransformer::create(c.cfg);
        ASSERT_FALSE(t);
        EXPECT_EQ(t.error().code, ErrorCode::INVALID_ARGUMENT);
    }
    auto xpMsg = magcal::geo::validate(xp);
    EXPECT_TRUE(contains(xpMsg.error().message, "0.33")) << xpMsg.error().message;
}

TEST(FrameBadInput, NonFinitePositionsInEveryFrame) {
    FrameTransformer sut;
    for (auto f : {PositionFrame::GCRS, PositionFrame::EME2000, PositionFrame::TEME,
                   PositionFrame::ITRS, PositionFrame::GEODETIC}) {
        for (const Eigen::Vector3d& bad :
             {Eigen::Vector3d(NAN_D, 0, 0), Eigen::Vector3d(0, INF_D, 0),
              Eigen::Vector3d(0, 0, -INF_D)}) {
            auto r = sut.toItrs(f, T0, bad);
            ASSERT_FALSE(r) << magcal::geo::toString(f);
            EXPECT_EQ(r.error(), FrameFault::NON_FINITE_POSITION);
            EXPECT_FALSE(magcal::geo::toItrsExact(f, T0, bad));
            EXPECT_FALSE(sut.toGeodetic(f, T0, bad));
            auto msg = magcal::geo::explain(r, f, T0, bad);
            ASSERT_FALSE(msg);
            EXPECT_EQ(msg.error().code, ErrorCode::INVALID_ARGUMENT);
            EXPECT_TRUE(contains(msg.error().message, std::string(magcal::geo::toString(f))))
                << msg.error().message;
            EXPECT_TRUE(contains(msg.error().message, "inf") ||
                        contains(msg.error().message, "nan"))
                << msg.error().message;
            EXPECT_TRUE(contains(msg.error().message, "2026-12-14T00:00:00.000Z"))
                << msg.error().message;
        }
    }
    auto v = sut.toItrs(PositionFrame::GCRS, T0, PosVel{LEO, Eigen::Vector3d(0, NAN_D, 0)});
    ASSERT_FALSE(v);
    EXPECT_EQ(v.error(), FrameFault::NON_FINITE_VELOCITY);
}

TEST(FrameBadInput, NonFiniteTimeInEveryFrame) {
    FrameTransformer sut;
    for (double t : {NAN_D, INF_D, -INF_D}) {
        for (auto f : {PositionFrame::GCRS, PositionFrame::EME2000, PositionFrame::TEME,
                       PositionFrame::ITRS, PositionFrame::GEODETIC}) {
            auto r = sut.toItrs(f, t, LEO);
            ASSERT_FALSE(r);
            EXPECT_EQ(r.error(), FrameFault::NON_FINITE_TIME) << magcal::geo::toString(f);
            EXPECT_EQ(magcal::geo::toItrsExact(f, t, LEO).error(), FrameFault::NON_FINITE_TIME);
            EXPECT_EQ(sut.fromItrs(f, t, LEO).error(), FrameFault::NON_FINITE_TIME);
        }
        EXPECT_FALSE(sut.refresh(t));
        EXPECT_FALSE(sut.gcrsToItrsMatrix(t));
        EXPECT_FALSE(magcal::geo::gcrsToItrsMatrixExact(t));
        EXPECT_FALSE(magcal::geo::temeToItrsMatrix(t));
        const auto e =
            magcal::geo::describe(FrameFault::NON_FINITE_TIME, PositionFrame::GCRS, t, LEO);
        EXPECT_TRUE(contains(e.message, std::isnan(t) ? "nan" : "inf")) << e.message;
    }
    EXPECT_EQ(sut.refreshCount(), 0U);
}

TEST(FrameBadInput, ZeroLengthPositionHasNoGeodeticPoint) {
    FrameTransformer sut;
    for (auto f : {PositionFrame::GCRS, PositionFrame::TEME, PositionFrame::ITRS}) {
        auto g = sut.toGeodetic(f, T0, Eigen::Vector3d::Zero());
        ASSERT_FALSE(g);
        EXPECT_EQ(g.error(), FrameFault::AT_EARTH_CENTRE);
        const auto e = magcal::geo::describe(g.error(), f, T0, Eigen::Vector3d::Zero());
        EXPECT_EQ(e.code, ErrorCode::DEGENERATE);
        EXPECT_TRUE(contains(e.message, "(0, 0, 0) m")) << e.message;
        EXPECT_TRUE(contains(e.message, "centre")) << e.message;
    }
    EXPECT_EQ(sut.fromItrs(PositionFrame::GEODETIC, T0, Eigen::Vector3d::Zero()).error(),
              FrameFault::AT_EARTH_CENTRE);
}

TEST(FrameBadInput, GeodeticInputIsChecked) {
    FrameTransformer sut;
    auto lat = sut.toItrs(PositionFrame::GEODETIC, T0, Eigen::Vector3d(91.0, 10.0, 400e3));
    ASSERT_FALSE(lat);
    EXPECT_EQ(lat.error(), FrameFault::LATITUDE_OUT_OF_RANGE);
    const auto e = magcal::geo::describe(lat.error(), PositionFrame::GEODETIC, T0,
                                         Eigen::Vector3d(91.0, 10.0, 400e3));
    EXPECT_TRUE(contains(e.message, "latitude 91")) << e.message;
    EXPECT_TRUE(contains(e.message, "(lat_deg, lon_deg, alt_m) = (91, 10, 400000)")) << e.message;
    auto vel = sut.toItrs(PositionFrame::GEODETIC, T0, PosVel{});
    ASSERT_FALSE(vel);
    EXPECT_EQ(vel.error(), FrameFault::NO_VELOCITY_IN_FRAME);
    EXPECT_EQ(magcal::geo::describe(vel.error(), PositionFrame::GEODETIC, T0, LEO).code,
              ErrorCode::UNSUPPORTED);
    auto wrapped = sut.toGeodetic(PositionFrame::GEODETIC, T0, Eigen::Vector3d(10.0, 190.0, 5.0));
    ASSERT_TRUE(wrapped);
    EXPECT_DOUBLE_EQ(wrapped->lon_deg, -170.0);
}

TEST(FrameBadInput, UnknownFrameValueIsAFault) {
    FrameTransformer sut;
    const auto f = static_cast<PositionFrame>(42);
    EXPECT_EQ(magcal::geo::toString(f), "unknown");
    EXPECT_EQ(sut.toItrs(f, T0, LEO).error(), FrameFault::UNKNOWN_FRAME);
    EXPECT_EQ(sut.toItrs(f, T0, PosVel{LEO, {}}).error(), FrameFault::UNKNOWN_FRAME);
    EXPECT_EQ(sut.fromItrs(f, T0, LEO).error(), FrameFault::UNKNOWN_FRAME);
    EXPECT_EQ(magcal::geo::toItrsExact(f, T0, LEO).error(), FrameFault::UNKNOWN_FRAME);
    EXPECT_TRUE(
        contains(magcal::geo::describe(FrameFault::UNKNOWN_FRAME, f, T0, LEO).message, "42"));
}

TEST(FrameBadInput, TimesBeforeUtcAreOutOfRange) {
    FrameTransformer sut;
    const double t1950 = -631152000.0;
    auto r = sut.toItrs(PositionFrame::GCRS, t1950, LEO);
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error(), FrameFault::TIME_OUT_OF_RANGE);
    EXPECT_EQ(magcal::geo::toItrsExact(PositionFrame::GCRS, t1950, LEO).error(),
              FrameFault::TIME_OUT_OF_RANGE);
    const auto e = magcal::geo::describe(r.error(), PositionFrame::GCRS, t1950, LEO);
    EXPECT_EQ(e.code, ErrorCode::OUT_OF_RANGE);
    EXPECT_TRUE(contains(e.message, "1950-01-01T00:00:00.000Z")) << e.message;
    EXPECT_TRUE(contains(e.message, "frame gcrs")) << e.message;
}

TEST(FrameTransformerApi, ToGeodeticMatchesTheTwoStepPath) {
    FrameTransformer sut;
    const Eigen::Vector3d r(4000e3, -3000e3, 4500e3);
    auto itrs = sut.toItrs(PositionFrame::GCRS, T0, r);
    ASSERT_TRUE(itrs);
    auto two = magcal::geo::itrsToGeodetic(*itrs);
    auto one = sut.toGeodetic(PositionFrame::GCRS, T0, r);
    ASSERT_TRUE(two);
    ASSERT_TRUE(one);
    EXPECT_EQ(one->lat_deg, two->lat_deg);
    EXPECT_EQ(one->lon_deg, two->lon_deg);
    EXPECT_EQ(one->alt_m, two->alt_m);
}

}  // namespace
