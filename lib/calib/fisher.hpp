#pragma once
/// @file fisher.hpp
/// @brief The magnitude residual, its Jacobian and variance, the Fisher information, covariance,
/// observability, residual statistics, input validation and the Cramér–Rao bound. Shared by all
/// estimators so that every fit reports the same, comparable quantities.

#include <span>

#include "calib/types.hpp"
#include "core/result.hpp"

namespace magcal::calib {

/// One sample's linearisation: r = |B_C| − |B_ref|, J = ∂r/∂θ (row, names' order) and the
/// residual variance σ_r² = σ_ref² + σ_s²·|Mᵀ ŷ|² (ŷ = B_C/|B_C|).
struct Linearisation {
    double residual_nT{0.0};
    double magnitude_nT{0.0};  ///< |B_C|
    double variance_nT2{1.0};
    ParamVec jacobian;  ///< size paramCount(spec)
};

/// Linearise one observation at params. Real-time safe (no allocation). When |B_C| == 0 the
/// Jacobian is zero and the function returns false.
bool linearise(ModelSpec spec, const CalibrationParams& params, const Observation& obs,
               Linearisation& out) noexcept;

/// Residual statistics of |B_C| − |B_ref| over data at params (empty data: n = 0, zeros).
ResidualStats residualStats(std::span<const Observation> data,
                            const CalibrationParams& params) noexcept;

/// Fisher information Σ J_kᵀ J_k / σ_r,k² at params.
Eigen::MatrixXd fisherInformation(std::span<const Observation> data, ModelSpec spec,
                                  const CalibrationParams& params);

/// Symmetric pseudo-inverse through an eigen-decomposition; eigenvalues below
/// relTol·λ_max are treated as zero and their directions get variance `hugeVariance`, so a
/// singular Fisher matrix gives large, finite variances, never NaN.
Eigen::MatrixXd safeInverse(const Eigen::MatrixXd& fisher, double relTol = 1e-14,
                            double hugeVariance = 1e30);

/// Observability from a Fisher matrix: eigen-decomposition in field-effect units (matrix entries
/// scaled by meanField_nT). A direction is weak when its σ exceeds weakSigma_nT or when its
/// eigenvalue is below λ_max/weakRatio.
Observability observability(const Eigen::MatrixXd& fisher, ModelSpec spec, double meanField_nT,
                            double weakSigma_nT = 50.0, double weakRatio = 1e3);

/// Check a data set for estimation: non-empty, at least paramCount(spec)+1 samples, every value
/// finite, |B_ref| > 0, sigmas >= 0 and not both zero, hkCount >= spec.hkCount, no duplicate
/// samples (same time and field). Errors name the first bad sample by index.
Result<void> validateObservations(std::span<const Observation> data, ModelSpec spec,
                                  const char* what = "train");

/// Cramér–Rao bound for θ at truth: the inverse of Σ J_kᵀ J_k / σ_k², with
/// σ_k² = refSigma² + sensorSigma²·|Mᵀŷ|² (the data's own sigmas are ignored). Fails on bad data.
Result<Eigen::MatrixXd> cramerRaoBound(std::span<const Observation> data, ModelSpec spec,
                                       const CalibrationParams& truth, double sensorSigma_nT,
                                       double refSigma_nT);

/// Fill the common part of a report from the final params: values, covariance (inverse Fisher
/// × reduced χ² of the training residuals), sigma, observability and train/val/test statistics.
/// Estimator-specific fields (method, iterations, converged, reason) are left to the caller.
void finishReport(const DataSplit& split, ModelSpec spec, const CalibrationParams& params,
                  FitReport& report);

}  // namespace magcal::calib
