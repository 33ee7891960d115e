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

}  // namespace magcal::daemon
