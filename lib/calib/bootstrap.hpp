#pragma once
/// @file bootstrap.hpp
/// @brief A cold start that needs no prior set. The paper's 25 % rule compares |B_C| under the
/// start set with |B_ref|; with no ground set the start set is the identity, and a sensor whose
/// offsets are comparable to the field then has almost every sample rejected. The bootstrap
/// finds a first set from the data alone:
///  1. a closed-form fit that needs no initial guess (TWOSTEP's centred estimate with its centre
///     correction) on every row that passed the physical checks;
///  2. a robust iteration: trim the rows whose r = |B_C| − |B_ref| is more than k robust σ
///     (1.4826·MAD) from the median, refit (Levenberg–Marquardt on the kept rows), until the
///     kept set stops changing — the first set;
///  3. the paper's 25 % rule against the first set, the normal fit (`nlls`) on what passes, a
///     second screening pass (robustOutliers, k·MAD) and the final fit.
/// `checkStartSet` is the decision "does the start set explain the data?". Degenerate data
/// (too few rows, no attitude variation, an implausible first set) is an error naming the
/// figures; weak or undetermined directions of the final fit are warnings naming them.
///
/// Two callers: the replay (all rows at once: `calibrateFromRows`, or `bootstrapFirstSet` and
/// its own screening and fits) and the daemon (`BootstrapWindow`: a bounded window allocated at
/// start-up, e.g. one orbit of samples).

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "calib/nlls.hpp"
#include "calib/types.hpp"
#include "core/result.hpp"

namespace magcal::calib {

struct BootstrapConfig {
    /// The paper's rule: a row is a REFERENCE_MISMATCH when | |B_C| − |B_ref| | exceeds this
    /// fraction of |B_ref| (ScreeningConfig::maxRelativeMismatch).
    double maxRelativeMismatch{0.25};
    /// The start set does not explain the data when more than this fraction of the rows is
    /// beyond the 25 % rule under it (then the bootstrap runs).
    double maxMismatchFraction{0.5};
    /// Rows needed: at least max(minRowsPerParameter · paramCount, paramCount + 1). A first
    /// set from fewer rows is not trusted (10 per parameter: the fit's σ is then ~30 % of the
    /// asymptotic one, enough to screen by).
    int minRowsPerParameter{10};
    /// No attitude variation: the raw field vectors lie on (about) one line when the second
    /// principal spread (√λ₂ of their centred scatter) is below this [nT]. A rotating sensor
    /// spreads them by the field itself (tens of µT); a fixed one only by |B| changing.
    double minSecondSpread_nT{2000.0};
    /// Robust iteration: keep rows within trimK robust σ of the median residual.
    double trimK{3.5};
    int maxRobustIterations{10};
    /// Plausibility of a first set (there is no parent set to bound it against): every
    /// eigenvalue of M within [minGain, maxGain] and every |o| component below maxOffset_nT
    /// (the sensor's range; RM3100 ±800 µT).
    double minGain{0.5};
    double maxGain{2.0};
    double maxOffset_nT{800000.0};
    /// The second screening pass: robustOutliers' k (ScreeningConfig::outlierK); 0 = off.
    double outlierK{5.0};
    NllsConfig nlls{};
    /// Inflate the final fit's covariance by τ of its training residuals
    /// (inflateForCorrelation): the figure the replay reports by default.
    bool correlatedSigma{true};
};

/// Which path produced the set.
enum class StartPath : std::uint8_t {
    START_SET,  ///< the start set explained the data: the paper's 25 % rule against it
    BOOTSTRAP,  ///< no start set, or it did not explain the data: the start-free bootstrap
};
/// "start-set" or "bootstrap".
const char* toString(StartPath path) noexcept;

/// "Does the start set explain the data?"
struct StartSetCheck {
    std::size_t rows{0};
    std::size_t beyond{0};  ///< rows the 25 % rule against the start set rejects
    bool explains{false};   ///< beyond <= maxMismatchFraction · rows (and rows > 0)
};
StartSetCheck checkStartSet(std::span<const Observation> rows, const CalibrationParams& start,
                            const BootstrapConfig& config = {}) noexcept;

/// Steps 1–2: the first set.
struct FirstSet {
    CalibrationParams closedForm;  ///< step 1 (TWOSTEP's centred estimate on all rows)
    CalibrationParams params;      ///< after the robust iteration
    int robustIterations{0};
    std::size_t robustKept{0};   ///< rows kept by the last trim
    double robustSigma_nT{0.0};  ///< 1.4826·MAD of the residuals at the first set
    /// Per parameter (names' order): held at the factory set because a raw field direction
    /// is barely excited (spread below minSecondSpread_nT): the gains of the axes along it
    /// (and, for sym, their soft-iron terms). Empty when none is held. The final fit holds
    /// them too.
    std::vector<bool> held;
    std::vector<std::string> warnings;
};

/// Steps 1–2 on `rows` (every row that passed the physical checks). Errors (DEGENERATE unless
/// said): no rows; fewer than the minimum (names both counts); invalid rows (validateObservations'
/// message, INVALID_ARGUMENT); no attitude variation (names the spreads); a first set that is
/// not plausible (names the eigenvalue or offset and the bound).
Result<FirstSet> bootstrapFirstSet(std::span<const Observation> rows, ModelSpec spec,
                                   const BootstrapConfig& config = {});

/// Everything a report needs about a cold start, and the final fit.
struct ColdStartResult {
    StartPath path{StartPath::BOOTSTRAP};
    std::size_t rows{0};  ///< rows given (all passed the physical checks)
    bool hadStartSet{false};
    std::size_t rejectedByStartSet{0};  ///< rows the 25 % rule against the start set rejects
    std::size_t keptByFirstSet{0};      ///< rows the 25 % rule against the set screened by keeps
    std::size_t keptFinal{0};           ///< rows of the final fit (after the second pass)
    /// Per row of the input: true when the final fit used it.
    std::vector<bool> kept;
    FirstSet first;  ///< the bootstrap's steps 1–2 (path BOOTSTRAP only)
    FitReport fit;   ///< the final fit (nlls), σ inflated by √τ with correlatedSigma
    /// Weak and undetermined directions of the final fit, a first set that explains few rows;
    /// empty when none. Callers print them.
    std::vector<std::string> warnings;
};

/// The whole chain on `rows` (every row that passed the physical checks, in time order):
/// with a `start` set that explains the data (checkStartSet), the 25 % rule against it;
/// otherwise the bootstrap's first set; then the normal fit, the second screening pass and the
/// final fit. Errors as bootstrapFirstSet, and DEGENERATE when too few rows pass a screen.
Result<ColdStartResult> calibrateFromRows(std::span<const Observation> rows, ModelSpec spec,
                                          const CalibrationParams* start = nullptr,
                                          const BootstrapConfig& config = {});

/// The daemon's cold-start window: a bounded buffer of samples, allocated once at
/// construction (capacity configurable, e.g. one orbit); `add` is real-time safe. When full,
/// `add` refuses (the window is one contiguous stretch of time, as the correlation time needs).
class BootstrapWindow {
public:
    /// @param[in] capacity samples kept, >= 1 (clamped)
    explicit BootstrapWindow(std::size_t capacity, ModelSpec spec,
                             const BootstrapConfig& config = {});

    /// Append one sample that passed the physical checks. No allocation. False when full or
    /// when the sample is non-finite (not stored).
    bool add(const Observation& obs) noexcept;
    [[nodiscard]] std::size_t size() const noexcept { return m_size; }
    [[nodiscard]] std::size_t capacity() const noexcept { return m_rows.size(); }
    [[nodiscard]] bool full() const noexcept { return m_size == m_rows.size(); }
    /// Rows needed before run() can succeed (BootstrapConfig::minRowsPerParameter).
    [[nodiscard]] std::size_t minimumRows() const noexcept;
    void clear() noexcept { m_size = 0; }
    /// The stored samples, oldest first.
    [[nodiscard]] std::span<const Observation> rows() const noexcept {
        return {m_rows.data(), m_size};
    }
    /// calibrateFromRows over the window (off the hot path: the fits allocate their reports).
    Result<ColdStartResult> run(const CalibrationParams* start = nullptr) const;

private:
    ModelSpec m_spec;
    BootstrapConfig m_cfg;
    std::vector<Observation> m_rows;
    std::size_t m_size{0};
};

}  // namespace magcal::calib
