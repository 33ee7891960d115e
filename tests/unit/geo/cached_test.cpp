// The cached FrameTransformer against the exact eraC2t06a path.
#include <cmath>

#include <gtest/gtest.h>
#include <Eigen/Dense>

#include "geo/transformer.hpp"

namespace {

using magcal::geo::FrameConfig;
using magcal::geo::FrameFault;
using magcal::geo::FrameTransformer;
using magcal::geo::PositionFrame;
using magcal::geo::PosVel;

constexpr double T0 = 1797206400.0;  // 2026-12-14T00:00:00Z
constexpr double LEO_RADIUS_M = 6878.0e3;

// A circular, 51.6°-inclined orbit at LEO radius (the direction matters little; the radius
// sets the lever arm of an angular error).
PosVel leo(double dt_s) {
    const double mu = 3.986004418e14;
    const double n = std::sqrt(mu / (LEO_RADIUS_M * LEO_RADIUS_M * LEO_RADIUS_M));
    const double inc = 51.6 * 3.14159265358979323846 / 180.0;
    const double u = n * dt_s;
    PosVel pv;
    pv.pos_m = LEO_RADIUS_M * Eigen::Vector3d(std::cos(u), std::sin(u) * std::cos(inc),
                                              std::sin(u) * std::sin(inc));
    pv.vel_m_s =
        LEO_RADIUS_M * n *
        Eigen::Vector3d(-std::sin(u), std::cos(u) * std::cos(inc), std::cos(u) * std::sin(inc));
    return pv;
}

FrameConfig someEop() {
    FrameConfig cfg;
    cfg.time.dut1_s = 0.0123;
    cfg.xp_rad = 0.15 * magcal::geo::RAD_PER_ARCSEC;
    cfg.yp_rad = 0.30 * magcal::geo::RAD_PER_ARCSEC;
    return cfg;
}

TEST(FrameTransformer, CachedStaysWithinOneMetreOfExactOverADayAtLeo) {
    const FrameConfig cfg = someEop();  // default 60 s refresh
    auto sut = FrameTransformer::create(cfg);
    ASSERT_TRUE(sut) << sut.error().message;
    double maxPos = 0.0;
    double maxVel = 0.0;
    double maxEme = 0.0;
    int samples = 0;
    for (double dt = 0.0; dt <= 86400.0; dt += 10.0) {
        const double t = T0 + dt;
        const PosVel in = leo(dt);
        auto cached = sut->toItrs(PositionFrame::GCRS, t, in);
        auto exact = magcal::geo::toItrsExact(PositionFrame::GCRS, t, in, cfg);
        ASSERT_TRUE(cached);
        ASSERT_TRUE(exact);
        maxPos = std::max(maxPos, (cached->pos_m - exact->pos_m).norm());
        maxVel = std::max(maxVel, (cached->vel_m_s - exact->vel_m_s).norm());
        if (samples % 30 == 0) {  // EME2000 on a sparser grid (the exact path is 55 µs)
            auto ce = sut->toItrs(PositionFrame::EME2000, t, in.pos_m);
            auto ee = magcal::geo::toItrsExact(PositionFrame::EME2000, t, in.pos_m, cfg);
            ASSERT_TRUE(ce);
            ASSERT_TRUE(ee);
            maxEme = std::max(maxEme, (*ce - *ee).norm());
        }
        ++samples;
    }
    RecordProperty("max_position_error_m", std::to_string(maxPos));
    RecordProperty("max_velocity_error_m_s", std::to_string(maxVel));
    std::printf("cached vs exact over one day, %d samples: max %.3g m, %.3g m/s\n", samples, maxPos,
                maxVel);
    EXPECT_LT(maxPos, 1.0);   // the requirement
    EXPECT_LT(maxPos, 0.01);  // what the model predicts (< 1e-9 rad drift per minute)
    EXPECT_LT(maxVel, 1e-3);
    EXPECT_LT(maxEme, 0.01);
    // One refresh per 60 s of sample time (every sixth 10 s sample), and one exact series
    // evaluation per hour anchor (25 anchors bracket the day).
    EXPECT_EQ(sut->refreshCount(), 1441U);
    EXPECT_EQ(sut->seriesEvaluationCount(), 26U);
}

TEST(FrameTransformer, AnchorInterpolationCostsUnderAMillimetre) {
    // The same day with and without anchoring: the difference is the interpolation error alone.
    FrameConfig anchored = someEop();
    FrameConfig direct = someEop();
    direct.anchorInterval_s = 0.0;
    auto a = FrameTransformer::create(anchored);
    auto d = FrameTransformer::create(direct);
    ASSERT_TRUE(a);
    ASSERT_TRUE(d);
    double maxDiff = 0.0;
    for (double dt = 0.0; dt <= 86400.0; dt += 60.0) {
        const Eigen::Vector3d r = leo(dt).pos_m;
        auto ra = a->toItrs(PositionFrame::GCRS, T0 + dt, r);
        auto rd = d->toItrs(PositionFrame::GCRS, T0 + dt, r);
        ASSERT_TRUE(ra);
        ASSERT_TRUE(rd);
        maxDiff = std::max(maxDiff, (*ra - *rd).norm());
    }
    RecordProperty("anchor_interpolation_error_m", std::to_string(maxDiff));
    EXPECT_LT(maxDiff, 1e-3);
    EXPECT_EQ(d->seriesEvaluationCount(), d->refreshCount());
    EXPECT_LT(a->seriesEvaluationCount(), 30U);
}

TEST(FrameTransformer, ZeroRefreshIntervalReproducesTheExactPath) {
    FrameConfig cfg = someEop();
    cfg.refreshInterval_s = 0.0;
    cfg.anchorInterval_s = 0.0;  // no interpolation either
    auto sut = FrameTransformer::create(cfg);
    ASSERT_TRUE(sut);
    for (double dt = 0.0; dt < 3600.0; dt += 97.0) {
        auto m = sut->gcrsToItrsMatrix(T0 + dt);
        auto e = magcal::geo::gcrsToItrsMatrixExact(T0 + dt, cfg);
        ASSERT_TRUE(m);
        ASSERT_TRUE(e);
        EXPECT_LT((*m - *e).cwiseAbs().maxCoeff(), 1e-14);
    }
}

TEST(FrameTransformer, LongerRefreshIntervalsDegradeGracefully) {
    // The staleness error grows with the interval: one hour is still well under 1 m.
    FrameConfig cfg;
    cfg.refreshInterval_s = 3600.0;
    auto sut = FrameTransformer::create(cfg);
    ASSERT_TRUE(sut);
    double maxPos = 0.0;
    for (double dt = 0.0; dt < 3600.0; dt += 60.0) {
        const PosVel in = leo(dt);
        auto c = sut->toItrs(PositionFrame::GCRS, T0 + dt, in.pos_m);
        auto e = magcal::geo::toItrsExact(PositionFrame::GCRS, T0 + dt, in.pos_m, cfg);
        ASSERT_TRUE(c);
        ASSERT_TRUE(e);
        maxPos = std::max(maxPos, (*c - *e).norm());
    }
    EXPECT_EQ(sut->refreshCount(), 1U);
    EXPECT_GT(maxPos, 1e-4);  // the cache really is stale
    EXPECT_LT(maxPos, 1.0);
}

TEST(FrameTransformer, RefreshesWhenSampleTimeJumpsEitherWay) {
    FrameTransformer sut;
    ASSERT_TRUE(sut.toItrs(PositionFrame::GCRS, T0, leo(0).pos_m));
    EXPECT_EQ(sut.refreshCount(), 1U);
    EXPECT_EQ(sut.cacheEpoch_unix_s(), T0);
    ASSERT_TRUE(sut.toItrs(PositionFrame::GCRS, T0 + 59.0, leo(0).pos_m));
    EXPECT_EQ(sut.refreshCount(), 1U);
    ASSERT_TRUE(sut.toItrs(PositionFrame::GCRS, T0 - 60.0, leo(0).pos_m));  // replay backwards
    EXPECT_EQ(sut.refreshCount(), 2U);
    EXPECT_EQ(sut.cacheEpoch_unix_s(), T0 - 60.0);
    ASSERT_TRUE(sut.toItrs(PositionFrame::GCRS, T0 + 86400.0 * 10, leo(0).pos_m));
    EXPECT_EQ(sut.refreshCount(), 3U);
    // TEME, ITRS and geodetic inputs never need the cache.
    FrameTransformer fresh;
    ASSERT_TRUE(fresh.toItrs(PositionFrame::TEME, T0, leo(0).pos_m));
    ASSERT_TRUE(fresh.toItrs(PositionFrame::ITRS, T0, leo(0).pos_m));
    EXPECT_EQ(fresh.refreshCount(), 0U);
    EXPECT_TRUE(std::isnan(fresh.cacheEpoch_unix_s()));
}

TEST(FrameTransformer, FromItrsInvertsToItrsInEveryFrame) {
    auto sut = FrameTransformer::create(someEop());
    ASSERT_TRUE(sut);
    const Eigen::Vector3d r = leo(1234.0).pos_m;
    for (auto f :
         {PositionFrame::GCRS, PositionFrame::EME2000, PositionFrame::TEME, PositionFrame::ITRS}) {
        auto itrs = sut->toItrs(f, T0, r);
        ASSERT_TRUE(itrs);
        auto back = sut->fromItrs(f, T0, *itrs);
        ASSERT_TRUE(back);
        EXPECT_LT((*back - r).norm(), 1e-6) << magcal::geo::toString(f);
    }
    auto geod = sut->fromItrs(PositionFrame::GEODETIC, T0, r);
    ASSERT_TRUE(geod);
    auto again = sut->toItrs(PositionFrame::GEODETIC, T0, *geod);
    ASSERT_TRUE(again);
    EXPECT_LT((*again - r).norm(), 1e-6);
}

TEST(FrameTransformer, MatricesAreRotations) {
    FrameTransformer sut;
    auto m = sut.gcrsToItrsMatrix(T0);
    auto teme = magcal::geo::temeToItrsMatrix(T0);
    ASSERT_TRUE(m);
    ASSERT_TRUE(teme);
    for (const Eigen::Matrix3d& r : {*m, *teme}) {
        EXPECT_LT((r * r.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(), 1e-14);
        EXPECT_NEAR(r.determinant(), 1.0, 1e-14);
    }
}

TEST(FrameTransformer, Eme2000DiffersFromGcrsByTheFrameBiasOnly) {
    FrameTransformer sut;
    const Eigen::Vector3d r = leo(0.0).pos_m;
    auto g = sut.toItrs(PositionFrame::GCRS, T0, r);
    auto e = sut.toItrs(PositionFrame::EME2000, T0, r);
    ASSERT_TRUE(g);
    ASSERT_TRUE(e);
    const double d = (*g - *e).norm();
    // The frame bias is a rotation of ~ 0.03" (1.4e-7 rad): < 1 m at LEO radius.
    EXPECT_GT(d, 0.1);
    EXPECT_LT(d, 1.0);
}

TEST(FrameTransformer, SampleJustPastTheLeapTableIsRefusedEvenWithAFreshCache) {
    const double end = magcal::time::leapTableEnd_unix_s();
    FrameTransformer sut;
    ASSERT_TRUE(sut.toItrs(PositionFrame::GCRS, end - 10.0, leo(0).pos_m));
    auto late = sut.toItrs(PositionFrame::GCRS, end + 10.0, leo(0).pos_m);
    ASSERT_FALSE(late);
    EXPECT_EQ(late.error(), FrameFault::TIME_OUT_OF_RANGE);
    const auto e =
        magcal::geo::describe(late.error(), PositionFrame::GCRS, end + 10.0, leo(0).pos_m);
    EXPECT_EQ(e.code, magcal::ErrorCode::OUT_OF_RANGE);
    EXPECT_NE(e.message.find("2027-01-01T00:00:10.000Z"), std::string::npos) << e.message;
    EXPECT_NE(e.message.find("allowLeapTableExtrapolation"), std::string::npos) << e.message;

    FrameConfig allow;
    allow.time.allowLeapTableExtrapolation = true;
    auto ok = FrameTransformer::create(allow);
    ASSERT_TRUE(ok);
    EXPECT_TRUE(ok->toItrs(PositionFrame::GCRS, end + 10.0, leo(0).pos_m));
    EXPECT_TRUE(magcal::geo::toItrsExact(PositionFrame::GCRS, end + 10.0, leo(0).pos_m, allow));
    // TEME needs only UT1, not the leap table.
    EXPECT_TRUE(sut.toItrs(PositionFrame::TEME, end + 10.0, leo(0).pos_m));
}

}  // namespace
