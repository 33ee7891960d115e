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

/// A data set produced in blocks instead of held as one span: a caller with a compact store
/// of many samples (the replay: 1M rows) builds Observations a block at a time, into a buffer
/// that stays in cache, instead of materialising 128 bytes per sample for the whole set.
class ObservationSource {
public:
    virtual ~ObservationSource() = default;
    /// Number of observations.
    [[nodiscard]] virtual std::size_t size() const noexcept = 0;
    /// Writes observations [first, first + out.size()) into out; first + out.size() <= size().
    /// hk entries from each observation's hkCount on need not be written (they are unused).
    virtual void fill(std::size_t first, std::span<Observation> out) const noexcept = 0;
};

/// A split of sources; val and test may be null (empty).
struct SourceSplit {
    const ObservationSource* train{nullptr};
    const ObservationSource* val{nullptr};
    const ObservationSource* test{nullptr};
};

/// `fitNlls` over sources: the same start, iterations and report (the same sums in the same
/// order, tested against the span version) with each pass streaming the data in blocks.
Result<FitReport> fitNlls(const SourceSplit& split, ModelSpec spec, const NllsConfig& config = {},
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

/// The weighted normal equations at `params`: A = Σ w JᵀJ/σ², g = Σ w J r/σ² and the cost
/// (½Σe², or Huber's) — what each LM iteration accumulates. Exposed for tests: models without
/// housekeeping terms take a fixed-size path, `generic` forces the any-model one (through
/// `linearise`), and the two must agree.
struct NormalEquations {
    ParamMat a;
    ParamVec g;
    double cost{0.0};
    bool finite{true};
};
NormalEquations normalEquations(std::span<const Observation> data, ModelSpec spec,
                                const CalibrationParams& params, ResidualForm form,
                                double huberK = 0.0, bool generic = false);
/// The same over a source (the fixed-size path for models without hk terms). With
/// ResidualForm::MAGNITUDE and no Huber weight, `a` is the Fisher matrix of fisherInformation.
/// `stats`, when given, receives residualStats(data, params) from the same pass.
NormalEquations normalEquations(const ObservationSource& data, ModelSpec spec,
                                const CalibrationParams& params, ResidualForm form,
                                double huberK = 0.0, ResidualStats* stats = nullptr);

}  // namespace magcal::calib
