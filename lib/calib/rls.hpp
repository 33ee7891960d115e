#pragma once
/// @file rls.hpp
/// @brief `rls`: the daemon's shadow estimator. Sequential centred least squares after
/// Crassidis, Lai & Harman (2005), in information (sufficient-statistics) form: each update adds
/// one sample to a Welford-centred normal-equation accumulator (bounded memory, no allocation,
/// O(81) flops); the estimate and its covariance are solved on demand, with the centre
/// correction of TWOSTEP computed from the same statistics. With RlsHk::ESTIMATE and
/// spec.hkCount = K > 0 the model also has the 3·K housekeeping coefficients c_k (names'
/// order, paramNames), accumulated by HkCentredAccumulator (rls_hk.hpp).

#include <cstdint>

#include "calib/rls_hk.hpp"
#include "calib/twostep.hpp"
#include "calib/types.hpp"
#include "core/result.hpp"

namespace magcal::calib {

/// Whether RlsEstimator estimates the spec's housekeeping terms.
enum class RlsHk : std::uint8_t {
    IGNORE,    ///< spec.hkCount is ignored: bias/diag/sym only (the historical behaviour)
    ESTIMATE,  ///< the 3·spec.hkCount hk coefficients are estimated too
};

class RlsEstimator {
public:
    /// @param[in] spec model; its hkCount is used only with RlsHk::ESTIMATE
    /// @param[in] baseMatrix see CentredAccumulator (bias model)
    /// @param[in] hk RlsHk::IGNORE (default) keeps the model without hk terms, unchanged
    explicit RlsEstimator(ModelSpec spec,
                          const Eigen::Matrix3d& baseMatrix = Eigen::Matrix3d::Identity(),
                          RlsHk hk = RlsHk::IGNORE);

    /// The model estimated (hkCount 0 unless RlsHk::ESTIMATE).
    ModelSpec spec() const noexcept { return m_spec; }
    /// Add one sample. Real-time safe (no allocation, bounded work). With hk terms, channels
    /// beyond obs.hkCount count as 0 (as apply() does); a non-finite one is NON_FINITE.
    UpdateCode update(const Observation& obs) noexcept;
    std::uint64_t count() const noexcept;
    void reset() noexcept;
    /// Exact checkpoint and restore of the accumulated statistics (no allocation). The
    /// dimension is rlsRegressorCount(spec()); restore() is false (nothing changed) otherwise.
    RlsStatistics state() const noexcept;
    bool restore(const RlsStatistics& s) noexcept;

    /// Current estimate (without hk terms: a ≤9×9 solve and 5 centre-correction steps, a few
    /// µs; with K hk channels a (p′+4K+K(K+1)/2)-square solve and ≤10 Gauss–Newton steps in the
    /// paramCount parameters; no allocation). False with fewer than paramCount+1 samples or a
    /// non positive-definite I+E; out is then left unchanged. The set has spec().hkCount terms.
    bool estimate(CalibrationParams& out) const noexcept;
    /// Observability (scaled centred Fisher) of what has been accumulated. Allocates; call off
    /// the hot path.
    Observability observabilityNow(double meanField_nT) const;
    /// Covariance of the current estimate (inverse Fisher × reduced χ², names' order); empty
    /// when no estimate exists. Allocates.
    Eigen::MatrixXd covariance() const;

private:
    ModelSpec m_spec;
    bool m_useHk;
    CentredAccumulator m_acc;   ///< hkCount = 0
    HkCentredAccumulator m_hk;  ///< hkCount > 0
};

/// Batch driver: streams split.train in order through an RlsEstimator (with spec's hk terms,
/// RlsHk::ESTIMATE), then reports.
Result<FitReport> fitRls(const DataSplit& split, ModelSpec spec);

}  // namespace magcal::calib
