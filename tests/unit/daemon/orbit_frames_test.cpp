// SPDX-License-Identifier: Apache-2.0
// The TEME and ITRS orbit-input frames (sim.orbit_frame): the simulator side converts its GCRS
// orbit (simOrbitInFrame), the daemon side's OrbitBuffer + SampleLoop convert it back; the
// reference field, the accept decisions and the residuals must match the GCRS run. The orbit is
// pushed on every second sample so half the samples use the frame's extrapolation (two-body,
// with the Coriolis/centrifugal terms in ITRS) and half an exact orbit time.
#include <cmath>
#include <optional>
#include <vector>

#include <gtest/gtest.h>

#include "app/orbit_buffer.hpp"
#include "app/sample_loop.hpp"
#include "app/sim_source.hpp"
#include "field/model_catalogue.hpp"

namespace {

using namespace magcal;
using namespace magcal::daemon;

struct Run {
    std::vector<double> ref_nT;       ///< |B_ref| per sample (0 when none)
    std::vector<double> residual_nT;  ///< |B_C| − |B_ref| with the active set (identity)
    std::vector<int> accepted;
};

Run runInFrame(OrbitFrame frame, int n) {
    Run r;
    const auto dirs = field::modelSearchPath({}, "");
    SimSourceOptions so;
    so.scenario = "tumbling-leo";
    so.orbits = 0.5;
    so.modelDirs = dirs;
    auto src = SimSource::create(so);
    EXPECT_TRUE(src) << src.error().message;
    auto models = field::ModelSet::load("auto", dirs);
    EXPECT_TRUE(models) << models.error().message;
    OrbitBuffer orbit{64, 10.0, 120.0};
    SampleLoopConfig lc;
    lc.model.kind = calib::ModelKind::SYM;
    lc.screening.maxPositionAge_s = 10.0;
    const calib::CalibrationParams active;  // identity: the raw field is what is compared
    SampleLoop loop(*models, geo::FrameTransformer{}, orbit, lc, calib::CalibrationParams{});
    geo::FrameTransformer simFrames;  // the simulator side's own transformer
    SampleInput in;
    sim::SimSample truth;
    for (int i = 0; i < n; ++i) {
        if ((*src)->next(in, truth) != SimSource::Next::SAMPLE) {
            ADD_FAILURE() << "scenario ended at " << i;
            break;
        }
        if (i % 2 == 0) {
            OrbitState s;
            EXPECT_TRUE(simOrbitInFrame(simFrames, geo::FrameConfig{}, frame, truth.t_unix_s,
                                        truth.orbit.pos_gcrs_m, truth.orbit.vel_gcrs_m_s, s));
            EXPECT_EQ(s.frame, frame);
            (void)orbit.push(s);
        }
        const SampleOutput out = loop.process(in, active);
        const double b =
            std::hypot(out.calibrated_S_nT[0], out.calibrated_S_nT[1], out.calibrated_S_nT[2]);
        r.ref_nT.push_back(out.refMagnitude_nT);
        r.residual_nT.push_back(b - out.refMagnitude_nT);
        r.accepted.push_back(out.reason == calib::RejectReason::ACCEPTED ? 1 : 0);
    }
    return r;
}

void expectSameAsGcrs(OrbitFrame frame, const char* name) {
    constexpr int N = 400;
    const Run g = runInFrame(OrbitFrame::GCRS, N);
    const Run f = runInFrame(frame, N);
    ASSERT_EQ(g.ref_nT.size(), f.ref_nT.size());
    int accepted = 0;
    double maxDiff = 0.0;
    for (std::size_t i = 0; i < g.ref_nT.size(); ++i) {
        EXPECT_EQ(g.accepted[i], f.accepted[i]) << name << " sample " << i;
        accepted += f.accepted[i];
        if (g.ref_nT[i] > 0) {
            maxDiff = std::max(maxDiff, std::abs(g.residual_nT[i] - f.residual_nT[i]));
        }
    }
    EXPECT_GT(accepted, N * 9 / 10) << name;
    // The residual floor is ~30 nT; frame handling must not add anything visible. 0.01 nT is a
    // position error of ~2 m at the LEO field gradient (~5 nT/km).
    EXPECT_LT(maxDiff, 0.01) << name << ": max |residual − residual(GCRS)| [nT]";
}

TEST(OrbitFrames, TemeInputGivesTheGcrsResidual) {
    expectSameAsGcrs(OrbitFrame::TEME, "TEME");
}

TEST(OrbitFrames, ItrsInputGivesTheGcrsResidual) {
    expectSameAsGcrs(OrbitFrame::ITRS, "ITRS");
}

TEST(OrbitFrames, ItrsIsReallyAnotherFrame) {
    // Guard against a no-op conversion: the published ITRS/TEME vectors differ from GCRS.
    geo::FrameTransformer t;
    const Eigen::Vector3d pos(7.0e6, 0.0, 0.0);
    const Eigen::Vector3d vel(0.0, 7.5e3, 0.0);
    OrbitState g, i, e;
    const double t0 = 1.7e9;
    ASSERT_TRUE(simOrbitInFrame(t, {}, OrbitFrame::GCRS, t0, pos, vel, g));
    ASSERT_TRUE(simOrbitInFrame(t, {}, OrbitFrame::ITRS, t0, pos, vel, i));
    ASSERT_TRUE(simOrbitInFrame(t, {}, OrbitFrame::TEME, t0, pos, vel, e));
    EXPECT_GT(std::abs(i.pos_m[0] - g.pos_m[0]) + std::abs(i.pos_m[1] - g.pos_m[1]), 1e5);
    EXPECT_GT(std::abs(e.pos_m[1] - g.pos_m[1]) + std::abs(e.pos_m[2] - g.pos_m[2]), 1e3);
    EXPECT_NEAR(std::hypot(i.pos_m[0], i.pos_m[1], i.pos_m[2]), 7.0e6, 1e-3);
    // ITRS velocity carries −ω×r: |v| drops by ~Ω·r = 510 m/s for this prograde equatorial state.
    EXPECT_NEAR(std::hypot(i.vel_m_s[0], i.vel_m_s[1], i.vel_m_s[2]),
                7.5e3 - geo::EARTH_ROTATION_RATE_RAD_S * 7.0e6, 20.0);
}

}  // namespace
