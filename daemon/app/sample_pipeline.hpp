// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file sample_pipeline.hpp
/// @brief The daemon-side work of one sample, the same for every sample source: take the ADCS
/// inputs (DdsAdapter::takeInputs: adcs/orbit → OrbitBuffer, adcs/housekeeping →
/// HousekeepingHolder, adcs/sun_vector → policy) → `SampleLoop::evaluate` with the policy's
/// active set → `PolicyRunner::onSample` (calibrates with the set in use) → publish
/// `magcal/calibrated` (first: it is what the latency target is about), then `magcal/raw`,
/// `rt/magcal/magnetic_field` at its rate → the estimator updates (SGD, shadow RLS: after the
/// outputs) → `WATCHDOG=1` after a sample → residual statistics. Real-time: noexcept, no
/// allocation (the DDS writes use preallocated samples).

#include <cmath>
#include <cstdint>

#include <Eigen/Core>

#include "app/config.hpp"
#include "app/dds_adapter.hpp"
#include "app/health.hpp"
#include "app/orbit_buffer.hpp"
#include "app/policy_runner.hpp"
#include "app/records.hpp"
#include "app/sample_loop.hpp"
#include "calib/covariance_model.hpp"

namespace magcal::daemon {

/// Residual statistics of |B_C| − |B_ref| (Table 2 columns; the status residual).
struct ResidualTally {
    double n{0}, sumAbs{0}, sumSq{0}, maxAbs{0};
    void add(double r) noexcept {
        n += 1;
        sumAbs += std::abs(r);
        sumSq += r * r;
        maxAbs = std::max(maxAbs, std::abs(r));
    }
    double mean() const noexcept { return n > 0 ? sumAbs / n : 0.0; }
    double rms() const noexcept { return n > 0 ? std::sqrt(sumSq / n) : 0.0; }
};

/// What the pipeline needs; every reference must outlive it (the composition root owns them).
struct PipelineParts {
    const Config& cfg;  ///< read per sample: dds.publish_raw, dds.ros2_rate_hz (reloadable)
    DdsAdapter& dds;
    OrbitBuffer& orbit;
    HousekeepingHolder& hk;
    SampleLoop& loop;
    PolicyRunner& policy;
    Notifier& notifier;
    WatchdogPolicy& watchdog;
};

/// One sample's result, for the caller's own bookkeeping (summary, progress line).
struct PipelineStep {
    SampleOutput out{};
    double residual_nT{0.0};  ///< |B_C| − |B_ref| with the set in use
    std::uint64_t seq{0};     ///< the published sequence number
};

class SamplePipeline {
public:
    explicit SamplePipeline(const PipelineParts& parts) noexcept;

    /// The whole daemon side of one sample (see the file comment). `in.learn`,
    /// `in.payloadCurrent_A` and the hk regressors are set here. `mono_s` [s, CLOCK_MONOTONIC]
    /// is "now" for the ROS 2 rate and the watchdog. noexcept, no allocation.
    const PipelineStep& process(SampleInput& in, double mono_s) noexcept;

    /// Residuals of accepted samples since the last resetRecent() (status, progress line).
    const ResidualTally& recent() const noexcept { return m_recent; }
    const ResidualTally& recentLearned() const noexcept { return m_recentLearned; }
    void resetRecent() noexcept {
        m_recent = {};
        m_recentLearned = {};
    }
    OrbitStatus lastOrbitStatus() const noexcept { return m_lastOrbit; }
    std::uint64_t seq() const noexcept { return m_step.seq; }
    /// The policy runner (the summary reads its event log and judges sets on its window).
    const PolicyRunner& policyRunner() const noexcept { return m_p.policy; }
    /// The set the policy compares with when `rls` is the first estimator.
    bool rlsFeedsPolicy() const noexcept { return m_rlsFeedsPolicy; }
    /// The set the policy compares with is the shadow EKF's (`ekf` is the first estimator).
    bool ekfFeedsPolicy() const noexcept { return m_ekfFeedsPolicy; }
    /// The policy side (change detections, the active set) for the end-of-run report.
    const PolicyRunner& policy() const noexcept { return m_p.policy; }

private:
    /// The active set changed (version, or its quality arrived): take its covariance into the
    /// preallocated matrix. No allocation.
    void refreshActive(const policy::VersionedSet& active) noexcept;

    PipelineParts m_p;
    bool m_rlsFeedsPolicy{false};
    bool m_ekfFeedsPolicy{false};
    calib::CalibrationParams m_rlsForPolicy;
    PipelineStep m_step{};
    PublishedSample m_published{};
    ResidualTally m_recent;
    ResidualTally m_recentLearned;
    OrbitStatus m_lastOrbit{OrbitStatus::MISSING};
    double m_nextRos_s{0.0};
    // The active set's covariance, refreshed when the active set or its quality changes.
    calib::ModelSpec m_spec{};
    Eigen::MatrixXd m_cov;  ///< paramCount(m_spec) square, allocated at construction
    calib::CalibratedCovarianceModel m_covModel;  ///< J Σθ Jᵀ precomputed for the active set
    std::uint64_t m_covVersion{0};
    bool m_covSeen{false};   ///< refreshActive ran at least once
    bool m_covKnown{false};  ///< the active set's quality is known (m_cov valid)
};

}  // namespace magcal::daemon
