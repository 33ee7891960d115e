// Independent published values for the celestial → terrestrial transforms.
//
// GCRF → ITRF: Vallado, Fundamentals of Astrodynamics and Applications, Example 3-14 (the
// IAU-76/FK5 reduction with the example's EOP). TEME → ITRF: Vallado, Crawford, Hujsak &
// Kelso, "Revisiting Spacetrack Report #3", AIAA 2006-6753, same epoch and EOP.
//
// Measured (liberfa 2.0.0): GCRS → ITRS position 9.1 mm, velocity 0.014 mm/s; TEME → ITRS
// position 8.6 mm. The residual is the difference between the book's IAU-76/FK5 reduction
// (with its dPsi/dEps corrections) and IAU 2006/2000A; adding the celestial pole offsets
// dX/dY was tried and does not reduce it (10.4 mm), so it is not a missing correction here.
// The tolerances below (2 cm, 0.1 mm/s) are twice the measured values, far inside the issue's
// 1 m.
#include <gtest/gtest.h>

#include "core/time.hpp"
#include "geo/transformer.hpp"

namespace {

using magcal::geo::FrameConfig;
using magcal::geo::FrameTransformer;
using magcal::geo::PositionFrame;
using magcal::geo::PosVel;
using magcal::geo::RAD_PER_ARCSEC;

constexpr double KM = 1000.0;
constexpr double POS_TOL_M = 0.02;
constexpr double VEL_TOL_M_S = 1e-4;

struct ValladoCase {
    double t_unix_s;
    FrameConfig cfg;
};

ValladoCase valladoEpoch() {
    auto t = magcal::time::parseIso8601("2004-04-06T07:51:28.386009Z");
    EXPECT_TRUE(t);
    FrameConfig cfg;
    cfg.time.dut1_s = -0.4399619;
    cfg.xp_rad = -0.140682 * RAD_PER_ARCSEC;
    cfg.yp_rad = 0.333309 * RAD_PER_ARCSEC;
    return {t.value_or(0.0), cfg};
}

const Eigen::Vector3d R_GCRF_M{5102.508958 * KM, 6123.011401 * KM, 6378.136928 * KM};
const Eigen::Vector3d V_GCRF_M_S{-4.743220157 * KM, 0.790536497 * KM, 5.533755727 * KM};
const Eigen::Vector3d R_ITRF_M{-1033.4793830 * KM, 7901.2952754 * KM, 6380.3565958 * KM};
const Eigen::Vector3d V_ITRF_M_S{-3.225636520 * KM, -2.872451450 * KM, 5.531924446 * KM};
const Eigen::Vector3d R_TEME_M{5094.18016210 * KM, 6127.64465950 * KM, 6380.34453270 * KM};
const Eigen::Vector3d V_TEME_M_S{-4.746131487 * KM, 0.785818041 * KM, 5.531931288 * KM};

TEST(ValladoExample3_14, DeltaAtIs32Seconds) {
    const auto c = valladoEpoch();
    auto dat = magcal::time::taiMinusUtc_s(c.t_unix_s);
    ASSERT_TRUE(dat);
    EXPECT_EQ(*dat, 32.0);
}

TEST(ValladoExample3_14, ExactGcrsToItrsWithinTwoCentimetres) {
    const auto c = valladoEpoch();
    auto pv = magcal::geo::toItrsExact(PositionFrame::GCRS, c.t_unix_s,
                                       PosVel{R_GCRF_M, V_GCRF_M_S}, c.cfg);
    ASSERT_TRUE(pv) << magcal::geo::toString(pv.error());
    const double dr = (pv->pos_m - R_ITRF_M).norm();
    const double dv = (pv->vel_m_s - V_ITRF_M_S).norm();
    RecordProperty("position_error_m", std::to_string(dr));
    RecordProperty("velocity_error_m_s", std::to_string(dv));
    EXPECT_LT(dr, POS_TOL_M);
    EXPECT_LT(dv, VEL_TOL_M_S);

    auto posOnly = magcal::geo::toItrsExact(PositionFrame::GCRS, c.t_unix_s, R_GCRF_M, c.cfg);
    ASSERT_TRUE(posOnly);
    EXPECT_LT((*posOnly - pv->pos_m).norm(), 1e-9);
}

TEST(ValladoExample3_14, CachedGcrsToItrsWithinTwoCentimetres) {
    const auto c = valladoEpoch();
    auto sut = FrameTransformer::create(c.cfg);
    ASSERT_TRUE(sut) << sut.error().message;
    auto pv = sut->toItrs(PositionFrame::GCRS, c.t_unix_s, PosVel{R_GCRF_M, V_GCRF_M_S});
    ASSERT_TRUE(pv);
    EXPECT_LT((pv->pos_m - R_ITRF_M).norm(), POS_TOL_M);
    EXPECT_LT((pv->vel_m_s - V_ITRF_M_S).norm(), VEL_TOL_M_S);
    // A cache evaluated 59 s earlier (still fresh) moves the answer by ~1.4 mm only.
    auto stale = FrameTransformer::create(c.cfg);
    ASSERT_TRUE(stale);
    ASSERT_TRUE(stale->refresh(c.t_unix_s - 59.0));
    auto p2 = stale->toItrs(PositionFrame::GCRS, c.t_unix_s, R_GCRF_M);
    ASSERT_TRUE(p2);
    EXPECT_EQ(stale->refreshCount(), 1U);
    EXPECT_LT((*p2 - pv->pos_m).norm(), 5e-3);
}

TEST(ValladoExample3_14, PolarMotionAndDut1Matter) {
    // Guards against the EOP being silently ignored: without them the answer moves by metres.
    const auto c = valladoEpoch();
    auto withoutEop = magcal::geo::toItrsExact(PositionFrame::GCRS, c.t_unix_s, R_GCRF_M);
    ASSERT_TRUE(withoutEop);
    const double d = (*withoutEop - R_ITRF_M).norm();
    // DUT1 = -0.44 s alone turns the Earth by 32 µrad: ~256 m at this 7968 km equatorial
    // distance; polar motion adds ~10 m.
    EXPECT_GT(d, 200.0);
    EXPECT_LT(d, 320.0);
}

TEST(Vallado2006Teme, TemeToItrsMatchesThePublishedItrf) {
    const auto c = valladoEpoch();
    auto sut = FrameTransformer::create(c.cfg);
    ASSERT_TRUE(sut);
    auto pv = sut->toItrs(PositionFrame::TEME, c.t_unix_s, PosVel{R_TEME_M, V_TEME_M_S});
    ASSERT_TRUE(pv);
    const double dr = (pv->pos_m - R_ITRF_M).norm();
    RecordProperty("teme_position_error_m", std::to_string(dr));
    EXPECT_LT(dr, POS_TOL_M);
    EXPECT_LT((pv->vel_m_s - V_ITRF_M_S).norm(), VEL_TOL_M_S);

    auto exact = magcal::geo::toItrsExact(PositionFrame::TEME, c.t_unix_s, R_TEME_M, c.cfg);
    ASSERT_TRUE(exact);
    EXPECT_LT((*exact - pv->pos_m).norm(), 1e-6);
    auto m = magcal::geo::temeToItrsMatrix(c.t_unix_s, c.cfg);
    ASSERT_TRUE(m);
    EXPECT_LT((*m * R_TEME_M - pv->pos_m).norm(), 1e-6);
}

TEST(Vallado2006Teme, TemeAndGcrsInputsAgreeInGcrs) {
    // Both published inputs describe the same satellite: TEME → ITRS → GCRS lands on r_GCRF.
    const auto c = valladoEpoch();
    auto sut = FrameTransformer::create(c.cfg);
    ASSERT_TRUE(sut);
    auto itrs = sut->toItrs(PositionFrame::TEME, c.t_unix_s, R_TEME_M);
    ASSERT_TRUE(itrs);
    auto gcrs = sut->fromItrs(PositionFrame::GCRS, c.t_unix_s, *itrs);
    ASSERT_TRUE(gcrs);
    EXPECT_LT((*gcrs - R_GCRF_M).norm(), POS_TOL_M);
}

}  // namespace
