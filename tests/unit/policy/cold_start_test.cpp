// SPDX-License-Identifier: Apache-2.0
// The daemon's cold start (no persisted and no ground set): the policy's first-set bounds and
// `offerFirstSet` (auto activates, manual waits and `activate` applies the first-set bounds
// instead of the change bound, frozen and a weak gate block), and PolicyRunner's window on a
// BRMM-like synthetic stream screened against the active set as the sample loop does:
// QUALITY_UNCALIBRATED on every sample until the first set is active, the bootstrap as a policy
// event, the estimators restarted from the first set, a degenerate window retried, no window
// when the factory set explains the data or a prior set is persisted.
#include <bit>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "app/config.hpp"
#include "app/dds_convert.hpp"
#include "app/file_system.hpp"
#include "app/policy_runner.hpp"
#include "calib/covariance_model.hpp"
#include "calib/screening.hpp"
#include "state_fixtures.hpp"
#include "synthetic.hpp"
#include "temp_dir.hpp"

namespace {

namespace fs = std::filesystem;
namespace d = magcal::daemon;
using namespace policy_test;

CalibrationParams identity() {
    return CalibrationParams{};
}

std::vector<pol::Event> drain(pol::Policy& p) {
    std::vector<pol::Event> out;
    pol::Event e;
    while (p.popEvent(e)) {
        out.push_back(e);
    }
    return out;
}

pol::ObservabilitySummary determined() {
    pol::ObservabilitySummary o;
    o.known = true;
    o.conditionNumber = 50.0;
    return o;
}

TEST(FirstSetBounds, AbsoluteBoundsNameTheFirstSetKeysAndNoChangeBoundApplies) {
    const pol::Bounds b{};
    const pol::FirstSetBounds first{};
    // The BRMM-like truth is 35.8 µT from the identity: the change bound refuses it, the
    // first-set bounds (no parent set) accept it.
    const CalibrationParams factory = identity();
    const pol::BoundsCheck change = pol::checkBounds(truthSet(), b, &factory);
    EXPECT_FALSE(change.ok);
    EXPECT_TRUE(change.change);
    EXPECT_TRUE(pol::checkFirstSetBounds(truthSet(), first, b).ok);
    // An offset within the sensor's range but beyond policy.offset_max_nT (200 µT) is a
    // plausible first set.
    CalibrationParams far = truthSet();
    far.offset_nT(1) = -350000.0;
    EXPECT_FALSE(pol::checkBounds(far, b).ok);
    EXPECT_TRUE(pol::checkFirstSetBounds(far, first, b).ok);

    CalibrationParams g = truthSet();
    g.matrix(1, 1) = 2.3;
    pol::BoundsCheck c = pol::checkFirstSetBounds(g, first, b);
    EXPECT_FALSE(c.ok);
    EXPECT_EQ(std::string(c.param.data()), "M22");
    EXPECT_EQ(std::string(pol::view(c.message)), "M22=2.3 above first_set_gain_max 2");
    g.matrix(1, 1) = 0.4;
    c = pol::checkFirstSetBounds(g, first, b);
    EXPECT_NE(std::string(pol::view(c.message)).find("below first_set_gain_min 0.5"),
              std::string::npos)
        << pol::view(c.message);
    CalibrationParams o = truthSet();
    o.offset_nT(0) = 900000.0;
    c = pol::checkFirstSetBounds(o, first, b);
    EXPECT_FALSE(c.ok);
    EXPECT_EQ(std::string(c.param.data()), "o_x");
    EXPECT_NE(std::string(pol::view(c.message)).find("first_set_offset_max_nT"), std::string::npos);
    // The other absolute bounds still apply (soft iron, finiteness).
    CalibrationParams s = truthSet();
    s.matrix(0, 1) = 0.5;
    EXPECT_EQ(std::string(pol::checkFirstSetBounds(s, first, b).param.data()), "M12");
    s.matrix(0, 1) = std::nan("");
    EXPECT_TRUE(pol::checkFirstSetBounds(s, first, b).nonFinite);
}

TEST(FirstSetOffer, AutoActivatesAndLogsTheColdStartAsAnEvent) {
    pol::PolicyConfig cfg;
    cfg.mode = pol::Mode::AUTO;
    pol::Policy p(cfg, identity(), 1.8e9);
    ASSERT_TRUE(p.offerFirstSet(truthSet(), determined(), 40.0, 1.8e9 + 6000.0, "figures"));
    const auto ev = drain(p);
    ASSERT_EQ(ev.size(), 2U);
    EXPECT_EQ(ev[0].kind, pol::EventKind::COLD_START);
    EXPECT_EQ(std::string(pol::view(ev[0].message)), "cold start: figures");
    EXPECT_DOUBLE_EQ(ev[0].t_unix_s, 1.8e9 + 6000.0);
    EXPECT_EQ(ev[1].kind, pol::EventKind::ACTIVATED);
    EXPECT_EQ(p.active().version, 2U);
    EXPECT_EQ(p.active().parentVersion, 1U);
    EXPECT_EQ(p.active().origin, pol::Origin::LEARNED);
    EXPECT_DOUBLE_EQ(p.active().validationRms_nT, 40.0);
    EXPECT_TRUE(p.active().params.offset_nT.isApprox(truthSet().offset_nT, 0.0));
    EXPECT_TRUE(p.monitoring()) << "a first set is watched for rollback like any activation";
}

TEST(FirstSetOffer, ManualWaitsAndActivateAppliesTheFirstSetBounds) {
    pol::PolicyConfig cfg;
    cfg.mode = pol::Mode::MANUAL;
    pol::Policy p(cfg, identity(), 1.8e9);
    ASSERT_TRUE(p.offerFirstSet(truthSet(), determined(), 40.0, 1.8e9 + 6000.0, "figures"));
    auto ev = drain(p);
    ASSERT_EQ(ev.size(), 2U);
    EXPECT_EQ(ev[1].kind, pol::EventKind::CANDIDATE);
    EXPECT_EQ(p.active().version, 1U) << "manual: nothing changes until the operator acts";
    ASSERT_NE(p.candidate(), nullptr);
    EXPECT_TRUE(p.candidateIsFirstSet());
    pol::Command a;
    a.commandId = 9;
    a.kind = pol::CommandKind::ACTIVATE;
    const pol::CommandResult r = p.handle(a, 1.8e9 + 6100.0);
    // 35.8 µT from the identity: beyond max_offset_change_nT, within the first-set bounds.
    EXPECT_TRUE(r.accepted) << r.message;
    EXPECT_EQ(p.active().origin, pol::Origin::LEARNED);
    EXPECT_TRUE(p.active().params.offset_nT.isApprox(truthSet().offset_nT, 0.0));
    EXPECT_FALSE(p.candidateIsFirstSet());

    // A learned candidate (not a first set) is still held to the change bound.
    pol::Policy q(cfg, identity(), 1.8e9);
    pol::Command load;
    load.commandId = 10;
    load.kind = pol::CommandKind::LOAD;
    load.setA = truthSet();
    EXPECT_TRUE(q.handle(load, 1.8e9).accepted);
    EXPECT_FALSE(q.candidateIsFirstSet());
    a.commandId = 11;
    const pol::CommandResult rq = q.handle(a, 1.8e9 + 1.0);
    EXPECT_FALSE(rq.accepted);
    EXPECT_NE(rq.message.find("change of o_x"), std::string::npos) << rq.message;
}

TEST(FirstSetOffer, FrozenWeakGateAndBoundsBlockWithAReason) {
    pol::PolicyConfig cfg;
    cfg.mode = pol::Mode::FROZEN;
    pol::Policy frozen(cfg, identity(), 1.8e9);
    EXPECT_FALSE(frozen.offerFirstSet(truthSet(), determined(), 40.0, 1.8e9, "x"));
    auto ev = drain(frozen);
    ASSERT_EQ(ev.size(), 2U);
    EXPECT_EQ(ev[0].kind, pol::EventKind::COLD_START);
    EXPECT_EQ(ev[1].kind, pol::EventKind::ACTIVATION_BLOCKED);
    EXPECT_NE(std::string(pol::view(ev[1].message)).find("frozen"), std::string::npos);
    EXPECT_EQ(frozen.active().version, 1U);

    cfg.mode = pol::Mode::AUTO;
    pol::Policy weak(cfg, identity(), 1.8e9);
    pol::ObservabilitySummary w = determined();
    w.weakCount = 2;
    std::snprintf(w.weakParameters.data(), w.weakParameters.size(), "M33,o_z");
    EXPECT_FALSE(weak.offerFirstSet(truthSet(), w, 40.0, 1.8e9, "x"));
    ev = drain(weak);
    ASSERT_EQ(ev.size(), 2U);
    EXPECT_NE(std::string(pol::view(ev[1].message)).find("M33,o_z"), std::string::npos)
        << pol::view(ev[1].message);
    EXPECT_FALSE(weak.offerFirstSet(truthSet(), pol::ObservabilitySummary{}, 40.0, 1.8e9, "x"))
        << "no observability report: blocked";
    EXPECT_EQ(weak.active().version, 1U);

    pol::Policy bad(cfg, identity(), 1.8e9);
    CalibrationParams g = truthSet();
    g.matrix(2, 2) = 0.3;
    EXPECT_FALSE(bad.offerFirstSet(g, determined(), 40.0, 1.8e9, "x"));
    ev = drain(bad);
    ASSERT_EQ(ev.size(), 2U);
    EXPECT_NE(std::string(pol::view(ev[1].message)).find("M33=0.3 below first_set_gain_min"),
              std::string::npos)
        << pol::view(ev[1].message);
}

// --- PolicyRunner

struct TempDir : magcal::test::TempDir {  // tests/support
    TempDir() : magcal::test::TempDir("cold_start") {}
};

magcal::geo::FrameTransformer frames() {
    return magcal::test::testFrames();
}

/// The runner configured from the daemon's defaults (cold start on), a diag model, a window
/// of 6000 s = 200 samples of the synthetic stream.
d::PolicyRunner::Options coldOptions(pol::Mode mode) {
    d::Config cfg = d::defaultConfig();
    EXPECT_TRUE(d::setConfigValue(cfg, "calibration.model", "diag"));
    EXPECT_TRUE(d::setConfigValue(cfg, "calibration.cold_start_window_s", "6000"));
    EXPECT_TRUE(d::setConfigValue(cfg, "calibration.cold_start_max_samples", "500"));
    d::PolicyRunner::Options o = d::PolicyRunner::optionsFrom(cfg);
    o.policy.mode = mode;
    o.policy.holdoutEvery = 5;
    o.policy.minValidationSamples = 50;
    return o;
}

/// Feeds the synthetic stream as the daemon does: the screen (25 % rule, outliers) against the
/// policy's active set, as SampleLoop::evaluate, then PolicyRunner::onSample, the control path
/// (statusTick, drainEvents) every 20 samples.
struct Harness {
    Harness(const std::string& dir, pol::Mode mode, const CalibrationParams& factory,
            CalibrationParams truth = truthSet())
        : store(posix, {.dir = dir}),
          log(d::LogLevel::ERROR),
          orbit(64, 100.0, 1000.0),
          gen(21, std::move(truth)),
          runner((store.open(), coldOptions(mode)), factory, frames(), store, log, 1.8e9) {
        sinks.publishActive = [this](const pol::VersionedSet& v) { published.push_back(v); };
        sinks.resetEstimators = [this](const CalibrationParams& p) { resets.push_back(p); };
        runner.restore();
    }
    /// n samples; counts those published without QUALITY_UNCALIBRATED before the first
    /// activation (beforeActivation) and those flagged after it (afterActivation).
    void run(int n) {
        for (int i = 0; i < n; ++i) {
            const pol::SampleInput s = gen.next();
            d::OrbitState os;
            os.t_unix_s = s.obs.t_unix_s;
            os.pos_m = s.orbit.pos_m;
            (void)orbit.push(os);
            d::SampleInput in;
            in.t_unix_s = s.obs.t_unix_s;
            in.field_S_nT = s.obs.field_S_nT;
            in.learn = runner.learnNext();
            d::SampleOutput out;
            out.refMagnitude_nT = s.obs.refMagnitude_nT;
            out.refSigma_nT = s.obs.refSigma_nT;
            calib::ScreenInput si;
            si.obs = s.obs;
            out.reason = screen.check(si, runner.policy().active().params);
            out.orbit = orbit.at(in.t_unix_s, out.orbitState);
            (void)runner.onSample(in, out, runner.policy().active().params);
            const std::uint32_t q = d::calibratedQualityFlags(0, out.flags, false);
            const bool flagged = (q & magcal_QUALITY_UNCALIBRATED) != 0;
            if (published.empty()) {
                ++samplesBefore;
                unflaggedBefore += flagged ? 0 : 1;
            } else {
                flaggedAfter += flagged ? 1 : 0;
            }
            if (out.reason == calib::RejectReason::ACCEPTED) {
                ++accepted;
            }
            if (++sinceControl == 20) {
                sinceControl = 0;
                runner.statusTick();
                runner.drainEvents(sinks, 1, 0.0);
            }
        }
    }

    d::PosixFileSystem posix;
    d::StateStore store;
    d::Logger log;
    d::OrbitBuffer orbit;
    Generator gen;
    d::PolicyRunner runner;
    d::PolicyRunner::Sinks sinks;
    calib::Screening screen;
    std::vector<pol::VersionedSet> published;
    std::vector<CalibrationParams> resets;
    int sinceControl{0};
    int samplesBefore{0}, unflaggedBefore{0}, flaggedAfter{0}, accepted{0};
};

TEST(ColdStartRunner, BootstrapsAFirstSetWithinTheWindowAndFlagsEverySampleBefore) {
    TempDir dir;
    {
        Harness h(dir.str(), pol::Mode::AUTO, identity());
        ASSERT_EQ(h.runner.coldStart(), d::PolicyRunner::ColdStart::COLLECTING);
        EXPECT_EQ(h.runner.coldStartCapacity(), 500U) << "allocated at start-up";
        h.run(190);
        EXPECT_TRUE(h.published.empty()) << "the window is not complete yet";
        EXPECT_GT(h.runner.coldStartSamples(), 150U)
            << "samples the factory set rejects go to the window, not away";
        // The 25 % rule against the identity rejects most samples of a 35.8 µT offset.
        EXPECT_LT(h.accepted, 100);
        h.run(210);  // 400 samples = 2 windows of 6000 s
        ASSERT_EQ(h.published.size(), 1U) << "the first set is active after one window";
        EXPECT_EQ(h.runner.coldStart(), d::PolicyRunner::ColdStart::DONE);
        EXPECT_EQ(h.runner.coldStartCapacity(), 0U) << "the window's memory is released";
        const pol::VersionedSet& v = h.published[0];
        EXPECT_EQ(v.origin, pol::Origin::LEARNED);
        EXPECT_EQ(v.parentVersion, 1U);
        // Every parameter near the truth (the stream's noise is 15 nT, 200 samples).
        EXPECT_NEAR(v.params.offset_nT.x(), truthSet().offset_nT.x(), 300.0);
        EXPECT_NEAR(v.params.offset_nT.y(), truthSet().offset_nT.y(), 300.0);
        EXPECT_NEAR(v.params.offset_nT.z(), truthSet().offset_nT.z(), 300.0);
        EXPECT_NEAR(v.params.matrix(0, 0), 0.84, 0.01);
        EXPECT_NEAR(v.params.matrix(1, 1), 0.79, 0.01);
        ASSERT_NE(h.runner.coldStartFit(), nullptr);
        EXPECT_GT(h.runner.coldStartFit()->sigma.size(), 0);
        // Its quality is its own bootstrap fit's, on the whole window (the trained window holds
        // only the few samples the factory set accepted): nlls, the same σ, and the truth
        // within 4σ of it.
        const pol::SetQuality& q = h.runner.policy().active().quality;
        ASSERT_TRUE(q.known);
        EXPECT_EQ(q.estimator, pol::Estimator::NLLS);
        EXPECT_EQ(q.sigma, h.runner.coldStartFit()->sigma);
        EXPECT_EQ(q.train.n, h.runner.coldStartFit()->train.n);
        EXPECT_GT(q.train.n, 150U);
        const calib::ModelSpec spec{calib::ModelKind::DIAG, 0};
        const calib::ParamVec err = calib::pack(v.params, spec) - calib::pack(truthSet(), spec);
        ASSERT_EQ(err.size(), q.sigma.size());
        for (Eigen::Index i = 0; i < err.size(); ++i) {
            EXPECT_LT(std::abs(err(i)), 4.0 * q.sigma(i))
                << calib::paramNames(spec)[static_cast<std::size_t>(i)] << " σ " << q.sigma(i);
        }
        // The estimators restart from the first set.
        ASSERT_EQ(h.resets.size(), 1U);
        EXPECT_TRUE(h.resets[0].offset_nT.isApprox(v.params.offset_nT, 0.0));
        // Never silently calibrated: every sample before the activation carried the flag, none
        // after it.
        EXPECT_GT(h.samplesBefore, 150);
        EXPECT_EQ(h.unflaggedBefore, 0);
        EXPECT_EQ(h.flaggedAfter, 0);
        // Persisted: a restart on the same state has a prior set, so no cold start.
        ASSERT_TRUE(h.store.active().has_value());
        EXPECT_TRUE(h.store.flush(0.0));
    }
    Harness again(dir.str(), pol::Mode::AUTO, identity());
    EXPECT_EQ(again.runner.coldStart(), d::PolicyRunner::ColdStart::OFF);
    EXPECT_EQ(again.runner.coldStartCapacity(), 0U);
}

/// magcal/params of the policy's active set, as magcald publishes it.
magcal_CalibrationParams paramsTopic(const d::PolicyRunner& r) {
    magcal_CalibrationParams m{};
    d::toIdl(r.policy().active(), 3, magcal_MODEL_DIAG, magcal_ORIGIN_LEARNED, m);
    return m;
}

/// The calibrated covariance the sample pipeline publishes for `obs` with the active set.
Eigen::Matrix3d calibratedCovariance(const d::PolicyRunner& r, const calib::Observation& obs) {
    const pol::VersionedSet& a = r.policy().active();
    calib::CalibratedCovarianceModel m;
    m.set(a.quality.spec, a.params, Eigen::MatrixXd(a.quality.covariance));
    EXPECT_TRUE(m.hasParameterTerm());
    return m.at(obs);
}

TEST(ColdStartRunner, ARestartKeepsTheFirstSetsSigmaAndCovarianceBitForBit) {
    TempDir dir;
    magcal_CalibrationParams before{};
    pol::SetQuality qBefore;
    std::vector<Eigen::Matrix3d> covBefore;
    std::vector<calib::Observation> probes;
    {
        Harness h(dir.str(), pol::Mode::AUTO, identity());
        h.run(400);
        ASSERT_EQ(h.published.size(), 1U) << "the first set is active after one window";
        qBefore = h.runner.policy().active().quality;
        ASSERT_TRUE(qBefore.known) << "the learned set carries its quality";
        before = paramsTopic(h.runner);
        ASSERT_TRUE(before.sigma_valid);
        for (int i = 0; i < 5; ++i) {
            calib::Observation o = h.gen.next().obs;
            o.sensorSigma_nT = h.runner.options().sensorSigma_nT;
            probes.push_back(o);
            covBefore.push_back(calibratedCovariance(h.runner, o));
        }
        EXPECT_TRUE(h.store.flush(0.0));
    }
    for (int restart = 0; restart < 2; ++restart) {  // restored, then written back and restored
        Harness again(dir.str(), pol::Mode::AUTO, identity());
        EXPECT_TRUE(again.store.refusedSets().empty());
        const pol::VersionedSet& a = again.runner.policy().active();
        ASSERT_TRUE(a.quality.known) << "restart " << restart << ": quality lost";
        EXPECT_EQ(a.quality.estimator, qBefore.estimator);
        EXPECT_EQ(a.quality.covariance, qBefore.covariance);
        EXPECT_EQ(a.quality.steps, qBefore.steps);
        EXPECT_EQ(a.quality.train.n, qBefore.train.n);
        EXPECT_EQ(a.quality.heldOutSamples, qBefore.heldOutSamples);
        const magcal_CalibrationParams after = paramsTopic(again.runner);
        EXPECT_EQ(std::memcmp(&after.sigma, &before.sigma, sizeof before.sigma), 0)
            << "sigma on magcal/params changed across the restart";
        EXPECT_EQ(after.sigma_valid, before.sigma_valid);
        EXPECT_EQ(std::bit_cast<std::uint64_t>(after.condition_number),
                  std::bit_cast<std::uint64_t>(before.condition_number));
        EXPECT_EQ(std::memcmp(&after.weakest_direction, &before.weakest_direction,
                              sizeof before.weakest_direction),
                  0);
        EXPECT_EQ(std::memcmp(&after.train, &before.train, sizeof before.train), 0);
        EXPECT_EQ(after.estimator, before.estimator);
        EXPECT_EQ(after.epochs, before.epochs);
        EXPECT_EQ(after.train_start_unix_ns, before.train_start_unix_ns);
        for (std::size_t i = 0; i < probes.size(); ++i) {
            EXPECT_EQ(calibratedCovariance(again.runner, probes[i]), covBefore[i])
                << "calibrated covariance of probe " << i << " changed across the restart";
        }
        // A write (here a mode change) persists the restored quality again.
        pol::Command c;
        c.commandId = static_cast<std::uint64_t>(40 + restart);
        c.kind = pol::CommandKind::SET_MODE;
        c.mode = restart == 0 ? pol::Mode::MANUAL : pol::Mode::AUTO;
        EXPECT_TRUE(again.runner.onCommand(c, 0.0).accepted);
        again.runner.drainEvents(again.sinks, 1, 0.0);
        EXPECT_TRUE(again.store.flush(0.0));
    }
}

TEST(ColdStartRunner, ManualModeWaitsForTheOperator) {
    TempDir dir;
    Harness h(dir.str(), pol::Mode::MANUAL, identity());
    h.run(400);
    EXPECT_TRUE(h.published.empty()) << "manual: the first set waits as the candidate";
    ASSERT_NE(h.runner.policy().candidate(), nullptr);
    EXPECT_TRUE(h.runner.policy().candidateIsFirstSet());
    EXPECT_EQ(h.unflaggedBefore, 0) << "still uncalibrated while it waits";
    EXPECT_TRUE(h.resets.empty());
    pol::Command a;
    a.commandId = 4;
    a.kind = pol::CommandKind::ACTIVATE;
    const pol::CommandResult r = h.runner.onCommand(a, 0.0);
    EXPECT_TRUE(r.accepted) << r.message;
    h.runner.drainEvents(h.sinks, 1, 0.0);
    ASSERT_EQ(h.published.size(), 1U);
    EXPECT_EQ(h.resets.size(), 1U) << "the estimators restart from the activated first set";
}

TEST(ColdStartRunner, ADegenerateWindowIsRetriedAndNeverActivated) {
    TempDir dir;
    Harness h(dir.str(), pol::Mode::AUTO, identity());
    h.gen.degenerate = true;  // the field stays along the sensor's x axis
    h.run(450);
    EXPECT_TRUE(h.published.empty());
    EXPECT_EQ(h.runner.coldStart(), d::PolicyRunner::ColdStart::COLLECTING)
        << "a window without attitude variation gives no set; a new window is collected";
    EXPECT_EQ(h.unflaggedBefore, 0);
}

TEST(ColdStartRunner, NoBootstrapWhenTheFactorySetExplainsTheData) {
    TempDir dir;
    // The factory set is the truth (an on-board set that is right): the window is checked,
    // nothing is offered, the normal learning path goes on; nothing is flagged uncalibrated.
    Harness h(dir.str(), pol::Mode::AUTO, truthSet());
    h.run(400);
    EXPECT_EQ(h.runner.coldStart(), d::PolicyRunner::ColdStart::DONE);
    EXPECT_EQ(h.runner.policy().active().version, 1U);
    EXPECT_TRUE(h.resets.empty());
    EXPECT_EQ(h.unflaggedBefore, h.samplesBefore) << "an on-board set is not 'uncalibrated'";
}

TEST(ColdStartRunner, ConfigKeysReachTheRunnerAndThePolicy) {
    d::Config cfg = d::defaultConfig();
    EXPECT_DOUBLE_EQ(cfg.calibration.coldStartWindow_s, 5700.0) << "about one orbit";
    ASSERT_TRUE(d::setConfigValue(cfg, "policy.first_set_gain_max", "1.5"));
    ASSERT_TRUE(d::setConfigValue(cfg, "policy.first_set_offset_max_nT", "400000"));
    ASSERT_TRUE(d::setConfigValue(cfg, "calibration.cold_start_max_samples", "1234"));
    const d::PolicyRunner::Options o = d::PolicyRunner::optionsFrom(cfg);
    EXPECT_DOUBLE_EQ(o.policy.firstSet.gainMax, 1.5);
    EXPECT_DOUBLE_EQ(o.policy.firstSet.gainMin, 0.5);
    EXPECT_DOUBLE_EQ(o.policy.firstSet.offsetMax_nT, 400000.0);
    EXPECT_EQ(o.coldStartMaxSamples, 1234U);
    EXPECT_DOUBLE_EQ(o.coldStartWindow_s, 5700.0);
    auto bad = d::parseConfig("[policy]\nfirst_set_gain_min = 2.5\n", "t.toml");
    ASSERT_FALSE(bad);
    EXPECT_NE(bad.error().message.find("first_set_gain_min"), std::string::npos)
        << bad.error().message;
}

}  // namespace
