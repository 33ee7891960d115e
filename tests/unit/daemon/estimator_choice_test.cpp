// SPDX-License-Identifier: Apache-2.0
// Every value the schema allows for calibration.estimators runs the estimator it names: the
// configuration walks from the schema's choices through resolveChoices and loopConfig into a
// SampleLoop on simulated tumbling-leo samples, and the named estimator is the one that
// learned (not plain SGD under another name). Also: [] and an unknown name are configuration
// errors naming the value, and the shadow EKF re-learns after relearnAfterChange(), allocating
// nothing on the sample path.
#include <cmath>
#include <memory>
#include <optional>
#include <string>

#include <gtest/gtest.h>

#include "app/config.hpp"
#include "app/log.hpp"
#include "app/orbit_buffer.hpp"
#include "app/policy_runner.hpp"
#include "app/sample_loop.hpp"
#include "app/setup.hpp"
#include "app/sim_source.hpp"
#include "calib/params.hpp"
#include "counting_allocator.hpp"
#include "field/model_catalogue.hpp"

namespace {

using namespace magcal;
using namespace magcal::daemon;

struct Rig {
    std::unique_ptr<SimSource> source;
    std::optional<field::ModelSet> models;
    OrbitBuffer orbit{64, 10.0, 120.0};
    std::optional<SampleLoop> loop;
    SampleInput in;
    sim::SimSample truth;
    calib::CalibrationParams truthSet;

    explicit Rig(const SampleLoopConfig& lc) {
        const auto dirs = field::modelSearchPath({}, "");
        SimSourceOptions so;
        so.scenario = "tumbling-leo";
        so.orbits = 1.0;
        so.modelDirs = dirs;
        auto s = SimSource::create(so);
        EXPECT_TRUE(s) << s.error().message;
        source = std::move(*s);
        truthSet.matrix = source->simulator().truth().matrix;
        truthSet.offset_nT = source->simulator().truth().offset_nT;
        auto m = field::ModelSet::load("auto", dirs);
        EXPECT_TRUE(m) << m.error().message;
        models.emplace(std::move(*m));
        loop.emplace(*models, geo::FrameTransformer{}, orbit, lc, calib::CalibrationParams{});
    }
    void run(int n) {
        for (int i = 0; i < n; ++i) {
            if (source->next(in, truth) != SimSource::Next::SAMPLE) {
                ADD_FAILURE() << "scenario ended at " << i;
                return;
            }
            OrbitState s;
            s.t_unix_s = truth.t_unix_s;
            s.frame = OrbitFrame::GCRS;
            for (std::size_t k = 0; k < 3; ++k) {
                s.pos_m[k] = truth.orbit.pos_gcrs_m[static_cast<int>(k)];
                s.vel_m_s[k] = truth.orbit.vel_gcrs_m_s[static_cast<int>(k)];
            }
            (void)orbit.push(s);
            (void)loop->process(in, calib::CalibrationParams{});
        }
    }
};

double offsetError_nT(const calib::CalibrationParams& a, const calib::CalibrationParams& b) {
    return (a.offset_nT - b.offset_nT).cwiseAbs().maxCoeff();
}

Config withEstimators(std::vector<std::string> names) {
    Config cfg = defaultConfig();
    cfg.calibration.estimators = std::move(names);
    resolveChoices(cfg);
    return cfg;
}

TEST(EstimatorChoice, EverySchemaValueRunsTheEstimatorItNames) {
    const ParamSpec* spec = findParam("calibration.estimators");
    ASSERT_NE(spec, nullptr);
    ASSERT_FALSE(spec->choices.empty());
    Logger log(LogLevel::WARNING);
    for (const std::string_view choice : spec->choices) {
        const std::string name(choice);
        SCOPED_TRACE("estimators = [\"" + name + "\"]");
        const Config cfg = withEstimators({name});
        ASSERT_TRUE(validateConfig(cfg).has_value()) << validateConfig(cfg).error().message;
        const SampleLoopConfig lc = loopConfig(cfg, log);
        Rig rig(lc);
        rig.run(1500);  // 3000 s of tumbling-leo: every estimator has learned from > 1000
        const EstimatorRuns& runs = cfg.calibration.runs;
        if (name == "sgd") {
            EXPECT_TRUE(runs.sgd);
            EXPECT_FALSE(lc.sgd.preconditioned);
            EXPECT_FALSE(runs.rlsFirst || runs.ekfFirst);  // the SGD set feeds the policy
            EXPECT_GT(rig.loop->sgd().steps(), 0U);
            EXPECT_FALSE(rig.loop->shadowRls().enabled() || rig.loop->shadowEkf().enabled());
        } else if (name == "sgd-pre") {
            EXPECT_TRUE(runs.sgdPre);
            EXPECT_TRUE(lc.sgd.preconditioned);
            EXPECT_TRUE(rig.loop->config().sgd.preconditioned);
            EXPECT_FALSE(runs.rlsFirst || runs.ekfFirst);
            EXPECT_GT(rig.loop->sgd().steps(), 0U);
        } else if (name == "rls") {
            EXPECT_TRUE(runs.rlsFirst);
            ASSERT_TRUE(rig.loop->shadowRls().enabled());
            EXPECT_GT(rig.loop->shadowRls().samples(), 1000U);
            EXPECT_FALSE(rig.loop->shadowEkf().enabled());
            calib::CalibrationParams rls;
            ASSERT_TRUE(rig.loop->shadowRls().estimate(rls));
            // The RLS is a batch-equivalent estimator: at the truth within tens of nT.
            EXPECT_LT(offsetError_nT(rls, rig.truthSet), 100.0);
        } else if (name == "ekf") {
            EXPECT_TRUE(runs.ekfFirst);
            ASSERT_TRUE(rig.loop->shadowEkf().enabled());
            EXPECT_FALSE(rig.loop->shadowRls().enabled());
            EXPECT_GT(rig.loop->shadowEkf().samples(), 1000U);
            // The EKF's own set, not the SGD's: near the truth, and not the SGD set.
            EXPECT_LT(offsetError_nT(rig.loop->shadowEkf().params(), rig.truthSet), 100.0);
            EXPECT_GT(offsetError_nT(rig.loop->shadowEkf().params(), rig.loop->learned()), 1e-6);
        } else {
            ADD_FAILURE() << "the schema allows '" << name
                          << "', which this test (and the daemon) does not know";
        }
    }
}

TEST(EstimatorChoice, ChangeDetectionKeysReachThePolicyRunner) {
    Config cfg = withEstimators({"ekf"});
    EXPECT_DOUBLE_EQ(cfg.policy.changeFalseAlarmInterval_orbits, 100.0);
    ASSERT_TRUE(
        setConfigValue(cfg, "policy.change_false_alarm_interval_orbits", "250").has_value());
    ASSERT_TRUE(setConfigValue(cfg, "policy.change_settle_s", "600").has_value());
    ASSERT_TRUE(setConfigValue(cfg, "policy.change_arm_samples", "3000").has_value());
    const PolicyRunner::Options o = PolicyRunner::optionsFrom(cfg);
    EXPECT_DOUBLE_EQ(o.changeFalseAlarmInterval_orbits, 250.0);
    EXPECT_EQ(o.changeArmSamples, 3000U);
    EXPECT_DOUBLE_EQ(o.policy.changeSettle_s, 600.0);
    auto bad = setConfigValue(cfg, "policy.change_false_alarm_interval_orbits", "-1");
    ASSERT_FALSE(bad.has_value());
    EXPECT_NE(bad.error().message.find("policy.change_false_alarm_interval_orbits"),
              std::string::npos)
        << bad.error().message;
}

TEST(EstimatorChoice, EmptyAndUnknownListsAreErrorsNamingTheValue) {
    Config cfg = withEstimators({});
    auto r = validateConfig(cfg);
    ASSERT_FALSE(r.has_value());
    EXPECT_NE(r.error().message.find("calibration.estimators = []"), std::string::npos)
        << r.error().message;
    auto p = parseConfig("[calibration]\nestimators = []\n", "e.toml");
    ASSERT_FALSE(p.has_value());
    EXPECT_NE(p.error().message.find("calibration.estimators = []"), std::string::npos)
        << p.error().message;
    p = parseConfig("[calibration]\nestimators = [\"ekf\", \"kalman\"]\n", "e.toml");
    ASSERT_FALSE(p.has_value());
    EXPECT_NE(p.error().message.find("\"kalman\""), std::string::npos) << p.error().message;
}

TEST(EstimatorChoice, EkfReLearnsAfterAChangeAndTheSgdIsLeftAsItIs) {
    const Config cfg = withEstimators({"ekf", "rls"});
    Logger log(LogLevel::WARNING);
    Rig rig(loopConfig(cfg, log));
    rig.run(1500);
    const double beforeTrace = rig.loop->shadowEkf().filter().covariance().trace();
    const std::uint64_t rlsBefore = rig.loop->shadowRls().samples();
    ASSERT_GT(rlsBefore, 0U);
    const calib::CalibrationParams sgdBefore = rig.loop->learned();
    rig.loop->relearnAfterChange();
    // Offsets re-get their prior variance (3000 nT)²: the trace grows by at least 3 × 9e6.
    EXPECT_GT(rig.loop->shadowEkf().filter().covariance().trace(), beforeTrace + 2.7e7);
    EXPECT_EQ(rig.loop->shadowRls().samples(), 0U);                  // restarted statistics
    EXPECT_EQ(offsetError_nT(rig.loop->learned(), sgdBefore), 0.0);  // SGD is left as it is
    EXPECT_GT(rig.loop->sgd().samples(), 0U);
    rig.run(500);
    EXPECT_LT(offsetError_nT(rig.loop->shadowEkf().params(), rig.truthSet), 100.0);
}

TEST(EstimatorChoice, EkfAndTheReLearningAllocateNothingOnTheSamplePath) {
    const Config cfg = withEstimators({"ekf", "rls"});
    Logger log(LogLevel::WARNING);
    Rig rig(loopConfig(cfg, log));
    rig.run(60);  // warm-up: first frame refresh, first SGD steps
    const std::uint64_t before = rig.loop->shadowEkf().samples();
    std::size_t allocations = 0;
    {
        magcal::test::AllocationScope scope;
        rig.run(300);
        rig.loop->relearnAfterChange();
        rig.run(100);
        allocations = scope.allocations();
    }
    EXPECT_EQ(allocations, 0U) << "sample loop with SGD, shadow RLS and EKF, and a re-learning";
    EXPECT_GT(rig.loop->shadowEkf().samples(), before + 350);
}

}  // namespace
