#pragma once
/// @file rls.hpp
/// @brief `rls`: the daemon's shadow estimator. Sequential centred least squares after
/// Crassidis, Lai & Harman (2005), in information (sufficient-statistics) form: each update adds
/// one sample to a Welford-centred normal-equation accumulator (bounded memory, no allocation,
/// O(81) flops); the estimate and its covariance are solved on demand, with the centre
/// correction of TWOSTEP computed from the same statistics.

#include <cstdint>

#include "calib/twostep.hpp"
#include "calib/types.hpp"
#include "core/result.hpp"

namespace magcal::calib {

class RlsEstimator {
public:
    /// spec.hkCount is ignored (rls estimates bias/diag/sym only). baseMatrix: see
    /// CentredAccumulator (bias model).
    explicit RlsEstimator(ModelSpec spec,
                          const Eigen::Matrix3d& baseMatrix = Eigen::Matrix3d::Identity());

    /// Add one sample. Real-time safe (no allocation, bounded work).
    UpdateCode update(const Observation& obs) noexcept;
    std::uint64_t count() const noexcept { return m_acc.count(); }
    void reset() noexcept { m_acc.reset(); }
    /// Exact checkpoint and restore of the accumulated statistics (no allocation).
    CentredAccumulator::State state() const noexcept { return m_acc.state(); }
    bool restore(const CentredAccumulator::State& s) noexcept { return m_acc.restore(s); }

    /// Current estimate (solves a ≤9×9 system; a few µs; no allocation). False with fewer than
    /// paramCount+1 samples or a non positive-definite I+E; out is then left unchanged.
    bool estimate(CalibrationParams& out) const noexcept;
    /// Observability (scaled centred Fisher) of what has been accumulated. Allocates; call off
    /// the hot path.
    Observability observabilityNow(double meanField_nT) const;
    /// Covariance of the current estimate (inverse Fisher × reduced χ², names' order); empty
    /// when no estimate exists. Allocates.
    Eigen::MatrixXd covariance() const;

private:
    ModelSpec m_spec;
    CentredAccumulator m_acc;
};

/// Batch driver: streams split.train in order through an RlsEstimator, then reports.
Result<FitReport> fitRls(const DataSplit& split, ModelSpec spec);

}  // namespace magcal::calib
