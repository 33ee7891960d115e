#pragma once
/// @file shadow_estimators.hpp
/// @brief The shadow estimator run beside streaming SGD on the accepted samples: lib/calib's
/// sequential RLS (`calib::RlsEstimator`, centred least squares in information form). It never
/// calibrates the output; its set is published on magcal/params (estimator RLS) at each
/// checkpoint and persisted in the estimator blob "rls", so the policy (issue 8) can compare
/// it with the SGD set. update() is real-time safe (no allocation; daemon sample_loop_test).
///
/// +hk models: lib/calib's RLS has no hk terms (`spec.hkCount is ignored`), so a sample whose
/// housekeeping regressors are not all zero carries a bias the RLS model cannot represent. The
/// shadow RLS skips those samples (counted, `skippedHk()`) and learns the core model from the
/// rest: with `payload_current_A` that is the paper's rule (payload off). With a channel that is
/// never zero (a temperature) it learns nothing; SGD is then the only hk estimator.

#include <cstdint>

#include "calib/rls.hpp"
#include "calib/types.hpp"

namespace magcal::daemon {

class ShadowRls {
public:
    /// @param[in] spec the calibration model (hk channels are not estimated: RLS has none)
    /// @param[in] enabled false when `rls` is not in calibration.estimators (update() no-ops)
    ShadowRls(calib::ModelSpec spec, bool enabled);

    bool enabled() const noexcept { return m_enabled; }
    /// Add one accepted sample; skipped (and counted) when one of its obs.hkCount regressors
    /// is non-zero (see the file comment). Real-time safe: no allocation, bounded work.
    void update(const calib::Observation& obs) noexcept;
    /// Samples accumulated (also those restored from a checkpoint).
    std::uint64_t samples() const noexcept { return m_rls.count(); }
    /// Samples skipped because a housekeeping regressor was non-zero (since construction).
    std::uint64_t skippedHk() const noexcept { return m_skippedHk; }
    /// Solve for the current set (≤ 9×9 solve, a few µs, no allocation). False while fewer than
    /// paramCount + 1 samples have been seen or I + E is not positive definite; out unchanged.
    /// The set has no hk terms.
    bool estimate(calib::CalibrationParams& out) const noexcept;

    /// Exact checkpoint/restore of the accumulated statistics.
    calib::CentredAccumulator::State state() const noexcept { return m_rls.state(); }
    bool restore(const calib::CentredAccumulator::State& s) noexcept { return m_rls.restore(s); }

private:
    calib::RlsEstimator m_rls;
    bool m_enabled;
    std::uint64_t m_skippedHk{0};
};

}  // namespace magcal::daemon
