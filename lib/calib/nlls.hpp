#pragma once
/// @file nlls.hpp
/// @brief `nlls`: weighted Levenberg–Marquardt fit of |M(B_M − o − Σc_k h_k)| − |B_ref|, weights
/// 1/σ_r,k², optional Huber loss (iteratively reweighted). Own LM on fixed-size normal equations
/// (see README for why not Eigen's unsupported module).

#include "calib/types.hpp"
#include "core/result.hpp"

namespace magcal::calib {

struct NllsConfig {
    int maxIterations{100};
    double huberK{0.0};        ///< Huber threshold in σ units; 0 = plain least squares
    double stepTol{1e-10};     ///< stop when the step's Mahalanobis length² δᵀAδ < stepTol
    double costRelTol{1e-12};  ///< or when the relative cost decrease is below this
    double lambda0{1e-3};      ///< initial damping
};

/// Fit the model. Start: `start` if given, else the centred linear (TWOSTEP step-1) estimate,
/// falling back to the identity when that fails. Fails on invalid data (validateObservations).
Result<FitReport> fitNlls(const DataSplit& split, ModelSpec spec, const NllsConfig& config = {},
                          const CalibrationParams* start = nullptr);

/// Gauss–Newton / LM core shared with twostep (squared residuals) — exposed for tests.
enum class ResidualForm : std::uint8_t { MAGNITUDE, SQUARED };
struct GnOutcome {
    CalibrationParams params;
    int iterations{0};
    bool converged{false};
    std::string reason;
};
GnOutcome gaussNewton(std::span<const Observation> data, ModelSpec spec,
                      const CalibrationParams& start, ResidualForm form, bool levenberg,
                      const NllsConfig& config);

}  // namespace magcal::calib
