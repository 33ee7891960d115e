#pragma once
/// @file sgd.hpp
/// @brief `sgd`: the paper (Abbey & Boland), exactly, in its GD form B_C = G·B_M + b_NN (+ Σ d_k
/// h_k), loss L = 0.5 (S_WMM − S_C)² with its TRUE gradient ∂L/∂θ = (S_C − S_WMM)·∂S_C/∂θ.
/// Mini-batch averaging, shuffling with an injected RNG each epoch, separate gain and bias
/// learning rates, warm or default start, validation checkpoints, grid search, Table 1 presets.
/// `sgd-pre`: the same update with each step divided by a running Fisher diagonal, so one
/// learning rate (dimensionless) serves gains and biases.

#include <cstdint>
#include <random>
#include <vector>

#include "calib/types.hpp"
#include "core/result.hpp"

namespace magcal::calib {

/// Streaming update settings (also the inner loop of the batch fit).
struct SgdStreamConfig {
    double gainLearningRate{1e-12};  ///< [1/nT²] step on G entries per unit gradient
    double biasLearningRate{1e-2};   ///< [-] step on b_NN [nT] per unit gradient [nT]
    double hkLearningRate{1e-2};     ///< step on housekeeping coefficients d_k
    std::uint32_t batchSize{25};     ///< gradients averaged over this many samples, >= 1
    /// sgd-pre: divide each step by the running mean of (∂S_C/∂θ_i)²; gainLearningRate is then
    /// ignored and biasLearningRate is the single dimensionless rate.
    bool preconditioned{false};
    double fisherDecay{0.999};  ///< EMA factor of the Fisher diagonal (sgd-pre)
    /// sgd-pre: precondition with the full running Fisher matrix (natural gradient, a damped
    /// Gauss–Newton step) instead of its diagonal; handles correlated gains and offsets.
    bool fullFisher{false};
    double maxBiasStep_nT{1e4};  ///< per-step clamp on |Δb_NN| components (divergence guard)
    double maxGainStep{0.05};    ///< per-step clamp on |ΔG| entries
};

/// Everything an SgdStream has learned, for an exact checkpoint and restore (the daemon's
/// estimator blob): restore(state()) continues bit-for-bit as if never interrupted. Fixed-max
/// Eigen types: copying it does not allocate. Defined in stream_state.cpp.
struct SgdStreamState {
    Eigen::Matrix3d gain{Eigen::Matrix3d::Identity()};  ///< G (GD form)
    Eigen::Vector3d bnn{Eigen::Vector3d::Zero()};       ///< b_NN [nT]
    Eigen::Matrix<double, 3, static_cast<int>(MAX_HK)> d{
        Eigen::Matrix<double, 3, static_cast<int>(MAX_HK)>::Zero()};  ///< d_k
    Eigen::Matrix3d baseGain{Eigen::Matrix3d::Identity()};            ///< bias model: fixed G
    ParamVec gradSum;     ///< gradient sum of the open batch
    ParamVec fisherDiag;  ///< running Fisher diagonal (sgd-pre)
    ParamMat fisher;      ///< running full Fisher (sgd-pre, fullFisher)
    std::uint32_t inBatch{0};
    std::uint64_t samples{0};
    std::uint64_t steps{0};
    std::uint64_t fisherCount{0};
};

/// One-sample-at-a-time SGD with bounded memory (the daemon's online estimator). No allocation
/// in update(); all state is fixed-size.
class SgdStream {
public:
    SgdStream(ModelSpec spec, const SgdStreamConfig& config,
              const CalibrationParams& start = CalibrationParams{});

    /// Accumulate one sample's gradient; applies the averaged step when the batch is full.
    UpdateCode update(const Observation& obs) noexcept;
    /// Apply a partial batch now (end of an epoch). Returns true when a step was applied.
    bool flush() noexcept;
    /// Current parameters in matrix form (no allocation).
    CalibrationParams params() const noexcept;
    void reset(const CalibrationParams& start) noexcept;
    /// Change the learning rates (schedules); keeps the state.
    void setLearningRates(double gainLr, double biasLr, double hkLr) noexcept;

    std::uint64_t samples() const noexcept { return m_samples; }
    std::uint64_t steps() const noexcept { return m_steps; }

    /// The whole learned state (parameters, Fisher, open batch, counters). No allocation.
    SgdStreamState state() const noexcept;
    /// Continue from a saved state. False (state unchanged) when its vector sizes do not match
    /// this stream's model (paramCount) or a value is non-finite.
    bool restore(const SgdStreamState& s) noexcept;

private:
    void applyStep() noexcept;
    ModelSpec m_spec;
    SgdStreamConfig m_cfg;
    Eigen::Matrix3d m_gain;                                  ///< G (GD form)
    Eigen::Vector3d m_bnn;                                   ///< b_NN
    Eigen::Matrix<double, 3, static_cast<int>(MAX_HK)> m_d;  ///< d_k = −G c_k
    Eigen::Matrix3d m_baseGain;                              ///< bias model: G held fixed
    ParamVec m_gradSum;
    ParamVec m_fisherDiag;
    ParamMat m_fisher;
    std::uint32_t m_inBatch{0};
    std::uint64_t m_samples{0};
    std::uint64_t m_steps{0};
    std::uint64_t m_fisherCount{0};
};

enum class SgdStart : std::uint8_t { DEFAULT, WARM };

/// Batch (epoch) SGD settings.
struct SgdConfig {
    SgdStreamConfig stream{};
    std::uint32_t epochs{100};
    SgdStart start{SgdStart::DEFAULT};  ///< WARM uses the start set passed to fitSgd
    bool shuffle{true};
    double lrDecay{0.0};  ///< learning rates × 1/(1 + lrDecay·epoch); 0 = constant (the paper)
    /// Polyak–Ruppert averaging of the iterates over the last `averageEpochs` epochs (0 = off,
    /// the paper). The averaged set competes for the checkpoint like any other.
    std::uint32_t averageEpochs{0};
    const char* name{"sgd"};
    /// Record the loss of every epoch in FitReport::lossTrain / lossVal (epoch 0 = the start
    /// set), for loss plots without re-running the epochs. Off by default: the training loss
    /// costs one extra pass over the training set per epoch. Does not change the fit.
    bool recordLoss{false};
};

/// The paper's Table 1 settings, in nT units.
SgdConfig sgdPresetB25S0() noexcept;  ///< gain LR 1e-12, bias LR 1e-2, batch 25, default start
SgdConfig sgdPresetB1SB() noexcept;   ///< gain LR 1e-11, bias LR 1e-2, batch 1, warm start
/// Preconditioned settings (sgd-pre): one rate, decay and averaging.
SgdConfig sgdPresetPre() noexcept;

/// Epoch SGD with validation checkpointing: the returned set is the one with the lowest
/// validation loss (mean 0.5 r² over split.val, or split.train when val is empty), the start
/// set included, so it is never worse on validation than the start.
/// @param rng injected, seeded generator used for shuffling.
/// @param start warm-start set (required when config.start == WARM).
Result<FitReport> fitSgd(const DataSplit& split, ModelSpec spec, const SgdConfig& config,
                         std::mt19937_64& rng, const CalibrationParams* start = nullptr);

/// Hyper-parameter grid (Table 1): every combination is trained; the lowest validation loss wins.
struct SgdGrid {
    std::vector<double> gainLearningRates{1e-13, 1e-12, 1e-11, 1e-10};
    std::vector<double> biasLearningRates{1e-3, 1e-2, 1e-1};
    std::vector<std::uint32_t> batchSizes{1, 25};
};
struct SgdGridResult {
    SgdConfig best;
    FitReport report;  ///< the best combination's fit
    double bestValidationLoss{0.0};
    std::size_t combinations{0};
};
Result<SgdGridResult> gridSearchSgd(const DataSplit& split, ModelSpec spec, const SgdConfig& base,
                                    const SgdGrid& grid, std::mt19937_64& rng,
                                    const CalibrationParams* start = nullptr);

/// Mean 0.5·(|B_ref| − |B_C|)² over data (the paper's loss); 0 for empty data.
double sgdLoss(std::span<const Observation> data, const CalibrationParams& params) noexcept;

}  // namespace magcal::calib
