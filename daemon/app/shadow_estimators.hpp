#pragma once
/// @file shadow_estimators.hpp
/// @brief The shadow estimator run beside streaming SGD on the accepted samples: lib/calib's
/// sequential RLS (`calib::RlsEstimator`, centred least squares in information form). It never
/// calibrates the output; its set is published on magcal/params (estimator RLS) at each
/// checkpoint and persisted in the estimator blob "rls", so the policy (issue 8) can compare
/// it with the SGD set. update() is real-time safe (no allocation; daemon sample_loop_test).

#include <cstdint>

#include "calib/rls.hpp"
#include "calib/types.hpp"

namespace magcal::daemon {

class ShadowRls {
public:
    /// @param[in] spec the calibration model (hk channels are ignored: RLS has none)
    /// @param[in] enabled false when `rls` is not in calibration.estimators (update() no-ops)
    ShadowRls(calib::ModelSpec spec, bool enabled);

    bool enabled() const noexcept { return m_enabled; }
    /// Add one accepted sample. Real-time safe: no allocation, bounded work.
    void update(const calib::Observation& obs) noexcept;
    /// Samples accumulated (also those restored from a checkpoint).
    std::uint64_t samples() const noexcept { return m_rls.count(); }
    /// Solve for the current set (≤ 9×9 solve, a few µs, no allocation). False while fewer than
    /// paramCount + 1 samples have been seen or I + E is not positive definite; out unchanged.
    bool estimate(calib::CalibrationParams& out) const noexcept;

    /// Exact checkpoint/restore of the accumulated statistics.
    calib::CentredAccumulator::State state() const noexcept { return m_rls.state(); }
    bool restore(const calib::CentredAccumulator::State& s) noexcept { return m_rls.restore(s); }

private:
    calib::RlsEstimator m_rls;
    bool m_enabled;
};

}  // namespace magcal::daemon
