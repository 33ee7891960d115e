#pragma once
/// @file fit.hpp
/// @brief The replay's fit unit: the second, fitted-set screening pass and the fits of
/// `--methods` (spread over threads), with each fit's σ inflated for correlated residuals.
/// Internal to magcal_replay.
///
/// A new method is a name in `knownMethods()` and a branch in fit.cpp's `runMethod`; the
/// option parser, the report and the JSON take it from there.

#include <cstdint>
#include <string>
#include <vector>

#include "calib/types.hpp"
#include "core/result.hpp"
#include "replay/replay.hpp"

namespace magcal::replay {

/// The method names `--methods` accepts (besides `all`), in the order `all` expands to.
const std::vector<std::string>& knownMethods();

/// The integrated autocorrelation time τ = 1 + 2 Σ ρ_k of the residuals of `p` over `data`
/// (in time order), summed until ρ falls below 0.05 (at most 2000 lags, n/4). 1 for fewer
/// than 20 samples or zero variance.
double correlationTime(const ObservationRows& data, const calib::CalibrationParams& p);

/// Removes from train, val and test (res.trainValRows, trainCount, testRows) the samples
/// whose residual with `fitted` is more than k robust sigmas from the median of all of them
/// (the robust sigma 1.4826·MAD, floored at the sample's sqrt(σ_ref² + σ_s²) and at
/// `minSigma_nT`), marks them RESIDUAL_OUTLIER_REASON and sets res.residualLimit_nT.
/// @return how many were removed (0 with fewer than 8 samples)
std::uint64_t residualScreen(ReplayResult& res, const calib::CalibrationParams& fitted, double k,
                             double minSigma_nT);

/// The second screening pass: NLLS on a strided subsample (≤ 100k) of the training part,
/// then residualScreen with k = opts.outlierK. A failed first fit is a warning (no pass).
/// @return INVALID_ARGUMENT naming the file when too few training samples are left
Result<void> screenResiduals(ReplayResult& res, const ReplayOptions& opts,
                             const calib::ModelSpec& spec);

/// What every fit shares.
struct FitContext {
    calib::ModelSpec spec{};
    const calib::CalibrationParams* warm{nullptr};  ///< sgd-b1sb's start (null: identity)
    std::uint64_t seed{1};       ///< --seed; each method's generator is seed ^ hash(name)
    bool recordLoss{false};      ///< SGD loss per epoch (for the plots)
    bool correlatedSigma{true};  ///< inflate σ by sqrt(τ) of the training residuals
    unsigned threads{1};         ///< workers (at most one per method)
};

/// Fits `methods` (names of knownMethods() other than "default") on the splits of `res`.
/// The result of each method depends on its name and the seed only, not on the thread count.
/// @return one SetResult per method, in order; a failed fit has `error` set
std::vector<SetResult> fitMethods(const ReplayResult& res, const std::vector<std::string>& methods,
                                  const FitContext& ctx);

}  // namespace magcal::replay
