// Screening reason codes and counts; the paper's metrics; the Cramér–Rao bound closed form.
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "calib/calib.hpp"
#include "core/units.hpp"
#include "synthetic.hpp"

namespace magcal::calib {
namespace {

ScreenInput goodInput() {
    ScreenInput in;
    in.obs.field_S_nT = {30000.0, 10000.0, -5000.0};
    in.obs.refMagnitude_nT = std::sqrt(30000.0 * 30000.0 + 1e8 + 2.5e7);
    in.obs.sensorSigma_nT = 15.0;
    in.obs.refSigma_nT = 150.0;
    return in;
}

TEST(Screening, EveryReasonCodeIsProducedAndCounted) {
    Screening s;
    const CalibrationParams id;
    EXPECT_EQ(s.check(goodInput(), id), RejectReason::ACCEPTED);
    ScreenInput a = goodInput();
    a.obs.field_S_nT[2] = std::numeric_limits<double>::quiet_NaN();
    EXPECT_EQ(s.check(a, id), RejectReason::NON_FINITE);
    a = goodInput();
    a.saturated = true;
    EXPECT_EQ(s.check(a, id), RejectReason::SATURATED);
    a = goodInput();
    a.obs.field_S_nT[0] = 900000.0;
    EXPECT_EQ(s.check(a, id), RejectReason::SATURATED);
    a = goodInput();
    a.positionValid = false;
    EXPECT_EQ(s.check(a, id), RejectReason::POSITION_MISSING);
    a = goodInput();
    a.positionAge_s = 120.0;
    EXPECT_EQ(s.check(a, id), RejectReason::POSITION_STALE);
    a = goodInput();
    a.timeInModel = false;
    EXPECT_EQ(s.check(a, id), RejectReason::TIME_OUTSIDE_MODEL);
    a = goodInput();
    a.altitudeInModel = false;
    EXPECT_EQ(s.check(a, id), RejectReason::ALTITUDE_OUTSIDE_MODEL);
    a = goodInput();
    a.payloadCurrent_A = 0.3;
    EXPECT_EQ(s.check(a, id), RejectReason::PAYLOAD_CURRENT_ON);
    a = goodInput();
    a.obs.refMagnitude_nT = goodInput().obs.refMagnitude_nT * 1.4;  // |B| 29% below |B_ref|
    EXPECT_EQ(s.check(a, id), RejectReason::REFERENCE_MISMATCH);
    a = goodInput();
    a.obs.refMagnitude_nT = goodInput().obs.refMagnitude_nT * 1.2;  // 17%: inside the rule
    EXPECT_NE(s.check(a, id), RejectReason::REFERENCE_MISMATCH);
    a = goodInput();
    a.obs.refMagnitude_nT = 0.0;
    EXPECT_EQ(s.check(a, id), RejectReason::REFERENCE_MISMATCH);
    EXPECT_EQ(s.count(RejectReason::SATURATED), 2U);
    EXPECT_EQ(s.count(RejectReason::REFERENCE_MISMATCH), 2U);
    EXPECT_EQ(std::string(toString(RejectReason::PAYLOAD_CURRENT_ON)), "PAYLOAD_CURRENT_ON");
    // The paper's payload rule can be turned off once +hk is modelled.
    ScreeningConfig cfg;
    cfg.rejectPayloadCurrent = false;
    Screening s2(cfg);
    a = goodInput();
    a.payloadCurrent_A = 0.3;
    EXPECT_EQ(s2.check(a, id), RejectReason::ACCEPTED);
}

TEST(Screening, RobustOutliersAreRejectedOnceTheScaleIsLearnt) {
    std::mt19937_64 rng(11);
    test::SynthConfig cfg;
    cfg.n = 400;
    cfg.refSigma_nT = 100.0;
    const auto data = test::synthesize(CalibrationParams{}, cfg, rng);
    Screening s;
    int outliersCaught = 0;
    int injected = 0;
    for (std::size_t i = 0; i < data.size(); ++i) {
        ScreenInput in;
        in.obs = data[i];
        if (i > 100 && i % 20 == 0) {
            in.obs.refMagnitude_nT += 3000.0;  // a 30σ spike, well inside the 25% rule
            ++injected;
            outliersCaught += s.check(in, CalibrationParams{}) == RejectReason::ROBUST_OUTLIER;
        } else {
            s.check(in, CalibrationParams{});
        }
    }
    EXPECT_EQ(injected, 14);
    EXPECT_EQ(outliersCaught, injected);
    EXPECT_LE(s.count(RejectReason::ROBUST_OUTLIER), 16U) << "few false alarms";
    // Batch version.
    std::vector<Observation> d2 = data;
    d2[7].refMagnitude_nT += 2000.0;
    const auto flags = robustOutliers(d2, CalibrationParams{}, 5.0);
    EXPECT_TRUE(flags[7]);
    EXPECT_LE(std::count(flags.begin(), flags.end(), true), 2);
}

TEST(Metrics, AngularChangeOfAKnownRotation) {
    std::mt19937_64 rng(2);
    test::SynthConfig cfg;
    cfg.n = 100;
    const auto data = test::synthesize(CalibrationParams{}, cfg, rng);
    CalibrationParams rot;
    rot.matrix = Eigen::AngleAxisd(3.0 * units::RAD_PER_DEG, Eigen::Vector3d::UnitZ()).matrix();
    const AngleStats a = angularChange(data, CalibrationParams{}, rot);
    EXPECT_EQ(a.n, 100U);
    EXPECT_LE(a.max_deg, 3.0 + 1e-9);
    EXPECT_GT(a.mean_deg, 1.0);
    EXPECT_GT(a.std_deg, 0.1);  // depends on the angle to the z axis
    const AngleStats same = angularChange(data, rot, rot);
    EXPECT_NEAR(same.max_deg, 0.0, 1e-9);
}

TEST(Metrics, SunMagAngleErrorIsZeroForTheTrueSet) {
    std::mt19937_64 rng(3);
    const ModelSpec spec{ModelKind::DIAG, 0};
    const CalibrationParams truth = test::standardTruth(spec);
    test::SynthConfig cfg;
    cfg.n = 50;
    cfg.sensorSigma_nT = 1e-9;
    const auto data = test::synthesize(truth, cfg, rng);
    std::vector<SunMagSample> s;
    const Eigen::Vector3d sun = Eigen::Vector3d(1.0, 2.0, 0.5).normalized();
    for (const Observation& o : data) {
        SunMagSample m;
        m.obs = o;
        m.sun_S = {sun(0), sun(1), sun(2)};
        const Eigen::Vector3d b = apply(truth, o);
        m.refSunMagAngle_rad = std::acos(b.normalized().dot(sun));
        s.push_back(m);
    }
    EXPECT_LT(sunMagAngleError(s, truth).max_deg, 1e-5);
    EXPECT_GT(sunMagAngleError(s, CalibrationParams{}).mean_deg, 0.5);
}

TEST(Metrics, MagnitudeErrorIsTheTable2Figure) {
    std::vector<Observation> d(2);
    d[0].field_S_nT = {100.0, 0.0, 0.0};
    d[0].refMagnitude_nT = 90.0;
    d[1].field_S_nT = {0.0, 50.0, 0.0};
    d[1].refMagnitude_nT = 80.0;
    const ResidualStats r = magnitudeError(d, CalibrationParams{});
    EXPECT_DOUBLE_EQ(r.mean_abs_nT, 20.0);
    EXPECT_DOUBLE_EQ(r.mean_nT, -10.0);
    EXPECT_DOUBLE_EQ(r.max_nT, 30.0);
    EXPECT_DOUBLE_EQ(r.rms_nT, std::sqrt((100.0 + 900.0) / 2.0));
}

TEST(CramerRao, BiasBoundMatchesTheClosedForm) {
    // Well-spread directions: σ_b,axis ≈ σ_r·sqrt(3/N) (calibration-notes §4.2).
    std::mt19937_64 rng(9);
    test::SynthConfig cfg;
    cfg.n = 6000;
    const auto data = test::synthesize(CalibrationParams{}, cfg, rng);
    auto c = cramerRaoBound(data, ModelSpec{ModelKind::BIAS, 0}, CalibrationParams{}, 15.0, 0.0);
    ASSERT_TRUE(c);
    const double expected = 15.0 * std::sqrt(3.0 / 6000.0);
    for (int i = 0; i < 3; ++i) {
        EXPECT_NEAR(std::sqrt((*c)(i, i)), expected, 0.05 * expected);
    }
    // Adding a reference sigma inflates it as sqrt(σ_s² + σ_ref²).
    auto c2 = cramerRaoBound(data, ModelSpec{ModelKind::BIAS, 0}, CalibrationParams{}, 15.0, 145.0);
    ASSERT_TRUE(c2);
    EXPECT_NEAR(std::sqrt((*c2)(0, 0)) / std::sqrt((*c)(0, 0)),
                std::sqrt(15.0 * 15.0 + 145.0 * 145.0) / 15.0, 0.01 * 9.7);
}

}  // namespace
}  // namespace magcal::calib
