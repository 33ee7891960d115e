#pragma once
/// @file twostep.hpp
/// @brief `twostep` (Alonso & Shuster 2002): centred weighted linear estimate of θ′ = [c; E]
/// from z_k = |B_k|² − |H_k|², then Gauss–Newton on the full (uncentred) squared-magnitude
/// likelihood. Models bias, diag (E diagonal, an extension) and sym; no housekeeping terms.
/// Also the sufficient-statistics accumulator reused by the streaming `rls`.

#include <cstdint>

#include "calib/types.hpp"
#include "core/result.hpp"

namespace magcal::calib {

/// Weighted, numerically stable (Welford) accumulation of the centred normal equations of the
/// linear model z_k − μ_k = L_k θ′ − |b|² + v_k, in scaled units (field / 1e4 nT). Fixed size,
/// no allocation; adding a sample costs O(p′²) with p′ = 3, 6 or 9.
class CentredAccumulator {
public:
    using Vec = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 9, 1>;
    using Mat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 9, 9>;

    /// kind selects θ′ (bias: c; diag: c, E11..E33; sym: c, E11..E33, E12, E13, E23).
    /// baseMatrix (bias model only) is applied to raw samples first: B' = M_base·B_M.
    explicit CentredAccumulator(ModelKind kind,
                                const Eigen::Matrix3d& baseMatrix = Eigen::Matrix3d::Identity());

    /// Add one observation. Returns false (and adds nothing) when it is non-finite or has no
    /// positive variance. Real-time safe.
    bool add(const Observation& obs) noexcept;
    void reset() noexcept;

    std::uint64_t count() const noexcept { return m_s.count; }
    int dimension() const noexcept { return static_cast<int>(m_s.mean.size()); }

    /// The accumulated statistics, for an exact checkpoint and restore (stream_state.cpp).
    struct State {
        std::uint64_t count{0};
        double sumW{0.0};
        Vec mean;
        double meanZ{0.0};
        Mat scatter;
        Vec crossZ;
        double scatterZ{0.0};
    };
    State state() const noexcept;
    /// False (statistics unchanged) when the dimensions do not match this kind or a value is
    /// non-finite.
    bool restore(const State& s) noexcept;
    /// Centred Fisher matrix F̃ = Σ w (L − L̄)(L − L̄)ᵀ (scaled units), symmetrised.
    Mat centredFisher() const noexcept;

    /// The centred estimate, then `gnIterations` Gauss–Newton steps on the full likelihood
    /// (centre correction), computed from the statistics alone. Degenerate directions get the
    /// pseudo-inverse (no NaN). Converts θ′ to matrix form (M = sqrtm(I + E), o = (I+E)⁻¹c).
    /// Returns false when I + E is not positive definite (then out is the identity projection).
    bool estimate(CalibrationParams& out, int gnIterations = 5) const noexcept;

    /// Fisher information of the accumulated data for the standard parameter vector of `spec`
    /// (names' order, hk ignored) at `at`, mapped from θ′ by the Jacobian ∂θ′/∂θ, with the
    /// centre information included. Allocates (call off the hot path).
    Eigen::MatrixXd standardFisher(const CalibrationParams& at, ModelSpec spec) const;
    /// Reduced χ² of the full (uncentred) squared-magnitude model at `at`.
    double reducedChi2(const CalibrationParams& at) const noexcept;

private:
    Vec thetaPrime(const CalibrationParams& p) const noexcept;
    double qOf(const Vec& theta) const noexcept;
    Vec qGradient(const Vec& theta) const noexcept;
    bool toParams(const Vec& theta, CalibrationParams& out) const noexcept;
    ModelKind m_kind;
    Eigen::Matrix3d m_base;
    /// mean: weighted mean of L; scatter: Σ w (L − L̄)(L − L̄)ᵀ; crossZ: Σ w (L − L̄)(z − z̄).
    State m_s;
};

struct TwoStepConfig {
    int maxIterations{20};  ///< Gauss–Newton iterations of step two
    double stepTol{1e-10};  ///< Mahalanobis step² tolerance
};

/// Centred linear (step one) estimate only; used to start nlls. kind BIAS uses base M = I.
Result<CalibrationParams> centredLinearEstimate(std::span<const Observation> data, ModelKind kind);

/// TWOSTEP fit. spec.hkCount must be 0 (UNSUPPORTED otherwise).
Result<FitReport> fitTwoStep(const DataSplit& split, ModelSpec spec,
                             const TwoStepConfig& config = {});

}  // namespace magcal::calib
