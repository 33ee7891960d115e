// SPDX-License-Identifier: MIT
// Scenario events (offset step, offset drift, gain step): parsing, the truth they put into the
// samples, and the estimation acceptance on the shipped `step-change` and `drift` scenarios
// (dipole truth, so no model files): the EKF with its default Q follows the drift, an estimator
// without process noise does not; the change detector finds the step within 0.25 orbit; the
// segmentation finds it within 0.25 orbit with each segment within 4σ of its truth.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "calib/calib.hpp"
#include "calib/change_detector.hpp"
#include "calib/ekf.hpp"
#include "calib/segments.hpp"
#include "sim/scenario.hpp"
#include "sim/simulator.hpp"

namespace {
/// σ_ref of the observations: conservative for the scenario's external field (auroral 50 nT
/// per axis inside the zone, ring current 12 nT), as the WMM error model's 138 nT is. With
/// 30–60 nT the auroral passes, correlated over minutes, read as changes to the detector
/// (7–31 false alarms in 8 orbits).
constexpr double REF_SIGMA_NT = 100.0;
using namespace magcal;
using sim::EventKind;
using sim::Scenario;
using sim::SimSample;
using sim::SimStatus;
using sim::Simulator;

std::string baseText(const std::string& events) {
    return "[scenario]\n"
           "name = \"t\"\n"
           "epoch = \"2026-06-01T00:00:00Z\"\n"
           "orbits = 2\n"
           "sample_interval_s = 10.0\n"
           "[orbit]\n"
           "altitude_km = 500.0\n"
           "[field]\n"
           "truth_model = \"dipole\"\n"
           "[spacecraft]\n"
           "matrix = [1.02, 0.01, 0.0, 0.01, 0.98, 0.0, 0.0, 0.0, 1.01]\n"
           "offset_nT = [100.0, -200.0, 300.0]\n" +
           events;
}

Scenario parse(const std::string& text) {
    auto sc = sim::parseScenario(text, "test.toml");
    EXPECT_TRUE(sc) << (sc ? "" : sc.error().message);
    return sc ? *sc : Scenario{};
}

Scenario shipped(const std::string& name) {
    std::ifstream in(std::filesystem::path(MAGCAL_SOURCE_DIR) / "data/scenarios" /
                     (name + ".toml"));
    std::stringstream ss;
    ss << in.rdbuf();
    auto sc = sim::parseScenario(ss.str(), name + ".toml");
    EXPECT_TRUE(sc) << (sc ? "" : sc.error().message);
    Scenario s = sc ? *sc : Scenario{};
    s.field.truthModel = "dipole";  // the dipole stands in for IGRF: no model files
    return s;
}

void expectError(const std::string& text, const std::string& needle) {
    auto sc = sim::parseScenario(text, "test.toml");
    ASSERT_FALSE(sc) << "accepted: " << text;
    EXPECT_NE(sc.error().message.find(needle), std::string::npos) << sc.error().message;
}

struct SimRun {
    std::vector<SimSample> samples;
    std::vector<sim::EventTruth> events;
    double period_s{0.0};
    double dt_s{0.0};
};

SimRun simulate(const Scenario& sc, std::uint64_t seed) {
    static const sim::DipoleField field{80.8, -72.6, 29733.0};
    SimRun run;
    std::mt19937_64 rng(seed);
    auto s = Simulator::create(sc, field, nullptr, rng);
    EXPECT_TRUE(s) << (s ? "" : s.error().message);
    if (!s) {
        return run;
    }
    run.events = s->eventTruths();
    run.period_s = s->orbit().period_s();
    run.dt_s = s->sampleInterval_s();
    SimSample smp;
    while (s->next(smp) == SimStatus::OK) {
        run.samples.push_back(smp);
    }
    return run;
}

/// What a calibrator sees: the measured field, |B_ref| from the main field (so the external
/// fields are the reference error), σ_ref as configured.
std::vector<calib::Observation> observations(const SimRun& run, double refSigma_nT) {
    std::vector<calib::Observation> out;
    out.reserve(run.samples.size());
    for (const SimSample& s : run.samples) {
        calib::Observation o;
        o.field_S_nT = {s.fieldMeasured_S_nT.x(), s.fieldMeasured_S_nT.y(),
                        s.fieldMeasured_S_nT.z()};
        o.refMagnitude_nT = s.fieldMain_itrs_nT.norm();
        o.refSigma_nT = refSigma_nT;
        o.sensorSigma_nT = 15.0;
        o.t_unix_s = s.t_unix_s;
        out.push_back(o);
    }
    return out;
}

calib::CalibrationParams paramsOf(const Eigen::Matrix3d& m, const Eigen::Vector3d& o) {
    calib::CalibrationParams p;
    p.matrix = m;
    p.offset_nT = o;
    return p;
}

// --- parsing -------------------------------------------------------------------------------

TEST(Events, ParseAndResolveOrbitsIntoSeconds) {
    const Scenario sc = parse(baseText(
        "[[events]]\ntype = \"offset_step\"\nat_orbit = 1.0\noffset_nT = [1500.0, 0.0, 0.0]\n"
        "[[events]]\ntype = \"offset_drift\"\nat_s = 600.0\nuntil_orbit = 1.5\n"
        "rate_nT_per_orbit = [50.0, 0.0, -25.0]\n"
        "[[events]]\ntype = \"gain_step\"\nat_s = 3000.0\ngain_delta = [0.01, 0.0, -0.02]\n"));
    ASSERT_EQ(sc.events.size(), 3U);
    EXPECT_EQ(sc.events[0].kind, EventKind::OFFSET_STEP);
    EXPECT_EQ(sc.events[1].kind, EventKind::OFFSET_DRIFT);
    EXPECT_EQ(sc.events[2].kind, EventKind::GAIN_STEP);
    EXPECT_EQ(sim::toString(EventKind::OFFSET_DRIFT), "offset_drift");
    const SimRun run = simulate(sc, 1);
    ASSERT_EQ(run.events.size(), 3U);
    const double period = run.period_s;
    EXPECT_NEAR(run.events[0].event.start_s, period, 1e-9);
    EXPECT_NEAR(run.events[1].event.start_s, 600.0, 1e-12);
    EXPECT_NEAR(run.events[1].event.end_s, 1.5 * period, 1e-9);
    EXPECT_NEAR(run.events[1].event.rate_nT_per_s[0], 50.0 / period, 1e-12);
    EXPECT_NEAR(run.events[2].event.start_s, 3000.0, 1e-12);
}

TEST(Events, BadEventsAreErrorsNamingTheKeyAndLine) {
    expectError(baseText("[[events]]\ntype = \"offset_jump\"\nat_s = 1.0\n"),
                "events[1].type: unknown value \"offset_jump\"");
    expectError(baseText("[[events]]\nat_s = 1.0\noffset_nT = [1.0, 0.0, 0.0]\n"),
                "events[1].type: missing");
    expectError(baseText("[[events]]\ntype = \"offset_step\"\noffset_nT = [1.0, 0.0, 0.0]\n"),
                "events[1].at_s: give exactly one of at_s and at_orbit");
    expectError(baseText("[[events]]\ntype = \"offset_step\"\nat_s = 1.0\nat_orbit = 1.0\n"
                         "offset_nT = [1.0, 0.0, 0.0]\n"),
                "exactly one of at_s and at_orbit");
    expectError(baseText("[[events]]\ntype = \"offset_step\"\nat_s = 1.0\n"),
                "events[1].offset_nT: missing");
    expectError(baseText("[[events]]\ntype = \"offset_drift\"\nat_s = 1.0\n"),
                "exactly one of rate_nT_per_s and rate_nT_per_orbit");
    expectError(baseText("[[events]]\ntype = \"offset_drift\"\nat_s = 100.0\nuntil_s = 50.0\n"
                         "rate_nT_per_s = [1.0, 0.0, 0.0]\n"),
                "until_s: must be later than at_s");
    expectError(
        baseText("[[events]]\ntype = \"offset_step\"\nat_s = 1.0\noffset_nT = [1.0, 0.0, 0.0]\n"
                 "rate_nT_per_s = [1.0, 0.0, 0.0]\n"),
        "test.toml:17: events[1].rate_nT_per_s: unknown key");
    expectError("events = 3\n" + baseText(""), "events: expected an array of tables");
    // A gain step that makes M not positive definite is refused at create().
    const Scenario sc = parse(
        baseText("[[events]]\ntype = \"gain_step\"\nat_s = 1.0\ngain_delta = [-0.99, 0.0, 0.0]\n"));
    std::mt19937_64 rng(1);
    const sim::DipoleField field{80.8, -72.6, 29733.0};
    auto s = Simulator::create(sc, field, nullptr, rng);
    ASSERT_FALSE(s);
    EXPECT_NE(s.error().message.find("events[1]: gain_delta"), std::string::npos)
        << s.error().message;
}

// --- the truth in the samples ---------------------------------------------------------------

TEST(Events, SamplesCarryTheTruthBeforeAndAfterEachEvent) {
    const Scenario sc = parse(baseText(
        "[[events]]\ntype = \"offset_step\"\nat_s = 2000.0\noffset_nT = [1500.0, 0.0, 0.0]\n"
        "[[events]]\ntype = \"offset_drift\"\nat_s = 4000.0\nuntil_s = 6000.0\n"
        "rate_nT_per_s = [0.0, 0.5, 0.0]\n"
        "[[events]]\ntype = \"gain_step\"\nat_s = 8000.0\ngain_delta = [0.01, 0.0, -0.02]\n"));
    const SimRun run = simulate(sc, 3);
    ASSERT_GT(run.samples.size(), 1000U);
    const Eigen::Vector3d o0(100.0, -200.0, 300.0);
    Eigen::Matrix3d m0;
    m0 << 1.02, 0.01, 0.0, 0.01, 0.98, 0.0, 0.0, 0.0, 1.01;
    for (const SimSample& s : run.samples) {
        const double t = s.t_unix_s - run.samples.front().t_unix_s;
        Eigen::Vector3d o = o0;
        Eigen::Matrix3d m = m0;
        if (t >= 2000.0) {
            o.x() += 1500.0;
        }
        if (t > 4000.0) {
            o.y() += 0.5 * (std::min(t, 6000.0) - 4000.0);
        }
        if (t >= 8000.0) {
            m(0, 0) += 0.01;
            m(2, 2) -= 0.02;
        }
        ASSERT_LT((s.offsetTrue_nT - o).norm(), 1e-9) << "t = " << t;
        ASSERT_LT((s.matrixTrue - m).norm(), 1e-15) << "t = " << t;
        // The truth inverts the raw (noise-free) field exactly: B_C = M (B_raw − o).
        ASSERT_LT((m * (s.fieldRaw_S_nT - o) - s.fieldTrue_S_nT).norm(), 1e-6) << "t = " << t;
    }
    ASSERT_EQ(run.events.size(), 3U);
    EXPECT_EQ(run.events[0].firstSample, 200U);
    EXPECT_NEAR(run.events[0].before.offset_nT.x(), 100.0, 1e-9);
    EXPECT_NEAR(run.events[0].after.offset_nT.x(), 1600.0, 1e-9);
    EXPECT_NEAR(run.events[0].after.bias_nT.x(), -1600.0, 1e-9);  // paper b = −o
    EXPECT_NEAR(run.events[1].before.offset_nT.y(), -200.0, 1e-9);
    EXPECT_NEAR(run.events[1].after.offset_nT.y(), -200.0 + 1000.0, 1e-9);
    EXPECT_NEAR(run.events[2].before.matrix(2, 2), 1.01, 1e-15);
    EXPECT_NEAR(run.events[2].after.matrix(2, 2), 0.99, 1e-15);
    EXPECT_NEAR(run.events[2].after.gain.x(), 1.03, 1e-15);
}

TEST(Events, ShippedScenariosCarryTheirEvents) {
    const Scenario step = shipped("step-change");
    ASSERT_EQ(step.events.size(), 1U);
    EXPECT_EQ(step.events[0].kind, EventKind::OFFSET_STEP);
    EXPECT_DOUBLE_EQ(*step.events[0].startOrbit, 8.0);
    EXPECT_DOUBLE_EQ(step.events[0].offset_nT[0], 1500.0);
    const Scenario drift = shipped("drift");
    ASSERT_EQ(drift.events.size(), 1U);
    EXPECT_EQ(drift.events[0].kind, EventKind::OFFSET_DRIFT);
    EXPECT_DOUBLE_EQ((*drift.events[0].rate_nT_per_orbit)[0], 50.0);
}

// --- estimation on the shipped scenarios ----------------------------------------------------

// Last-orbit RMS of the residual with the set each estimator had *before* the sample (what the
// daemon would have applied), against the floor: the same residual with the true set at t.
TEST(Drift, EkfWithDefaultQFollowsTheDriftAndAnEstimatorWithoutProcessNoiseDoesNot) {
    const SimRun run = simulate(shipped("drift"), 23);
    ASSERT_GT(run.samples.size(), 40000U);
    const auto obs = observations(run, REF_SIGMA_NT);
    const calib::ModelSpec spec{calib::ModelKind::SYM, 0};
    calib::EkfEstimator ekf(spec);  // the default process noise
    calib::EkfEstimator ekfConst(spec, calib::EkfConfig::constantParameters());
    calib::RlsEstimator rls(spec);
    const auto perOrbit = static_cast<std::size_t>(run.period_s / run.dt_s);
    const std::size_t lastStart = obs.size() - perOrbit;
    calib::ResidualAccumulator accEkf, accConst, accRls, accFloor;
    calib::CalibrationParams rlsSet;
    for (std::size_t i = 0; i < obs.size(); ++i) {
        const calib::Observation& o = obs[i];
        if (i >= lastStart) {
            accEkf.add(calib::apply(ekf.params(), o).norm() - o.refMagnitude_nT);
            accConst.add(calib::apply(ekfConst.params(), o).norm() - o.refMagnitude_nT);
            if ((i - lastStart) % 50 == 0) {
                ASSERT_TRUE(rls.estimate(rlsSet));
            }
            accRls.add(calib::apply(rlsSet, o).norm() - o.refMagnitude_nT);
            const SimSample& s = run.samples[i];
            accFloor.add(calib::apply(paramsOf(s.matrixTrue, s.offsetTrue_nT), o).norm() -
                         o.refMagnitude_nT);
        }
        ekf.update(o);
        ekfConst.update(o);
        rls.update(o);
    }
    const double floor = accFloor.stats().rms_nT;
    const double rEkf = accEkf.stats().rms_nT / floor;
    const double rConst = accConst.stats().rms_nT / floor;
    const double rRls = accRls.stats().rms_nT / floor;
    RecordProperty("floor_nT", std::to_string(floor));
    RecordProperty("ekf_ratio", std::to_string(rEkf));
    RecordProperty("ekf_q0_ratio", std::to_string(rConst));
    RecordProperty("rls_ratio", std::to_string(rRls));
    std::printf(
        "drift, last orbit: floor %.2f nT; ekf (default Q) %.3f, ekf (Q = 0) %.3f, rls %.3f "
        "x floor\n",
        floor, rEkf, rConst, rRls);
    EXPECT_LE(rEkf, 1.2) << "EKF with the default Q, last orbit RMS / floor";
    EXPECT_GT(rConst, 1.2) << "EKF with Q = 0 keeps up with the drift?";
    EXPECT_GT(rRls, 1.2) << "RLS (no process noise) keeps up with the drift?";
}

TEST(StepChange, DetectedWithinAQuarterOrbitAndRelearnedAfterInflation) {
    const SimRun run = simulate(shipped("step-change"), 17);
    ASSERT_EQ(run.events.size(), 1U);
    const auto obs = observations(run, REF_SIGMA_NT);
    const calib::ModelSpec spec{calib::ModelKind::SYM, 0};
    calib::EkfEstimator ekf(spec);
    calib::ChangeDetectorConfig dc;
    dc.sampleInterval_s = run.dt_s;
    dc.falseAlarmInterval_s = 100.0 * run.period_s;
    calib::ChangeDetector det(dc);
    const std::size_t stepAt = run.events[0].firstSample;
    EXPECT_EQ(run.samples[stepAt].offsetTrue_nT.x(), run.events[0].after.offset_nT.x());
    const double tStep = run.events[0].t_unix_s;
    // The detector watches the residuals of the set learned so far (the EKF's, a priori),
    // once the EKF has had one orbit to converge.
    const auto warmUp = static_cast<std::size_t>(run.period_s / run.dt_s);
    std::vector<calib::ChangeEvent> events;
    double relearnedAt = -1.0;
    for (std::size_t i = 0; i < obs.size(); ++i) {
        const calib::Observation& o = obs[i];
        const double r = calib::apply(ekf.params(), o).norm() - o.refMagnitude_nT;
        calib::Linearisation lin;
        calib::linearise(spec, ekf.params(), o, lin);
        if (i >= warmUp) {
            if (calib::ChangeEvent ev = det.update(r, std::sqrt(lin.variance_nT2), o.t_unix_s)) {
                events.push_back(ev);
                ekf.inflate(1.0, calib::EKF_OFFSETS);
            }
        }
        ekf.update(o);
        if (i > stepAt && relearnedAt < 0.0) {
            // Re-learned: settled (σ below 10 nT, not just inflated) and within 4σ.
            const auto& after = run.events[0].after;
            const double sx = std::sqrt(ekf.covariance()(6, 6));
            if (sx < 10.0 &&
                std::abs(ekf.params().offset_nT.x() - after.offset_nT.x()) < 4.0 * sx) {
                relearnedAt = o.t_unix_s;
            }
        }
    }
    ASSERT_FALSE(events.empty());
    std::size_t firstAfter = events.size();
    for (std::size_t i = 0; i < events.size(); ++i) {
        if (events[i].t_unix_s >= tStep) {
            firstAfter = i;
            break;
        }
    }
    ASSERT_LT(firstAfter, events.size()) << "the step was not detected";
    const double delay = events[firstAfter].t_unix_s - tStep;
    RecordProperty("detection_delay_s", std::to_string(delay));
    RecordProperty("false_alarms_before_step", std::to_string(firstAfter));
    std::printf(
        "step-change: detected %.0f s after the step (%.3f orbit), %zu alarms before, "
        "%zu in all; offset x within 4 sigma %.0f s after the step\n",
        delay, delay / run.period_s, firstAfter, events.size(), relearnedAt - tStep);
    EXPECT_LE(delay, 0.25 * run.period_s);
    EXPECT_LE(firstAfter, 1U) << "false alarms in 8 orbits at one per 100 orbits";
    ASSERT_GT(relearnedAt, 0.0) << "never re-learned";
    EXPECT_LE(relearnedAt - tStep, 1.5 * run.period_s);
    // At the end every offset is within 4σ of the post-step truth and 20 nT (the filter's σ
    // ignores the reference error's correlation, so the absolute bound is the honest one).
    const Eigen::Vector3d err = ekf.params().offset_nT - run.events[0].after.offset_nT;
    std::printf("step-change: final offset error (%.1f, %.1f, %.1f) nT, filter sigma %.1f nT\n",
                err.x(), err.y(), err.z(), std::sqrt(ekf.covariance()(6, 6)));
    EXPECT_LT(err.cwiseAbs().maxCoeff(), 20.0);
}

TEST(StepChange, SegmentationFindsTheStepAndFitsEachSegmentWithinFourSigma) {
    const SimRun run = simulate(shipped("step-change"), 17);
    ASSERT_EQ(run.events.size(), 1U);
    const auto obs = observations(run, REF_SIGMA_NT);
    calib::SegmentationConfig cfg;
    cfg.spec = calib::ModelSpec{calib::ModelKind::SYM, 0};
    auto seg = calib::segmentRecording(obs, cfg);
    ASSERT_TRUE(seg) << seg.error().message;
    ASSERT_EQ(seg->changes.size(), 1U) << "changes found: " << seg->changes.size();
    ASSERT_EQ(seg->segments.size(), 2U);
    const double tStep = run.events[0].t_unix_s;
    const double err = seg->changes[0].t_unix_s - tStep;
    RecordProperty("location_error_s", std::to_string(err));
    std::printf(
        "segments: change at %+.0f s from the step (%.4f orbit), gain %.0f > penalty %.0f\n", err,
        err / run.period_s, seg->changes[0].gain, seg->changes[0].penalty);
    EXPECT_LE(std::abs(err), 0.25 * run.period_s);
    const sim::TruthParams truths[2] = {run.events[0].before, run.events[0].after};
    for (int k = 0; k < 2; ++k) {
        const calib::FitReport& f = seg->segments[static_cast<std::size_t>(k)].fit;
        const double kappa = seg->segments[static_cast<std::size_t>(k)].correlationInflation;
        std::printf("segment %d: N/N_eff %.1f (sigma x %.2f)\n", k, kappa, std::sqrt(kappa));
        EXPECT_GT(kappa, 1.0) << "the external field is correlated along the orbit";
        const calib::ParamVec t =
            calib::pack(paramsOf(truths[k].matrix, truths[k].offset_nT), cfg.spec);
        for (int i = 0; i < t.size(); ++i) {
            EXPECT_LT(std::abs(f.values(i) - t(i)), 4.0 * f.sigma(i))
                << "segment " << k << " " << f.names[static_cast<std::size_t>(i)] << " "
                << f.values(i) << " vs " << t(i) << " sigma " << f.sigma(i);
        }
    }
}

TEST(StepChange, NoSegmentsOnAnUnchangedRecording) {
    Scenario sc = shipped("step-change");
    sc.events.clear();
    const SimRun run = simulate(sc, 17);
    const auto obs = observations(run, REF_SIGMA_NT);
    calib::SegmentationConfig cfg;
    auto seg = calib::segmentRecording(obs, cfg);
    ASSERT_TRUE(seg) << seg.error().message;
    EXPECT_EQ(seg->changes.size(), 0U)
        << "spurious change at " << (seg->changes.empty() ? 0.0 : seg->changes[0].t_unix_s);
    ASSERT_EQ(seg->segments.size(), 1U + seg->changes.size());
    EXPECT_EQ(seg->segments.front().begin, 0U);
    EXPECT_EQ(seg->segments.back().end, obs.size());
}

}  // namespace
