#pragma once
/// @file uncertainty.hpp
/// @brief Honest uncertainty for any estimator's set: the correlated-residual (√τ) inflation,
/// a full report (σ, condition number, weakest direction, statistics) at any set — what the
/// streaming estimators (SgdStream, RlsEstimator) need, since they keep no data — and the
/// covariance of one calibrated vector B_C (parameter covariance through the model plus the
/// sensor noise through M).

#include <span>
#include <string>

#include <Eigen/Core>

#include "calib/types.hpp"

namespace magcal::calib {

/// The integrated autocorrelation time τ = 1 + 2 Σ_k ρ_k of the series `r` (in time order),
/// summed until ρ_k falls below 0.05, at most min(maxLag, n/4) lags; 1 for fewer than 20
/// values or a constant or non-finite series. `r` is centred in place. Each lag's sum runs in
/// increasing index, so the result has the bits of the plain one-lag-at-a-time loop (checked
/// in tests/unit/replay/fit_test.cpp), computed 16 lags per sweep.
double integratedCorrelationTime(std::span<double> r, std::size_t maxLag = 2000);

/// The integrated autocorrelation time τ = 1 + 2 Σ_k ρ_k of the residuals r = |B_C| − |B_ref|
/// of `timeOrdered` (in time order) at `params`, summed until ρ_k falls below 0.05, at most
/// min(maxLag, n/4) lags; 1 for fewer than 20 samples or constant residuals. The reference
/// error along an orbit is correlated (external and crustal fields), so n samples carry only
/// n/τ independent ones (calibration-notes §4.2, N_eff) and the white-noise covariance
/// understates the error by τ. The replay's correlationTime is the same over its rows.
double correlationTime(std::span<const Observation> timeOrdered, const CalibrationParams& params,
                       std::size_t maxLag = 2000);

/// Multiply a report's covariance by τ = correlationTime(trainTimeOrdered, report.params) and
/// its sigma by √τ; FitReport::sigmaInflation becomes √τ (times any earlier factor). Returns τ.
double inflateForCorrelation(FitReport& report, std::span<const Observation> trainTimeOrdered,
                             std::size_t maxLag = 2000);

/// How reportAt() treats the covariance.
enum class SigmaMode : std::uint8_t {
    WHITE,       ///< inverse Fisher × reduced χ² (white residuals)
    CORRELATED,  ///< the same × τ of the training residuals (inflateForCorrelation)
};

/// A full report of `params` on `split` as if an estimator had ended there: values,
/// covariance = inverse Fisher at params × reduced χ² of the training residuals (× τ with
/// SigmaMode::CORRELATED), σ, observability (condition number, weakest and undetermined
/// directions), train/val/test statistics with their sample counts. `method`, `iterations`
/// and `steps` are copied in; converged is true and reason says where σ came from. For the
/// streaming estimators at their current set over a bounded window of recent samples (the
/// daemon), and for any set the caller wants judged on data. Allocates.
FitReport reportAt(const DataSplit& split, ModelSpec spec, const CalibrationParams& params,
                   const std::string& method, int iterations, std::uint64_t steps,
                   SigmaMode mode = SigmaMode::CORRELATED);

/// Covariance [nT²] of the calibrated vector B_C = M (B_M − o − Σ c_k h_k) of one sample:
/// J Σθ Jᵀ with J = ∂B_C/∂θ (3 × p, names' order) at `params`, plus M Σ_s Mᵀ with
/// Σ_s = σ_s² I the raw sensor noise (obs.sensorSigma_nT). `covariance` is the set's parameter
/// covariance (paramCount(spec) square, names' order); a wrong size gives the sensor term only.
/// No allocation (fixed-size work), so the daemon may call it per sample.
Eigen::Matrix3d calibratedCovariance(ModelSpec spec, const CalibrationParams& params,
                                     const Eigen::MatrixXd& covariance,
                                     const Observation& obs) noexcept;

/// J = ∂B_C/∂θ (3 × paramCount(spec), names' order) of one sample at params, for tests and
/// callers that propagate their own covariance. No allocation.
Eigen::Matrix<double, 3, Eigen::Dynamic, 0, 3, MAX_PARAMS> calibratedJacobian(
    ModelSpec spec, const CalibrationParams& params, const Observation& obs) noexcept;

}  // namespace magcal::calib
