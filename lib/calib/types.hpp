#pragma once
/// @file types.hpp
/// @brief The calibration vocabulary shared by every estimator: the observation an estimator
/// sees, the model kinds, the parameter set in matrix form, and the report every fit returns.
///
/// Model (interfaces.md): B_C = M · (B_M − o − Σ_k c_k h_k), residual r = |B_C| − |B_ref|.
/// The paper's form is B_C = g ∘ (B_M + b) (M = diag(g), o = −b); its GD form is
/// B_C = g ∘ B_M + b_NN with b_NN = g ∘ b.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace magcal::calib {

/// Housekeeping regressor capacity of one observation (payload current, array current, ...).
inline constexpr std::size_t MAX_HK = 8;
/// Largest parameter vector: sym (9) + 3 per housekeeping channel.
inline constexpr int MAX_PARAMS = 9 + 3 * static_cast<int>(MAX_HK);

/// One sample, the only type estimators see. A small POD: build it with designated initialisers.
struct Observation {
    std::array<double, 3> field_S_nT{};  ///< [nT] raw (uncalibrated) field, sensor frame
    double refMagnitude_nT{0.0};         ///< [nT] |B_ref| from the reference model, > 0
    double refSigma_nT{0.0};             ///< [nT] 1σ of |B_ref|, >= 0
    double sensorSigma_nT{0.0};          ///< [nT] 1σ sensor noise per axis (raw frame), >= 0
    double t_unix_s{0.0};                ///< [s] UTC seconds since 1970, used for splitting only
    std::array<double, MAX_HK> hk{};     ///< housekeeping regressors, in their own units
    std::uint8_t hkCount{0};             ///< number of valid entries in hk
};

/// Model kinds (design.md "Calibration models").
enum class ModelKind : std::uint8_t {
    BIAS,  ///< hard iron only: 3 offsets; M is held fixed (identity unless a start set says else)
    DIAG,  ///< the paper's model: 3 diagonal gains + 3 offsets
    SYM,   ///< symmetric M (6) + 3 offsets: scale, non-orthogonality, soft iron
};

/// "bias", "diag" or "sym".
const char* toString(ModelKind kind) noexcept;

/// A model: its kind plus K housekeeping channels whose bias coefficients are also estimated.
struct ModelSpec {
    ModelKind kind{ModelKind::DIAG};
    std::uint8_t hkCount{0};  ///< K <= MAX_HK
};

/// Number of estimated parameters: 3, 6 or 9, plus 3·K.
int paramCount(ModelSpec spec) noexcept;

/// Names of the parameter vector entries, in order. Order: bias [o_x,o_y,o_z]; diag
/// [M11,M22,M33,o_x,o_y,o_z]; sym [M11,M22,M33,M12,M13,M23,o_x,o_y,o_z]; then for each
/// housekeeping channel k: [c<k>_x,c<k>_y,c<k>_z].
std::vector<std::string> paramNames(ModelSpec spec);

using ParamVec = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, MAX_PARAMS, 1>;
using ParamMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, MAX_PARAMS, MAX_PARAMS>;

/// A parameter set in matrix form: B_C = M · (B_M − o − Σ_k c_k h_k).
struct CalibrationParams {
    Eigen::Matrix3d matrix{Eigen::Matrix3d::Identity()};  ///< M, dimensionless
    Eigen::Vector3d offset_nT{Eigen::Vector3d::Zero()};   ///< o [nT], raw sensor frame
    /// c_k as columns [nT per hk unit]; only the first hkCount columns are used.
    Eigen::Matrix<double, 3, static_cast<int>(MAX_HK)> hk_nT_per_unit{
        Eigen::Matrix<double, 3, static_cast<int>(MAX_HK)>::Zero()};
    std::uint8_t hkCount{0};
};

/// Residual statistics of |B_C| − |B_ref| over a data set.
struct ResidualStats {
    std::size_t n{0};
    double mean_nT{0.0};      ///< signed mean
    double mean_abs_nT{0.0};  ///< the paper's "average error" (Table 2)
    double rms_nT{0.0};
    double max_nT{0.0};  ///< max |r|
};

/// Running sums of residuals r = |B_C| − |B_ref| → ResidualStats. One definition of the
/// figures for every caller (residualStats, the NLLS report, the replay's row store), so they
/// agree to the last bit when they see the same residuals in the same order.
struct ResidualAccumulator {
    std::size_t n{0};
    double sum{0.0}, sumAbs{0.0}, sumSq{0.0}, maxAbs{0.0};
    void add(double r) noexcept {
        ++n;
        sum += r;
        sumAbs += std::abs(r);
        sumSq += r * r;
        maxAbs = std::max(maxAbs, std::abs(r));
    }
    ResidualStats stats() const noexcept {
        ResidualStats st;
        st.n = n;
        if (n > 0) {
            const double nn = static_cast<double>(n);
            st.mean_nT = sum / nn;
            st.mean_abs_nT = sumAbs / nn;
            st.rms_nT = std::sqrt(sumSq / nn);
            st.max_nT = maxAbs;
        }
        return st;
    }
};

/// A poorly observed direction of the parameter space.
struct WeakDirection {
    double sigma_nT{0.0};     ///< 1σ of the direction, expressed as field effect in nT
    std::string description;  ///< e.g. "M22 (0.97) + o_y (0.24)": dominant parameters, weights
};

/// A direction of the field-effect-scaled Fisher matrix is undetermined (the data say nothing
/// usable about it, so its σ is not a number to print) when its condition number λ_max/λ is
/// past this: beyond ~1e12 a double-precision solve keeps fewer than 4 significant digits along
/// it, so even its σ is numerical noise.
inline constexpr double UNDETERMINED_CONDITION = 1e12;
/// ... or when its 1σ, as field effect, exceeds this [nT]: 10 µT is a quarter of the LEO field,
/// so a gain's 1σ interval spans its whole plausible range (0.75–1.25) and an offset's is
/// larger than the sensor's typical hard iron.
inline constexpr double UNDETERMINED_SIGMA_NT = 1e4;
/// A parameter is undetermined when its weight in an undetermined unit eigen-direction is at
/// least this (|v_j| ≥ 0.01: a 1e4 nT direction then still puts 100 nT on it).
inline constexpr double UNDETERMINED_WEIGHT = 0.01;

/// Eigen-decomposition of the Fisher matrix in "field effect" units: gain/matrix entries are
/// multiplied by the mean reference magnitude so that every direction is measured in nT.
struct Observability {
    double conditionNumber{0.0};  ///< λ_max / λ_min of the scaled Fisher matrix (inf if singular)
    std::vector<double> sigma_nT;  ///< 1/sqrt(λ) per eigen-direction, ascending λ order reversed
    std::vector<WeakDirection> weak;          ///< directions with sigma above the weak threshold
    std::vector<std::string> weakParameters;  ///< parameters that dominate a weak direction
    /// The weakest (smallest-eigenvalue) direction: unit vector in the names' order, in
    /// field-effect units (matrix entries × mean |B_ref|), sign fixed so its largest entry is
    /// positive; its 1σ in nT (inf when singular). Empty / 0 when there is no Fisher matrix.
    std::vector<double> weakestDirection;
    double weakestSigma_nT{0.0};
    /// Per parameter (names' order): true when it lies in an undetermined direction
    /// (UNDETERMINED_CONDITION, UNDETERMINED_SIGMA_NT, UNDETERMINED_WEIGHT). Its value and σ
    /// are then not estimates: print "undetermined", not the number.
    std::vector<bool> undetermined;
    std::vector<std::string> undeterminedParameters;  ///< the names of those parameters
    std::vector<WeakDirection> undeterminedDirections;
};

/// What every fit returns.
struct FitReport {
    std::string method;  ///< "nlls", "twostep", "rls", "sgd", "sgd-pre", ...
    ModelSpec model{};
    CalibrationParams params{};
    std::vector<std::string> names;  ///< parameter vector names (paramNames)
    Eigen::VectorXd values;          ///< parameter vector in the names' order
    Eigen::MatrixXd covariance;      ///< inverse Fisher × residual variance (names' order)
    Eigen::VectorXd sigma;           ///< 1σ per parameter (sqrt of the covariance diagonal)
    double residualVariance{1.0};    ///< reduced χ² of the training residuals (cov scale)
    Observability observability{};
    ResidualStats train{}, val{}, test{};
    int iterations{0};  ///< LM/GN iterations; for sgd and sgd-pre the epochs run
    /// Parameter updates applied: the SGD steps (mini-batches); for the batch fits the
    /// accepted iterations (= iterations unless the last one was rejected).
    std::uint64_t steps{0};
    /// Factor already applied to sigma (√τ, inflateForCorrelation in uncertainty.hpp); 1 when
    /// the covariance is the white-noise one.
    double sigmaInflation{1.0};
    bool converged{false};
    std::string reason;  ///< why it stopped (always set)
    /// True when parameter i (names' order) is undetermined (Observability::undetermined).
    bool isUndetermined(std::size_t i) const noexcept {
        return i < observability.undetermined.size() && observability.undetermined[i];
    }
    /// True when any parameter is undetermined.
    bool anyUndetermined() const noexcept { return !observability.undeterminedParameters.empty(); }
    /// SGD with SgdConfig::recordLoss only: the mean loss (sgdLoss, nT²) on the training and
    /// validation set (the training set when there is none) after each epoch, index 0 = the
    /// start set. A diverged run ends with the non-finite or exploding epoch. Empty otherwise.
    std::vector<double> lossTrain, lossVal;
};

/// Outcome of one streaming update (hot path: an enum, no message).
enum class UpdateCode : std::uint8_t {
    ACCEPTED,       ///< sample used
    APPLIED,        ///< sample used and a parameter step was applied (SGD batch boundary)
    NON_FINITE,     ///< a field, reference or sigma was NaN/inf; ignored
    BAD_REFERENCE,  ///< |B_ref| <= 0 or no positive variance; ignored
    DEGENERATE,     ///< |B_C| == 0 (no gradient); ignored
};
const char* toString(UpdateCode code) noexcept;

/// Train / validation / test views; val and test may be empty.
struct DataSplit {
    std::span<const Observation> train;
    std::span<const Observation> val;
    std::span<const Observation> test;
};

}  // namespace magcal::calib
