#pragma once
/// @file covariance_model.hpp
/// @brief The per-sample covariance of B_C (calibratedCovariance) with the work moved to the
/// set's activation. J = ∂B_C/∂θ is affine in x = [1, B_M, h] (the M columns are M's
/// derivative times u = B_M − o − Σ c_k h_k, the offset columns −M, the hk columns −M h_k), so
/// J Σθ Jᵀ = Σ_ij x_i x_j K_ij with K_ij = J_i Σθ J_jᵀ, 3 × 3 matrices computed once per set.
/// Per sample that is (4 + K)(5 + K)/2 scaled 3 × 3 sums (10 without hk terms) instead of a
/// 3 × p × p product. The result equals calibratedCovariance to rounding.

#include <array>

#include <Eigen/Core>

#include "calib/types.hpp"

namespace magcal::calib {

class CalibratedCovarianceModel {
public:
    /// Dimension of x = [1, B_M (3), h (MAX_HK)].
    static constexpr int MAX_X = 4 + static_cast<int>(MAX_HK);

    /// Precompute K_ij for `params` with parameter covariance `covariance` (paramCount(spec)
    /// square, names' order). A wrong size leaves the model without a parameter term (the
    /// sensor term only). No allocation (fixed-size storage); O(X² p²) work.
    void set(ModelSpec spec, const CalibrationParams& params,
             const Eigen::MatrixXd& covariance) noexcept;

    /// True after set() with a covariance of the right size.
    [[nodiscard]] bool hasParameterTerm() const noexcept { return m_valid; }

    /// Covariance [nT²] of B_C for one sample: Σ_ij x_i x_j K_ij + σ_s² M Mᵀ
    /// (obs.sensorSigma_nT). Real-time safe: no allocation, fixed work.
    [[nodiscard]] Eigen::Matrix3d at(const Observation& obs) const noexcept;

private:
    bool m_valid{false};
    int m_x{4};                                          ///< 4 + the model's hk terms
    Eigen::Matrix3d m_mmt{Eigen::Matrix3d::Identity()};  ///< M Mᵀ
    /// K_ij for i ≤ j, packed row by row (i = 0: j = 0..X−1, ...), off-diagonal pairs doubled.
    std::array<Eigen::Matrix3d, MAX_X*(MAX_X + 1) / 2> m_k{};
};

}  // namespace magcal::calib
