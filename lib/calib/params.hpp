#pragma once
/// @file params.hpp
/// @brief Parameter-set conversions (paper form, GD form, matrix form), application to a raw
/// sample, and the interfaces.md SET strings.

#include <string>
#include <string_view>

#include "calib/types.hpp"
#include "core/result.hpp"

namespace magcal::calib {

/// The paper's diagonal form: B_C = g ∘ (B_M + b) = g ∘ B_M + b_NN.
struct PaperForm {
    Eigen::Vector3d g{Eigen::Vector3d::Ones()};        ///< gains, dimensionless
    Eigen::Vector3d b_nT{Eigen::Vector3d::Zero()};     ///< paper bias b [nT] (= −o)
    Eigen::Vector3d b_nn_nT{Eigen::Vector3d::Zero()};  ///< GD-form bias b_NN = g ∘ b [nT]
};

/// Matrix form of the paper's g∘(B_M + b): M = diag(g), o = −b.
CalibrationParams fromPaper(const Eigen::Vector3d& g, const Eigen::Vector3d& b_nT) noexcept;
/// Matrix form of the GD form g∘B_M + b_NN: M = diag(g), o = −b_NN / g (g must be non-zero).
CalibrationParams fromGd(const Eigen::Vector3d& g, const Eigen::Vector3d& b_nn_nT) noexcept;
/// Paper form of a set; fails (INVALID_ARGUMENT) when M has off-diagonal terms above tol.
Result<PaperForm> toPaper(const CalibrationParams& params, double tol = 1e-12);

/// B_C = M (B_M − o − Σ c_k h_k), using min(params.hkCount, obs.hkCount) channels.
/// Real-time safe: no allocation.
Eigen::Vector3d apply(const CalibrationParams& params, const Observation& obs) noexcept;
/// Same for a bare raw vector (no housekeeping terms).
Eigen::Vector3d apply(const CalibrationParams& params, const Eigen::Vector3d& raw_S_nT) noexcept;

/// Parse a SET string: `g=GX,GY,GZ;b=BX,BY,BZ` (paper form) or `M=M11,...,M33;o=OX,OY,OZ`
/// (matrix form, row-major). Whitespace around tokens is allowed. Errors name the bad part.
Result<CalibrationParams> parseSet(std::string_view text);

/// Format a set: paper form `g=...;b=...` when paperForm and M is diagonal, else matrix form.
/// Numbers use 17 significant digits so parse(format(x)) == x.
std::string formatSet(const CalibrationParams& params, bool paperForm = true);

/// Pack the estimated entries of params into a parameter vector (order of paramNames).
ParamVec pack(const CalibrationParams& params, ModelSpec spec) noexcept;
/// Write a parameter vector into params (entries the model does not estimate are kept; for
/// diag the off-diagonal terms are zeroed; for sym M is made exactly symmetric).
void unpack(const ParamVec& theta, ModelSpec spec, CalibrationParams& params) noexcept;

/// A set's projection onto a model: diag keeps diag(M), sym symmetrises M, hk channels beyond
/// spec.hkCount are zeroed. The default start for every estimator is project(identity).
CalibrationParams project(const CalibrationParams& params, ModelSpec spec) noexcept;

}  // namespace magcal::calib
