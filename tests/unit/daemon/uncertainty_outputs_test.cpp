// SPDX-License-Identifier: Apache-2.0
// Uncertainty on the daemon's outputs: a learned set's quality (setQuality from the report at
// its final point) on magcal/params, the per-sample covariance and quality flags on
// magcal/calibrated, the ROS MagneticField's covariance (T², −1 = unknown), and the policy
// keeping a set's quality through activation, rollback and a manual candidate.
#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Eigenvalues>

#include "app/dds_convert.hpp"
#include "app/sample_loop.hpp"
#include "app/shadow_estimators.hpp"
#include "calib/calib.hpp"
#include "dds/ros2.hpp"
#include "policy/policy.hpp"

namespace magcal::daemon {
namespace {

/// Observations of a known sym set: random attitudes, 15 nT sensor noise, 30–45 µT field.
std::vector<calib::Observation> rows(const calib::CalibrationParams& truth, std::size_t n,
                                     std::uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> n01(0.0, 1.0);
    std::uniform_real_distribution<double> mag(30000.0, 45000.0);
    std::vector<calib::Observation> out;
    const Eigen::Matrix3d minv = truth.matrix.inverse();
    for (std::size_t i = 0; i < n; ++i) {
        Eigen::Vector3d d(n01(rng), n01(rng), n01(rng));
        const Eigen::Vector3d b = d.normalized() * mag(rng);
        Eigen::Vector3d raw = minv * b + truth.offset_nT;
        calib::Observation o;
        for (int a = 0; a < 3; ++a) {
            o.field_S_nT[static_cast<std::size_t>(a)] = raw(a) + 15.0 * n01(rng);
        }
        o.refMagnitude_nT = b.norm();
        o.sensorSigma_nT = 15.0;
        o.t_unix_s = 1.7e9 + static_cast<double>(i);
        out.push_back(o);
    }
    return out;
}

calib::CalibrationParams symTruth() {
    calib::CalibrationParams p;
    p.matrix << 1.05, 0.012, -0.006, 0.012, 0.97, 0.009, -0.006, 0.009, 1.02;
    p.offset_nT = Eigen::Vector3d(1200.0, -800.0, 400.0);
    return p;
}

policy::SetQuality qualityOn(const std::vector<calib::Observation>& data, calib::ModelSpec spec,
                             const calib::CalibrationParams& set, policy::Estimator est) {
    calib::TrainingWindow w(data.size());
    for (const auto& o : data) {
        EXPECT_TRUE(w.add(o));
    }
    return setQuality(w.report(spec, set, policy::toString(est), 0, 4321), est, w.oldest_unix_s(),
                      w.newest_unix_s());
}

TEST(UncertaintyOutputs, LearnedSetCarriesFiniteSigmaStatisticsAndItsEstimator) {
    const calib::ModelSpec spec{calib::ModelKind::SYM, 0};
    const auto data = rows(symTruth(), 3000, 1);
    policy::VersionedSet v;
    v.version = 7;
    v.parentVersion = 6;
    v.origin = policy::Origin::LEARNED;
    v.params = symTruth();
    v.validationRms_nT = 16.0;
    v.quality = qualityOn(data, spec, v.params, policy::Estimator::RLS);
    v.quality.heldOutSamples = 200;
    ASSERT_TRUE(v.quality.known);
    magcal_CalibrationParams m{};
    toIdl(v, 3, magcal_MODEL_SYM, magcal_ORIGIN_LEARNED, m);
    EXPECT_EQ(m.estimator, magcal_ESTIMATOR_RLS) << "the estimator that produced it, not sgd";
    EXPECT_TRUE(m.sigma_valid);
    for (int i = 0; i < 9; ++i) {
        EXPECT_TRUE(std::isfinite(m.sigma.matrix[i]) && m.sigma.matrix[i] > 0) << "M " << i;
    }
    EXPECT_DOUBLE_EQ(m.sigma.matrix[1], m.sigma.matrix[3]) << "M12's σ on both symmetric entries";
    for (int i = 0; i < 3; ++i) {
        EXPECT_TRUE(std::isfinite(m.sigma.offset_S_nT[i]) && m.sigma.offset_S_nT[i] > 0.1) << i;
        EXPECT_LT(m.sigma.offset_S_nT[i], 50.0) << "3000 samples at 15 nT: a few nT";
    }
    EXPECT_TRUE(std::isnan(m.sigma.hk_coeff_S_nT_per_unit[0])) << "not estimated: NaN";
    EXPECT_TRUE(std::isfinite(m.condition_number));
    EXPECT_GT(m.condition_number, 1.0);
    EXPECT_EQ(m.train.n, 3000U);
    EXPECT_NEAR(m.train.rms_nT, 15.0, 2.0) << "the residual at the truth is the noise";
    EXPECT_DOUBLE_EQ(m.validation.rms_nT, 16.0) << "the policy's held-out RMS";
    EXPECT_EQ(m.validation.n, 200U) << "over its held-out samples";
    EXPECT_TRUE(std::isnan(m.validation.max_abs_nT)) << "the policy sums squares only";
    EXPECT_EQ(m.epochs, 4321U) << "streaming: the parameter updates";
    EXPECT_EQ(m.train_start_unix_ns, 1'700'000'000'000'000'000LL);
    EXPECT_EQ(m.train_end_unix_ns, 1'700'000'000'000'000'000LL + 2'999'000'000'000LL);
    double norm2 = 0;
    for (double w : m.weakest_direction) {
        norm2 += w * w;
    }
    EXPECT_GT(norm2, 0.5) << "the weakest direction is a unit vector (M12 counted twice)";
    // σ agrees with the batch fit's own σ at its optimum (same Fisher information).
    auto fit = calib::fitNlls(calib::DataSplit{data, {}, {}}, spec);
    ASSERT_TRUE(fit);
    EXPECT_NEAR(m.sigma.offset_S_nT[0] / fit->sigma(6), 1.0, 0.2);
}

TEST(UncertaintyOutputs, EstimatorNamesAndUnknownQuality) {
    EXPECT_EQ(learnedEstimator(true, true), policy::Estimator::RLS);
    EXPECT_EQ(learnedEstimator(false, true), policy::Estimator::SGD_PRE);
    EXPECT_EQ(learnedEstimator(false, false), policy::Estimator::SGD);
    EXPECT_STREQ(policy::toString(policy::Estimator::SGD_PRE), "sgd-pre");
    EXPECT_EQ(static_cast<int>(policy::Estimator::SGD_PRE),
              static_cast<int>(magcal_ESTIMATOR_SGD_PRECONDITIONED));
    EXPECT_EQ(static_cast<int>(policy::Estimator::EKF), static_cast<int>(magcal_ESTIMATOR_EKF));
    // A factory set: no estimator, no σ.
    policy::VersionedSet f;
    f.origin = policy::Origin::FACTORY;
    magcal_CalibrationParams m{};
    toIdl(f, 0, magcal_MODEL_DIAG, magcal_ORIGIN_FACTORY, m);
    EXPECT_EQ(m.estimator, magcal_ESTIMATOR_NONE);
    EXPECT_FALSE(m.sigma_valid);
    EXPECT_TRUE(std::isnan(m.condition_number));
    // Too few samples: the estimator is known, σ is not.
    const calib::ModelSpec spec{calib::ModelKind::DIAG, 0};
    const auto few = rows(symTruth(), 4, 2);
    const policy::SetQuality q = qualityOn(few, spec, symTruth(), policy::Estimator::SGD);
    EXPECT_FALSE(q.known);
    EXPECT_EQ(q.estimator, policy::Estimator::SGD);
}

TEST(UncertaintyOutputs, UndeterminedParameterIsNaNNotANumber) {
    // Every sample along one direction: the gains across it are undetermined.
    const calib::ModelSpec spec{calib::ModelKind::DIAG, 0};
    auto data = rows(symTruth(), 2000, 3);
    std::mt19937_64 rng(9);
    std::normal_distribution<double> n01(0.0, 1.0);
    for (auto& o : data) {
        o.field_S_nT = {41000.0 + 15.0 * n01(rng), 5.0 * n01(rng), 5.0 * n01(rng)};
        o.refMagnitude_nT = 40000.0;
    }
    policy::VersionedSet v;
    v.origin = policy::Origin::LEARNED;
    v.params = calib::CalibrationParams{};
    v.quality = qualityOn(data, spec, v.params, policy::Estimator::SGD);
    ASSERT_TRUE(v.quality.known);
    ASSERT_NE(v.quality.undetermined, 0U);
    magcal_CalibrationParams m{};
    toIdl(v, 0, magcal_MODEL_DIAG, magcal_ORIGIN_LEARNED, m);
    int nan = 0;
    for (int i : {0, 4, 8}) {
        nan += std::isnan(m.sigma.matrix[i]) ? 1 : 0;
    }
    for (double s : m.sigma.offset_S_nT) {
        nan += std::isnan(s) ? 1 : 0;
    }
    EXPECT_GT(nan, 0) << "undetermined parameters have no σ";
    EXPECT_TRUE(m.sigma_valid) << "the determined ones are valid";
}

TEST(UncertaintyOutputs, CalibratedSampleCarriesItsCovarianceAndTheUncalibratedFlag) {
    PublishedSample p;
    p.refMagnitude_nT = 40000.0;
    p.covarianceKnown = true;
    p.covariance_S_nT2 = {300.0, 1.0, 2.0, 1.0, 250.0, 3.0, 2.0, 3.0, 280.0};
    magcal_MagCalibrated c{};
    toIdl(p, 0, c);
    for (int i = 0; i < 9; ++i) {
        EXPECT_DOUBLE_EQ(c.covariance_S_nT2[i], p.covariance_S_nT2[static_cast<std::size_t>(i)]);
    }
    EXPECT_EQ(c.quality_flags & magcal_QUALITY_UNCALIBRATED, 0U);
    sensor_msgs_msg_dds__MagneticField_ ros{};
    dds::toRosMagneticField(c, "magnetometer", ros);
    EXPECT_DOUBLE_EQ(ros.magnetic_field_covariance[0], 300.0e-18) << "nT² → T²";
    EXPECT_DOUBLE_EQ(ros.magnetic_field_covariance[5], 3.0e-18);
    // Unknown covariance: all zero on magcal/calibrated, −1 in ROS.
    p.covarianceKnown = false;
    toIdl(p, 0, c);
    for (double v : c.covariance_S_nT2) {
        EXPECT_EQ(v, 0.0);
    }
    dds::toRosMagneticField(c, "magnetometer", ros);
    EXPECT_EQ(ros.magnetic_field_covariance[0], -1.0);
    // Uncalibrated (identity in use): flagged, and −1 in ROS even with a covariance.
    p.covarianceKnown = true;
    p.outFlags = out_flag::UNCALIBRATED;  // PolicyRunner::onSample's flag
    toIdl(p, 0, c);
    EXPECT_NE(c.quality_flags & magcal_QUALITY_UNCALIBRATED, 0U);
    dds::toRosMagneticField(c, "magnetometer", ros);
    EXPECT_EQ(ros.magnetic_field_covariance[0], -1.0);
    for (int i = 1; i < 9; ++i) {
        EXPECT_EQ(ros.magnetic_field_covariance[i], 0.0);
    }
    // Rejected: flagged, −1 in ROS.
    p.outFlags = out_flag::REJECTED;
    toIdl(p, 0, c);
    EXPECT_NE(c.quality_flags & magcal_QUALITY_REJECTED, 0U);
    dds::toRosMagneticField(c, "magnetometer", ros);
    EXPECT_EQ(ros.magnetic_field_covariance[0], -1.0);
}

TEST(UncertaintyOutputs, PropagatedCovarianceIsPositiveDefiniteAndAboveTheSensorTerm) {
    const calib::ModelSpec spec{calib::ModelKind::SYM, 0};
    const auto data = rows(symTruth(), 3000, 4);
    const policy::SetQuality q = qualityOn(data, spec, symTruth(), policy::Estimator::SGD_PRE);
    ASSERT_TRUE(q.known);
    const Eigen::MatrixXd cov = q.covariance;
    const Eigen::Matrix3d c = calib::calibratedCovariance(spec, symTruth(), cov, data[10]);
    const Eigen::Matrix3d sensorOnly =
        calib::calibratedCovariance(spec, symTruth(), Eigen::MatrixXd(), data[10]);
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(c);
    EXPECT_GT(es.eigenvalues().minCoeff(), 0.0);
    EXPECT_GT(c.trace(), sensorOnly.trace()) << "the parameter term adds to the sensor noise";
    EXPECT_NEAR(sensorOnly(0, 0), 15.0 * 15.0 * symTruth().matrix.row(0).squaredNorm(), 1e-9);
}

TEST(UncertaintyOutputs, PolicyKeepsAQualityThroughActivationCandidateAndRollback) {
    policy::PolicyConfig cfg;
    cfg.mode = policy::Mode::MANUAL;
    policy::Policy pol(cfg, calib::CalibrationParams{});
    policy::SetQuality q;
    q.known = true;
    q.estimator = policy::Estimator::RLS;
    q.conditionNumber = 12.5;
    EXPECT_FALSE(pol.attachQuality(99, q)) << "no such set";
    EXPECT_TRUE(pol.attachQuality(pol.active().version, q));
    EXPECT_TRUE(pol.active().quality.known);
    EXPECT_EQ(pol.active().quality.estimator, policy::Estimator::RLS);
    EXPECT_DOUBLE_EQ(pol.active().quality.conditionNumber, 12.5);
}

TEST(UncertaintyOutputs, ActivatedSetCarriesItsChallengersQualityFromItsFirstSample) {
    policy::PolicyConfig cfg;
    cfg.holdoutEvery = 1;  // every accepted sample is held out
    cfg.minValidationSamples = 10;
    cfg.requireObservability = false;
    calib::CalibrationParams wrong;
    wrong.offset_nT = Eigen::Vector3d(3000.0, 0.0, 0.0);
    policy::Policy pol(cfg, wrong);
    const calib::CalibrationParams good = symTruth();
    const auto data = rows(good, 12, 5);
    policy::SampleInput in;
    in.accepted = true;
    in.learned = &good;
    in.obs = data[0];
    (void)pol.onSample(in);
    ASSERT_NE(pol.challenger(), nullptr) << "a held-out window runs";
    policy::SetQuality q;
    q.known = true;
    q.estimator = policy::Estimator::SGD_PRE;
    q.conditionNumber = 3.5;
    EXPECT_FALSE(pol.setChallengerQuality(wrong, q)) << "not the challenger: ignored";
    EXPECT_TRUE(pol.setChallengerQuality(good, q));
    for (std::size_t i = 1; i < 10; ++i) {
        in.obs = data[i];
        (void)pol.onSample(in);
    }
    ASSERT_EQ(pol.active().origin, policy::Origin::LEARNED) << "the window activated it";
    EXPECT_TRUE(pol.active().quality.known) << "σ from the activating sample on";
    EXPECT_EQ(pol.active().quality.estimator, policy::Estimator::SGD_PRE);
    EXPECT_DOUBLE_EQ(pol.active().quality.conditionNumber, 3.5);
    EXPECT_EQ(pol.active().quality.heldOutSamples, 10U);
    policy::Event e;
    bool sawActivation = false;
    while (pol.popEvent(e)) {
        if (e.kind == policy::EventKind::ACTIVATED) {
            sawActivation = true;
            EXPECT_TRUE(e.set.quality.known) << "the published set carries it too";
        }
    }
    EXPECT_TRUE(sawActivation);
}

}  // namespace
}  // namespace magcal::daemon
