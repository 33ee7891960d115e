// SPDX-License-Identifier: Apache-2.0
// magcald's policy wiring (daemon/app/policy_runner.*) and its IDL side (dds_convert.*): the
// IDL conversions, commands through the IDL with acks and the state store's command history,
// candidate/activate/revert with persistence across a restart, bounds refusal, the status fields,
// and the compare result.
#include "app/policy_runner.hpp"

#include <cstring>
#include <filesystem>
#include <vector>

#include <gtest/gtest.h>

#include "app/dds_convert.hpp"
#include "app/file_system.hpp"
#include "state_fixtures.hpp"
#include "synthetic.hpp"
#include "temp_dir.hpp"

namespace {

namespace fs = std::filesystem;
namespace d = magcal::daemon;
using namespace policy_test;

struct TempDir : magcal::test::TempDir {  // tests/support
    TempDir() : magcal::test::TempDir("policy_runner") {}
};

magcal::geo::FrameTransformer frames() {
    return magcal::test::testFrames();
}

d::PolicyRunner::Options options(pol::Mode mode) {
    d::PolicyRunner::Options o;
    o.policy.mode = mode;
    o.policy.holdoutEvery = 5;
    o.policy.minValidationSamples = 50;
    o.policy.requireObservability = false;  // the gate is covered by policy_test
    o.policy.sensorId = 3;
    o.sensorId = 3;
    o.model = "diag";
    o.spec.kind = calib::ModelKind::DIAG;
    return o;
}

void toIdlSet(const CalibrationParams& p, magcal_ParamSet& s) {
    d::toIdl(p, magcal_MODEL_DIAG, s);
}

magcal_Command command(std::uint64_t id, magcal_CommandKind kind) {
    magcal_Command c{};
    c.command_id = id;
    c.sensor_id = 3;
    c.kind = kind;
    std::strcpy(c.issuer, "test@host");
    return c;
}

/// Feeds the synthetic stream through the runner as the daemon does (orbit buffer, loop output).
struct Harness {
    Harness(const std::string& dir, pol::Mode mode, const CalibrationParams& factory)
        : store(posix, {.dir = dir}),
          log(d::LogLevel::ERROR),
          orbit(64, 100.0, 1000.0),
          gen(11),
          runner((store.open(), options(mode)), factory, frames(), store, log, 1.8e9) {
        // As the DDS adapter converts them (DdsAdapter::publishParams, publishCompare).
        sinks.publishActive = [this](const pol::VersionedSet& v) {
            published.push_back(v);
            origins.push_back(static_cast<magcal_ParamOrigin>(v.origin));
        };
        sinks.publishCompare = [this](const pol::CompareResult& r, std::int64_t wall_ns) {
            magcal_CompareResult cr;
            d::toIdl(r, 3, magcal_MODEL_DIAG, wall_ns, cr);
            compares.push_back(cr);
        };
        sinks.resetEstimators = [this](const CalibrationParams&) { ++resets; };
        runner.restore();
    }
    /// Run n samples with `learned` as the estimator's set; returns samples trained on.
    int run(int n, const CalibrationParams& learned) {
        int trained = 0;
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
            out.reason = calib::RejectReason::ACCEPTED;
            out.orbit = orbit.at(in.t_unix_s, out.orbitState);  // as SampleLoop::process
            lastStep = runner.onSample(in, out, learned);
            trained += in.learn ? 1 : 0;
            lastCalibrated = out.calibrated_S_nT;
            lastRaw = in.field_S_nT;
        }
        runner.drainEvents(sinks, 1, 0.0);
        return trained;
    }
    /// A command as magcald handles one: converted from the IDL, executed, acked in the IDL.
    magcal_CommandAck send(const magcal_Command& c) {
        const pol::CommandResult r = runner.onCommand(d::fromIdl(c), 0.0);
        runner.drainEvents(sinks, 43, 0.0);
        magcal_CommandAck a;
        d::toIdl(r, 3, 42, a);
        return a;
    }
    magcal_Status status() const {
        magcal_Status st{};
        d::toIdl(runner.status(), st);
        return st;
    }

    d::PosixFileSystem posix;
    d::StateStore store;
    d::Logger log;
    d::OrbitBuffer orbit;
    Generator gen;
    d::PolicyRunner runner;
    d::PolicyRunner::Sinks sinks;
    std::vector<pol::VersionedSet> published;
    std::vector<magcal_ParamOrigin> origins;
    std::vector<magcal_CompareResult> compares;
    int resets{0};
    d::PolicyRunner::Step lastStep{};
    std::array<double, 3> lastCalibrated{};
    std::array<double, 3> lastRaw{};
};

TEST(PolicyRunnerIdl, ParamSetAndCommandConvertBothWays) {
    CalibrationParams p = truthSet();
    p.hkCount = 1;
    p.hk_nT_per_unit(0, 0) = 420.0;
    p.hk_nT_per_unit(2, 0) = 610.0;
    magcal_ParamSet s;
    toIdlSet(p, s);
    EXPECT_EQ(s.model, magcal_MODEL_DIAG);
    EXPECT_DOUBLE_EQ(s.matrix[4], p.matrix(1, 1));
    EXPECT_DOUBLE_EQ(s.offset_S_nT[0], p.offset_nT(0));
    EXPECT_NE(s.hk_channel[0], magcal_HK_CHANNEL_NONE);
    EXPECT_EQ(s.hk_channel[1], magcal_HK_CHANNEL_NONE);
    const CalibrationParams back = d::fromIdl(s);
    EXPECT_TRUE(back.matrix.isApprox(p.matrix, 0.0));
    EXPECT_TRUE(back.offset_nT.isApprox(p.offset_nT, 0.0));
    ASSERT_EQ(back.hkCount, 1);
    EXPECT_DOUBLE_EQ(back.hk_nT_per_unit(2, 0), 610.0);

    magcal_Command c = command(77, magcal_COMMAND_COMPARE);
    c.compare_orbits = 3;
    toIdlSet(p, c.set_a);
    toIdlSet(wrongSet(), c.set_b);
    const pol::Command pc = d::fromIdl(c);
    EXPECT_EQ(pc.commandId, 77U);
    EXPECT_EQ(pc.kind, pol::CommandKind::COMPARE);
    EXPECT_EQ(pc.compareOrbits, 3U);
    EXPECT_EQ(pc.issuer, "test@host");
    EXPECT_DOUBLE_EQ(pc.setB.matrix(0, 0), wrongSet().matrix(0, 0));

    pol::CommandResult r;
    r.commandId = 77;
    r.kind = pol::CommandKind::LOAD;
    r.accepted = false;
    r.reason = pol::AckReason::OUT_OF_BOUNDS;
    r.message = std::string(300, 'x');
    magcal_CommandAck a;
    d::toIdl(r, 3, 5, a);
    EXPECT_EQ(a.reason, magcal_ACK_OUT_OF_BOUNDS);
    EXPECT_EQ(a.kind, magcal_COMMAND_LOAD);
    EXPECT_EQ(std::strlen(a.message), magcal_ACK_MESSAGE_CAPACITY - 1);  // truncated, terminated
}

TEST(PolicyRunnerIdl, ConfigKeysReachThePolicy) {
    magcal::daemon::Config cfg = magcal::daemon::defaultConfig();
    ASSERT_TRUE(d::setConfigValue(cfg, "policy.mode", "manual"));
    cfg.policy.maxCompareOrbits = 5;
    cfg.policy.rollbackWindow = 33;
    cfg.policy.hkCoeffMax_nT = 1234.0;
    cfg.sensor.dcmBodySensor = {0, 1, 0, -1, 0, 0, 0, 0, 1};
    cfg.calibration.holdoutEvery = 7;
    const pol::PolicyConfig p = d::toPolicyConfig(cfg);
    EXPECT_EQ(p.mode, pol::Mode::MANUAL);
    EXPECT_EQ(p.maxCompareOrbits, 5U);
    EXPECT_EQ(p.rollbackWindow, 33U);
    EXPECT_DOUBLE_EQ(p.bounds.hkCoeffMax_nT, 1234.0);
    EXPECT_EQ(p.holdoutEvery, 7U);
    EXPECT_DOUBLE_EQ(p.dcmBodySensor(0, 1), 1.0);
    EXPECT_DOUBLE_EQ(p.dcmBodySensor(1, 0), -1.0);
}

TEST(PolicyRunnerIdl, GateJudgesWeakDirectionsWithThePolicysConditionLimit) {
    calib::Observability o;
    o.conditionNumber = 2.0e3;
    o.sigma_nT = {0.5, 1.0, 22.0};  // direction ratios (σ/σ_min)²: 1, 4, 1936
    calib::WeakDirection w;
    w.sigma_nT = 22.0;
    w.description = "M33 (0.91) + o_z (0.40)";
    o.weak.push_back(w);
    o.weakParameters = {"M33", "o_z"};
    // calib flagged it (ratio 1936 > 1e3); the policy's limit 1e4 does not.
    const calib::Observability lax = pol::gateObservability(o, 1e4, 50.0);
    EXPECT_TRUE(lax.weakParameters.empty());
    EXPECT_DOUBLE_EQ(lax.conditionNumber, 2.0e3);
    const calib::Observability strict = pol::gateObservability(o, 1e3, 50.0);
    EXPECT_EQ(strict.weakParameters, (std::vector<std::string>{"M33", "o_z"}));
    // An absolute σ above the limit is weak whatever the ratio.
    const calib::Observability sigma = pol::gateObservability(o, 1e4, 20.0);
    EXPECT_EQ(sigma.weakParameters.size(), 2U);
    EXPECT_EQ(pol::summarise(sigma).weakCount, 2U);
}

TEST(PolicyRunner, HeldOutSamplesAreNotTrainedOnAndFrozenTrainsNothing) {
    TempDir dir;
    Harness h(dir.str(), pol::Mode::AUTO, wrongSet());
    EXPECT_EQ(h.run(100, wrongSet()), 80);  // every 5th accepted sample held out
    Harness f(dir.str() + "/f", pol::Mode::FROZEN, wrongSet());
    EXPECT_EQ(f.run(50, wrongSet()), 0);
}

TEST(PolicyRunner, ManualCandidateActivateRevertPersistAndSurviveARestart) {
    TempDir dir;
    std::uint64_t activeAfter = 0;
    {
        Harness h(dir.str(), pol::Mode::MANUAL, wrongSet());
        h.run(600, truthSet());
        ASSERT_NE(h.runner.policy().candidate(), nullptr) << "the better learned set waits";
        const magcal_Status st = h.status();
        EXPECT_TRUE(st.flags & magcal_STATUS_CANDIDATE_PENDING);
        EXPECT_EQ(st.mode, magcal_MODE_MANUAL);
        EXPECT_EQ(st.candidate_param_version, h.runner.policy().candidate()->version);
        EXPECT_EQ(st.active_param_version, 1U);  // still the factory set
        EXPECT_TRUE(h.published.empty());
        ASSERT_TRUE(h.store.candidate().has_value()) << "candidate persisted";

        const magcal_CommandAck a = h.send(command(1001, magcal_COMMAND_ACTIVATE));
        EXPECT_TRUE(a.accepted) << a.message;
        EXPECT_EQ(a.reason, magcal_ACK_OK);
        ASSERT_EQ(h.published.size(), 1U);
        EXPECT_EQ(h.origins[0], magcal_ORIGIN_LEARNED);
        EXPECT_GT(h.published[0].version, st.candidate_param_version - 1);
        EXPECT_EQ(a.param_version, h.published[0].version);
        // What SamplePipeline screens the next samples with: the policy's active set.
        EXPECT_TRUE(h.runner.policy().active().params.matrix.isApprox(truthSet().matrix, 1e-2));
        ASSERT_TRUE(h.store.active().has_value());
        EXPECT_EQ(h.store.active()->version, h.published[0].version);
        EXPECT_EQ(h.store.active()->parentVersion, st.candidate_param_version);
        // The output is calibrated with the new active set from the next sample on.
        h.run(1, truthSet());
        EXPECT_EQ(h.lastStep.paramVersion, h.published[0].version);
        const Eigen::Vector3d raw(h.lastRaw[0], h.lastRaw[1], h.lastRaw[2]);
        const Eigen::Vector3d expect = calib::apply(h.runner.policy().active().params, raw);
        EXPECT_DOUBLE_EQ(h.lastCalibrated[0], expect.x());

        magcal_Command rv = command(1002, magcal_COMMAND_REVERT);
        rv.revert_target = magcal_REVERT_PREVIOUS;
        const magcal_CommandAck b = h.send(rv);
        EXPECT_TRUE(b.accepted) << b.message;
        ASSERT_EQ(h.published.size(), 2U);
        EXPECT_GT(h.published[1].version, h.published[0].version) << "versions increase";
        EXPECT_EQ(h.published[1].parentVersion, 1U);  // the factory set again
        EXPECT_TRUE(h.published[1].params.matrix.isApprox(wrongSet().matrix, 0.0));
        activeAfter = h.published[1].version;

        magcal_Command mode = command(1003, magcal_COMMAND_SET_MODE);
        mode.mode = magcal_MODE_FROZEN;
        EXPECT_TRUE(h.send(mode).accepted);
        EXPECT_EQ(h.store.commands().size(), 3U) << "every command is in the history";
    }
    Harness again(dir.str(), pol::Mode::AUTO, wrongSet());  // configured auto: persisted wins
    EXPECT_EQ(again.runner.policy().mode(), pol::Mode::FROZEN);
    EXPECT_EQ(again.runner.policy().active().version, activeAfter);
    EXPECT_EQ(again.runner.policy().active().parentVersion, 1U);
    EXPECT_GE(again.runner.policy().history().size(), 1U);
    // A repeated command id is answered with the first outcome and executes nothing.
    magcal_Command rv = command(1002, magcal_COMMAND_REVERT);
    const magcal_CommandAck dup = again.send(rv);
    EXPECT_EQ(dup.reason, magcal_ACK_DUPLICATE);
    EXPECT_TRUE(dup.accepted);
    EXPECT_TRUE(again.published.empty());
    EXPECT_EQ(again.store.commands().size(), 3U) << "a duplicate is not recorded again";
}

TEST(PolicyRunner, OutOfBoundsUploadIsRejectedWithAReasonAndChangesNothing) {
    TempDir dir;
    Harness h(dir.str(), pol::Mode::MANUAL, wrongSet());
    CalibrationParams bad = truthSet();
    bad.matrix(1, 1) = 2.3;
    magcal_Command c = command(5, magcal_COMMAND_LOAD);
    toIdlSet(bad, c.set_a);
    const magcal_CommandAck a = h.send(c);
    EXPECT_FALSE(a.accepted);
    EXPECT_EQ(a.reason, magcal_ACK_OUT_OF_BOUNDS);
    EXPECT_NE(std::string(a.message).find("M22"), std::string::npos) << a.message;
    EXPECT_EQ(h.runner.policy().active().version, 1U);
    EXPECT_EQ(h.runner.policy().candidate(), nullptr);
    EXPECT_TRUE(h.published.empty());
    ASSERT_EQ(h.store.commands().size(), 1U) << "rejected commands are recorded too";
    EXPECT_FALSE(h.store.commands()[0].accepted);

    magcal_Command other = command(6, magcal_COMMAND_SAVE);
    other.sensor_id = 9;
    EXPECT_EQ(h.send(other).reason, magcal_ACK_UNKNOWN_SENSOR);
    EXPECT_EQ(h.send(command(0, magcal_COMMAND_SAVE)).reason, magcal_ACK_BAD_ARGUMENT);
}

TEST(PolicyRunner, ResetRestartsTheEstimatorsKeepingTheActiveSet) {
    TempDir dir;
    Harness h(dir.str(), pol::Mode::MANUAL, wrongSet());
    const magcal_CommandAck a = h.send(command(8, magcal_COMMAND_RESET));
    EXPECT_TRUE(a.accepted);
    EXPECT_EQ(h.resets, 1);
    EXPECT_EQ(h.runner.policy().active().version, 1U);
}

TEST(PolicyRunner, CompareRunsBothSetsFlagsPhaseBAndPublishesTheResult) {
    TempDir dir;
    Harness h(dir.str(), pol::Mode::MANUAL, wrongSet());
    magcal_Command c = command(9, magcal_COMMAND_COMPARE);
    c.compare_orbits = 1;
    toIdlSet(wrongSet(), c.set_a);
    toIdlSet(truthSet(), c.set_b);
    ASSERT_TRUE(h.send(c).accepted);
    bool sawB = false;
    magcal_Status st{};
    for (int i = 0; i < 700 && h.compares.empty(); ++i) {
        h.run(1, wrongSet());
        if (h.lastStep.compareB) {
            sawB = true;
            st = h.status();
        }
    }
    EXPECT_TRUE(sawB);
    EXPECT_EQ(st.compare_state, magcal_COMPARE_RUNNING_B);
    EXPECT_EQ(st.compare_orbits_total, 2U);
    ASSERT_EQ(h.compares.size(), 1U);
    const magcal_CompareResult& r = h.compares[0];
    EXPECT_TRUE(r.completed) << r.message;
    EXPECT_EQ(r.command_id, 9U);
    EXPECT_EQ(r.a.orbits, 1U);
    EXPECT_EQ(r.b.orbits, 1U);
    EXPECT_GT(r.a.magnitude_error.n, 100U);
    EXPECT_LT(r.b.magnitude_error.mean_abs_nT, 0.1 * r.a.magnitude_error.mean_abs_nT);
    EXPECT_GT(r.angle_samples, 200U);
    EXPECT_GT(r.angle_change_max_deg, r.angle_change_mean_deg);
    EXPECT_NE(std::string(r.message).find("winner B"), std::string::npos) << r.message;
    EXPECT_EQ(h.runner.policy().active().version, 1U) << "the active set is unchanged";
}

}  // namespace
