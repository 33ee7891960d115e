// SPDX-License-Identifier: Apache-2.0
#include "app/sample_pipeline.hpp"

#include <algorithm>

#include "calib/covariance_model.hpp"

namespace magcal::daemon {

namespace {

double norm3(const std::array<double, 3>& v) noexcept {
    return std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
}

}  // namespace

SamplePipeline::SamplePipeline(const PipelineParts& parts) noexcept
    : m_p(parts),
      m_rlsFeedsPolicy(parts.cfg.calibration.runs.rlsFirst),
      m_ekfFeedsPolicy(parts.cfg.calibration.runs.ekfFirst),
      m_rlsForPolicy(parts.policy.policy().active().params),
      m_spec(parts.policy.options().spec),
      m_cov(Eigen::MatrixXd::Zero(calib::paramCount(m_spec), calib::paramCount(m_spec))) {}

void SamplePipeline::refreshActive(const policy::VersionedSet& active) noexcept {
    m_covSeen = true;
    m_covVersion = active.version;
    const policy::SetQuality& q = active.quality;
    const Eigen::Index p = m_cov.rows();
    m_covKnown = q.known && q.covariance.rows() == p && q.covariance.cols() == p;
    if (m_covKnown) {
        m_cov = q.covariance;                          // same size: no reallocation
        m_covModel.set(m_spec, active.params, m_cov);  // the per-sample work, done once
    }
}

const PipelineStep& SamplePipeline::process(SampleInput& in, double mono_s) noexcept {
    // The inputs published up to now, for this sample: the one place they are taken.
    m_p.dds.takeInputs(m_p.orbit, m_p.hk, m_p.policy);
    HousekeepingSample hs;
    in.payloadCurrent_A =
        m_p.hk.get(in.t_unix_s, hs) == LatestStatus::FRESH ? hs.payloadCurrent_A : 0.0;
    {  // +hk regressors (fixed-size; not fresh → calibrated, not learned)
        const HkRegressors reg = m_p.hk.regressors(in.t_unix_s, m_p.loop.config().hkChannels);
        std::copy(reg.value.begin(), reg.value.begin() + reg.count, in.hk.begin());
        in.hkCount = reg.count;
        in.hkFresh = reg.fresh;
    }
    in.learn = m_p.policy.learnNext();
    SampleOutput& out = m_step.out;
    // Screen with the policy's active set; the estimator updates (SGD step, shadow RLS) wait
    // until the sample is published (SampleLoop::learn below). The policy does not see the
    // difference: it reads the learned set only on a held-out sample, on which nothing is
    // learned.
    out = m_p.loop.evaluate(in, m_p.policy.policy().active().params);
    if (m_rlsFeedsPolicy && !in.learn) {
        (void)m_p.loop.shadowRls().estimate(m_rlsForPolicy);  // unchanged while too few
    }
    const PolicyRunner::Step pstep =
        m_p.policy.onSample(in, out,
                            m_rlsFeedsPolicy   ? m_rlsForPolicy
                            : m_ekfFeedsPolicy ? m_p.loop.shadowEkf().params()
                                               : m_p.loop.learned());
    if (pstep.relearn) {
        m_p.loop.relearnAfterChange();  // a detected change (auto mode): noexcept, no allocation
    }
    m_lastOrbit = out.orbit;
    m_p.policy.noteLearnedSteps(m_rlsFeedsPolicy ? m_p.loop.shadowRls().samples()
                                                 : m_p.loop.sgd().steps());
    const policy::VersionedSet& active = m_p.policy.policy().active();
    if (!m_covSeen || active.version != m_covVersion || active.quality.known != m_covKnown) {
        refreshActive(active);
    }
    const policy::CompareState cs = m_p.policy.policy().compareResult().state;
    const bool activeInUse =
        cs != policy::CompareState::RUNNING_A && cs != policy::CompareState::RUNNING_B;
    const double residual = norm3(out.calibrated_S_nT) - out.refMagnitude_nT;
    m_step.residual_nT = residual;

    PublishedSample& p = m_published;
    p.seq = ++m_step.seq;
    p.t_unix_s = in.t_unix_s;
    p.calibrated_S_nT = out.calibrated_S_nT;
    p.raw_S_nT = in.field_S_nT;
    p.refMagnitude_nT = out.refMagnitude_nT;
    p.refSigma_nT = out.refSigma_nT;
    p.residual_nT = residual;
    p.paramVersion = pstep.paramVersion;
    p.compareB = pstep.compareB;
    p.outFlags = out.flags;
    p.saturated = in.saturated;
    p.reason = out.reason;
    // The covariance of the set in use; a set under test in a comparison has none.
    // (QUALITY_UNCALIBRATED comes with out.flags: PolicyRunner::onSample owns it.)
    p.covarianceKnown = activeInUse && m_covKnown;
    if (p.covarianceKnown) {
        calib::Observation o;
        o.field_S_nT = in.field_S_nT;
        o.sensorSigma_nT = m_p.policy.options().sensorSigma_nT;
        o.hk = in.hk;
        o.hkCount = in.hkCount;
        const Eigen::Matrix3d c = m_covModel.at(o);
        Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(p.covariance_S_nT2.data()) = c;
    } else {
        p.covariance_S_nT2.fill(0.0);
    }
    // magcal/calibrated first: the DRDY → calibrated latency is the target; raw follows.
    m_p.dds.publishCalibrated(p);
    if (m_p.cfg.dds.publishRaw) {
        m_p.dds.publishRaw(p);
    }
    if (m_p.cfg.dds.ros2Rate_hz > 0 && mono_s >= m_nextRos_s) {
        m_nextRos_s = mono_s + 1.0 / m_p.cfg.dds.ros2Rate_hz;
        m_p.dds.publishRos();
    }
    // Bookkeeping after the outputs: the estimator updates of this sample, then the watchdog
    // and the residual tallies (learned_S_nT was computed with the set before the update).
    m_p.loop.learn(out);
    if (m_p.watchdog.onSample(mono_s)) {
        (void)m_p.notifier.watchdog();  // best effort: a missed ping is caught by the next
    }
    if (out.reason == calib::RejectReason::ACCEPTED) {
        m_recent.add(residual);
        m_recentLearned.add(norm3(out.learned_S_nT) - out.refMagnitude_nT);
    }
    return m_step;
}

}  // namespace magcal::daemon
