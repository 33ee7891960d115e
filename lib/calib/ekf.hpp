#pragma once
/// @file ekf.hpp
/// @brief `ekf`: an extended Kalman filter on the calibration parameters (Crassidis, Lai &
/// Harman 2005), for the models of every other estimator (bias, diag, sym, + hk terms).
///
/// State: θ, the parameter vector in paramNames(spec) order (M entries, o, c_k), with its
/// covariance P. Measurement: the attitude-independent magnitude |B_ref| against
/// h(θ) = |M(B_M − o − Σ c_k h_k)|, i.e. the residual r = |B_C| − |B_ref| of `linearise()`, with
/// the same variance σ_r² = σ_ref² + σ_s²·|Mᵀŷ|² as every other estimator. Process model: a
/// random walk per parameter group, dθ = w with E[w wᵀ] = diag(q²)·Δt, Δt taken from the
/// sample times, so slowly changing parameters are followed. With Q = 0
/// (EkfConfig::constantParameters()) it is a sequential maximum-likelihood (Gauss–Newton-like)
/// estimator of constant parameters.

#include <cstdint>

#include "calib/types.hpp"
#include "core/result.hpp"

namespace magcal::calib {

/// Random-walk process noise per parameter group, in physical units per √s: the 1σ a parameter
/// may wander in one second is q, in T seconds q·√T.
struct EkfProcessNoise {
    double offset_nT_per_sqrt_s{0.1};       ///< o: 0.1 nT/√s ≈ 7.5 nT per 95-min orbit
    double gain_per_sqrt_s{1e-7};           ///< diagonal M entries: ≈ 7.5 ppm per orbit
    double softIron_per_sqrt_s{1e-7};       ///< off-diagonal M entries (sym)
    double hk_nT_per_unit_per_sqrt_s{0.0};  ///< c_k: constant unless configured
};

struct EkfConfig {
    EkfProcessNoise q{};
    /// Prior 1σ of the start set: how far the truth may be from it (a ground calibration's
    /// uncertainty). Its information is negligible after a few samples, but it bounds the
    /// first updates: with a diffuse prior the first p samples move the state by thousands of
    /// nT, and those samples stay linearised far from the truth (README: the cost in
    /// efficiency on short runs).
    double initialOffsetSigma_nT{3000.0};
    double initialGainSigma{0.05};
    double initialSoftIronSigma{0.02};
    double initialHkSigma_nT_per_unit{1000.0};
    /// Measurement-update iterations: 1 = the plain EKF; more = the iterated EKF, which
    /// re-linearises the sample at the updated state (a Gauss–Newton step on prior + sample).
    int iterations{1};
    /// Gaps longer than this add process noise for this long only [s]: a long telemetry gap
    /// must not throw away what was learned (the random walk is a model of slow change, not a
    /// claim that the calibration is unknown after a day off).
    double maxStep_s{600.0};

    /// Q = 0: a sequential estimator of constant parameters (the accuracy-table configuration).
    static EkfConfig constantParameters() noexcept {
        EkfConfig c;
        c.q = EkfProcessNoise{0.0, 0.0, 0.0, 0.0};
        return c;
    }
};

/// The filter's complete state, for an exact checkpoint and restore (no allocation).
struct EkfState {
    ModelSpec spec{};
    ParamVec theta;  ///< paramCount(spec) entries, names' order
    ParamMat covariance;
    Eigen::Matrix3d baseMatrix{Eigen::Matrix3d::Identity()};  ///< M of the bias model
    double lastT_unix_s{0.0};
    std::uint64_t count{0};
};

/// Parameter groups for EkfEstimator::inflate.
enum EkfGroup : unsigned {
    EKF_OFFSETS = 1U,
    EKF_GAINS = 2U,
    EKF_SOFT_IRON = 4U,
    EKF_HK = 8U,
};

class EkfEstimator {
public:
    /// @param[in] spec model (bias, diag, sym; hkCount = K estimated coefficients)
    /// @param[in] config process noise, prior, iterations
    /// @param[in] start initial set (projected onto spec; the bias model holds its M fixed)
    explicit EkfEstimator(ModelSpec spec, const EkfConfig& config = {},
                          const CalibrationParams& start = CalibrationParams{});

    ModelSpec spec() const noexcept { return m_spec; }
    const EkfConfig& config() const noexcept { return m_cfg; }

    /// Time update to obs.t_unix_s (process noise for the elapsed time), then the measurement
    /// update with one sample. Real-time safe: no allocation, O(p²) per iteration.
    /// NON_FINITE / BAD_REFERENCE / DEGENERATE leave the state unchanged.
    UpdateCode update(const Observation& obs) noexcept;

    /// Current set (hkCount = spec().hkCount).
    const CalibrationParams& params() const noexcept { return m_params; }
    /// Parameter vector (names' order) and its covariance P.
    const ParamVec& values() const noexcept { return m_theta; }
    const ParamMat& covariance() const noexcept { return m_p; }
    std::uint64_t count() const noexcept { return m_count; }

    /// Of the last accepted sample: the innovation r = |B_C| − |B_ref| at the prior state [nT],
    /// its predicted variance S = H P Hᵀ + σ_r² [nT²] and the measurement variance σ_r² alone.
    double lastInnovation_nT() const noexcept { return m_lastInnovation; }
    double lastInnovationVariance_nT2() const noexcept { return m_lastS; }
    double lastMeasurementVariance_nT2() const noexcept { return m_lastR; }

    /// Re-learning after a detected change: P ← factor·P (factor >= 1), and the prior 1σ of the
    /// config added for the groups in `groups` (bitmask of EkfGroup), so the next samples move
    /// the state as at the start. No allocation.
    void inflate(double factor, unsigned groups = 0) noexcept;

    /// Back to `start` with the prior covariance (count 0).
    void reset(const CalibrationParams& start) noexcept;

    /// Exact checkpoint and restore: restore() is false (nothing changed) when the model or
    /// dimensions differ from this filter's or a value is non-finite.
    EkfState state() const noexcept;
    bool restore(const EkfState& s) noexcept;

private:
    void timeUpdate(double dt_s) noexcept;
    ModelSpec m_spec;
    EkfConfig m_cfg;
    int m_n;
    ParamVec m_theta;
    ParamMat m_p;
    ParamVec m_qDiag;  ///< q² per state entry [unit²/s]
    CalibrationParams m_params;
    double m_lastT{0.0};
    std::uint64_t m_count{0};
    double m_lastInnovation{0.0};
    double m_lastS{0.0};
    double m_lastR{0.0};
};

/// Batch driver: streams split.train in order through an EkfEstimator (from `start`, or else
/// from the centred linear estimate of the training set, as nlls starts: an EKF started far
/// from the truth can settle on a wrong solution), then reports (covariance as for every estimator:
/// inverse Fisher × reduced χ², so figures are comparable; the filter's own P is
/// EkfEstimator::covariance()).
Result<FitReport> fitEkf(const DataSplit& split, ModelSpec spec, const EkfConfig& config = {},
                         const CalibrationParams* start = nullptr);

}  // namespace magcal::calib
