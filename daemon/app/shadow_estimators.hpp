#pragma once
/// @file shadow_estimators.hpp
/// @brief The shadow estimator run beside streaming SGD on the accepted samples: lib/calib's
/// sequential RLS (`calib::RlsEstimator`, centred least squares in information form). It never
/// calibrates the output and is not published on its own; it is persisted in the estimator blob
/// "rls", printed in the simulation summary, and is the policy's challenger when `rls` is the
/// first of calibration.estimators. update() is real-time safe (no allocation; daemon
/// sample_loop_test).
///
/// +hk models: the RLS estimates the configured channels' terms too (`calib::RlsHk::ESTIMATE`,
/// 3 coefficients per channel, the SGD set's representation), from every learned sample: the
/// sample loop only learns from samples whose housekeeping is fresh (out_flag::HK_STALE ones
/// are calibrated, not learned), so each sample's regressors are the ones that held.

#include <cstdint>

#include "calib/ekf.hpp"
#include "calib/rls.hpp"
#include "calib/training_window.hpp"
#include "calib/types.hpp"
#include "policy/policy.hpp"

namespace magcal::daemon {

class ShadowRls {
public:
    /// @param[in] spec the calibration model, hk terms included (spec.hkCount channels)
    /// @param[in] enabled false when `rls` is not in calibration.estimators (update() no-ops)
    ShadowRls(calib::ModelSpec spec, bool enabled);

    bool enabled() const noexcept { return m_enabled; }
    /// The model the RLS estimates (the configured one, hk terms included).
    calib::ModelSpec spec() const noexcept { return m_rls.spec(); }
    /// Add one learned sample (its obs.hk regressors in the configured channels' order).
    /// Real-time safe: no allocation, bounded work.
    void update(const calib::Observation& obs) noexcept;
    /// Samples accumulated (also those restored from a checkpoint).
    std::uint64_t samples() const noexcept { return m_rls.count(); }
    /// Solve for the current set (no allocation; without hk terms a ≤ 9×9 solve, a few µs; with
    /// K channels a (p′ + 4K + K(K+1)/2)-square solve and ≤ 10 Gauss–Newton steps). False while
    /// fewer than paramCount + 1 samples have been seen or I + E is not positive definite; out
    /// unchanged. The set has the model's hk terms.
    bool estimate(calib::CalibrationParams& out) const noexcept;

    /// Exact checkpoint/restore of the accumulated statistics (calib::rlsRegressorCount(spec())
    /// regressors); restore() is false (nothing changed) for another dimension.
    calib::RlsStatistics state() const noexcept { return m_rls.state(); }
    bool restore(const calib::RlsStatistics& s) noexcept { return m_rls.restore(s); }
    /// Forget every sample (no allocation): after a detected change.
    void reset() noexcept { m_rls.reset(); }

private:
    calib::RlsEstimator m_rls;
    bool m_enabled;
};

/// A set's quality for magcal/params from a report at its final point
/// (calib::TrainingWindow::report): σ, covariance, undetermined parameters, condition number,
/// weakest direction, √τ factor, train/validation statistics, steps, and the estimator that
/// produced it. A report without a covariance (too few samples) gives known = false with the
/// estimator and steps still set. Control path.
policy::SetQuality setQuality(const calib::FitReport& report, policy::Estimator estimator,
                              double trainStart_unix_s, double trainEnd_unix_s);

/// The estimator whose set the policy judges: `rls` when it is the first of
/// calibration.estimators, otherwise the sample loop's SGD stream (`sgd-pre` when that is
/// configured: the stream is then preconditioned).
policy::Estimator learnedEstimator(bool rlsFirst, bool sgdPre) noexcept;

/// lib/calib's EKF (`calib::EkfEstimator`, random-walk process noise per parameter group, the
/// library's default Q) on the same learned samples as the shadow RLS, for a calibration that
/// changes on orbit. It starts from the set the loop's learning starts from (the active set):
/// an EKF started far from the truth can settle on a wrong solution (lib/calib/README.md).
/// Printed in the simulation summary and the policy's challenger when `ekf` is the first of
/// calibration.estimators; a detected change inflates its covariance (`relearn`) so that it
/// re-learns. Persisted with the other estimators ("ekf" blob, app/estimator_state.hpp) and
/// restored exactly at a restart. update() is real-time safe.
class ShadowEkf {
public:
    /// @param[in] spec the calibration model, hk terms included
    /// @param[in] enabled false when `ekf` is not in calibration.estimators (update() no-ops)
    /// @param[in] start the set the filter starts from
    ShadowEkf(calib::ModelSpec spec, bool enabled, const calib::CalibrationParams& start);

    bool enabled() const noexcept { return m_enabled; }
    calib::ModelSpec spec() const noexcept { return m_ekf.spec(); }
    /// Add one learned sample. Real-time safe: no allocation, O(p²).
    void update(const calib::Observation& obs) noexcept;
    std::uint64_t samples() const noexcept { return m_ekf.count(); }
    /// The filter's current set (its start set before any sample).
    const calib::CalibrationParams& params() const noexcept { return m_ekf.params(); }
    /// The filter's state and its covariance P (paramNames order).
    const calib::EkfEstimator& filter() const noexcept { return m_ekf; }
    /// After a detected change: P ← P + the prior variance of the offsets and gains, so that
    /// the next samples move the state as at the start. No allocation.
    void relearn() noexcept;
    /// Back to `start` with the prior covariance (the policy's reset).
    void reset(const calib::CalibrationParams& start) noexcept;
    /// Exact restore (false, nothing changed: disabled, another model or a non-finite value).
    bool restore(const calib::EkfState& s) noexcept { return m_enabled && m_ekf.restore(s); }

private:
    calib::EkfEstimator m_ekf;
    bool m_enabled;
};

}  // namespace magcal::daemon
