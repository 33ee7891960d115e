#pragma once
/// @file rls_hk.hpp
/// @brief The sufficient statistics of `rls` with housekeeping (+hk) terms: the centred linear
/// model of TWOSTEP extended by the hk coefficients, accumulated sample by sample, and its
/// estimate with the centre correction. RlsEstimator uses it when spec.hkCount > 0 (the model
/// without hk terms stays on CentredAccumulator, unchanged).
///
/// Model (types.hpp): B_C = M (B_M − o − Σ_k c_k h_k). With M² = I + E, c = M² o and
/// d_k = M² c_k (bias model: b = M_base B_M, c = M_base o, d_k = M_base c_k, E = 0), the squared
/// magnitude gives
///   z = |B|² − |H|² − μ = L θ′ + Σ_k 2 h_k Bᵀ d_k − vᵀ (I + E)⁻¹ v + noise,  v = c + Σ_k d_k h_k.
/// The quadratic term vᵀ(I + E)⁻¹v = q0 + Σ_k g_k h_k + Σ_{k≤j} Q_kj h_k h_j is a constant
/// (absorbed by centring, as without hk) plus terms in h_k and h_k h_j. Step one treats g and Q
/// as free (nuisance) coefficients of the regressors −h_k and −h_k h_j: a linear, centred,
/// weighted least-squares problem whose statistics are accumulated with the same weighted
/// Welford update as CentredAccumulator. Step two (the centre correction) is Gauss–Newton on
/// the full likelihood with g, Q and q0 tied to θ = [θ′, d_1..d_K]: the full χ² is a quadratic
/// in the extended coefficient vector β(θ), so the same statistics give it exactly. Regressors:
/// p′ + 3K + K + K(K+1)/2 (sym with 3 channels: 27; with MAX_HK = 8: 77). Fixed-size storage,
/// no allocation after construction.

#include <cstdint>

#include "calib/types.hpp"

namespace magcal::calib {

/// Largest regressor count of the extended model: 9 + 3·MAX_HK + MAX_HK + MAX_HK(MAX_HK+1)/2.
inline constexpr int RLS_MAX_REGRESSORS =
    9 + 4 * static_cast<int>(MAX_HK) + static_cast<int>(MAX_HK * (MAX_HK + 1) / 2);

/// Regressor count of the extended model for spec (3/6/9 without hk terms).
int rlsRegressorCount(ModelSpec spec) noexcept;

/// The accumulated statistics of an RLS (either form), for an exact checkpoint and restore.
struct RlsStatistics {
    using Vec = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, RLS_MAX_REGRESSORS, 1>;
    using Mat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, RLS_MAX_REGRESSORS,
                              RLS_MAX_REGRESSORS>;
    std::uint64_t count{0};
    double sumW{0.0};
    Vec mean;  ///< weighted mean of the regressors (rlsRegressorCount entries)
    double meanZ{0.0};
    Mat scatter;  ///< Σ w (x − x̄)(x − x̄)ᵀ, lower triangle significant
    Vec crossZ;   ///< Σ w (x − x̄)(z − z̄)
    double scatterZ{0.0};
};

/// Centred sufficient statistics of the +hk model (see the file comment). spec.hkCount >= 1.
class HkCentredAccumulator {
public:
    using Vec = RlsStatistics::Vec;
    using Mat = RlsStatistics::Mat;

    /// @param[in] spec model kind and K = spec.hkCount (clamped to MAX_HK)
    /// @param[in] baseMatrix bias model only: M held fixed, applied to raw samples first
    explicit HkCentredAccumulator(ModelSpec spec,
                                  const Eigen::Matrix3d& baseMatrix = Eigen::Matrix3d::Identity());

    /// Add one observation; channels beyond obs.hkCount count as 0 (as apply() does). False
    /// (nothing added) when a value is non-finite or there is no positive variance. Real-time
    /// safe: no allocation, O(d²) with d = rlsRegressorCount(spec).
    bool add(const Observation& obs) noexcept;
    void reset() noexcept;

    std::uint64_t count() const noexcept { return m_s.count; }
    int dimension() const noexcept { return m_nx; }
    ModelSpec spec() const noexcept { return m_spec; }

    const RlsStatistics& state() const noexcept { return m_s; }
    /// False (statistics unchanged) when the dimensions do not match or a value is non-finite.
    bool restore(const RlsStatistics& s) noexcept;

    /// Step one (free nuisance coefficients), then up to gnIterations Gauss–Newton steps of the
    /// centre correction (with step halving). Degenerate directions get the pseudo-inverse (no
    /// NaN). False with fewer than paramCount(spec)+1 samples or when I + E is not positive
    /// definite; out is then unchanged. No allocation.
    bool estimate(CalibrationParams& out, int gnIterations = 10) const noexcept;

    /// Fisher information of the accumulated data for the standard parameter vector of spec
    /// (names' order, hk terms included) at `at`. Allocates (off the hot path).
    Eigen::MatrixXd standardFisher(const CalibrationParams& at) const;
    /// Reduced χ² of the full squared-magnitude model at `at` (n − paramCount degrees).
    double reducedChi2(const CalibrationParams& at) const noexcept;

private:
    using TVec = ParamVec;  ///< θ = [θ′, d_1..d_K] (paramCount entries)
    using JMat =
        Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, RLS_MAX_REGRESSORS, MAX_PARAMS>;
    /// β(θ), its Jacobian (nx × n), q0(θ) and ∇q0 (n).
    void extend(const TVec& theta, Vec& beta, JMat* jac, double& q0, TVec* gradQ0) const noexcept;
    double chi2Of(const TVec& theta) const noexcept;
    TVec thetaOf(const CalibrationParams& p) const noexcept;
    bool toParams(const TVec& theta, CalibrationParams& out) const noexcept;

    ModelSpec m_spec;
    int m_k;   ///< K
    int m_p;   ///< p′ (3, 6, 9)
    int m_n;   ///< p′ + 3K
    int m_nx;  ///< regressors
    Eigen::Matrix3d m_base;
    RlsStatistics m_s;
};

}  // namespace magcal::calib
