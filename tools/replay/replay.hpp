#pragma once
/// @file replay.hpp
/// @brief `magcal replay`: the paper's ground workflow on a telemetry CSV, end to end.
///
/// read → optional uncalibrate → reference (position → ITRS → geodetic → field model chosen by
/// date → |B_ref|, σ_ref) → screen (a count per reason) → split → fit the requested methods →
/// compare with the default set (identity), the existing set (the `--uncalibrate` set) and the
/// `--compare` sets → report (Markdown, JSON) and plots. See tools/replay/README.md.
///
/// This library lives in tools/ because it reads and writes files, runs gnuplot and uses
/// threads (reference evaluation and fitting on up to `threads` cores), none of which lib/ may.

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <iterator>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "calib/bootstrap.hpp"
#include "calib/nlls.hpp"
#include "calib/screening.hpp"
#include "calib/segments.hpp"
#include "calib/types.hpp"
#include "core/result.hpp"

namespace magcal::replay {

/// Everything `magcal replay` takes (interfaces.md, plus documented extensions).
struct ReplayOptions {
    std::filesystem::path file;                      ///< telemetry CSV
    std::string magUnit{"nT"};                       ///< --mag-unit nT|uT|mG|G|T
    std::optional<std::string> uncalibrate;          ///< --uncalibrate SET (the existing set)
    std::string split{"random:0.7,0.1,0.2,seed=1"};  ///< --split
    std::string methods{"sgd-b25s0,sgd-b1sb,nlls"};  ///< --methods LIST
    std::string model{"diag"};                       ///< --model bias|diag|sym
    std::vector<std::string> hk;                     ///< --hk COL,... (regressor columns)
    std::vector<std::string> compare;                ///< --compare NAME=SET (repeatable)
    bool payloadFilter{true};                        ///< false with --no-payload-filter
    std::filesystem::path json;                      ///< --json OUT.json (empty: none)
    std::filesystem::path plots;                     ///< --plots DIR (empty: none)
    bool strict{false};                              ///< --strict: a bad row is fatal
    std::string fieldModel{"auto"};                  ///< --field-model auto|NAME
    std::vector<std::filesystem::path> modelDirs;    ///< --model-dir DIR
    double sensorSigma_nT{15.0};                     ///< --sensor-sigma (RM3100: 15 nT RMS)
    double refSigma_nT{-1.0};                        ///< --ref-sigma; < 0: the model's figure
    double outlierK{5.0};                            ///< --outlier-k (0 = off)
    /// Second screening pass with a first NLLS fit (k = outlierK); false: --no-residual-screen.
    bool residualScreen{true};
    /// --truth FILE: the simulator's truth JSON (magcal simulate --truth); its per-sample
    /// truth field gives the empirical floor. Empty: FILE's sibling STEM.truth.json if present.
    std::filesystem::path truth;
    unsigned threads{2};    ///< --threads (reference and fits)
    std::uint64_t seed{1};  ///< --seed (SGD shuffling)
    bool progress{false};   ///< progress on stderr (TTY only)
    /// Inflate each fit's 1 sigma by sqrt(tau), tau the autocorrelation time of its training
    /// residuals (correlated reference error); false (--white-sigma) keeps the library sigma.
    bool correlatedSigma{true};
    /// --segments: also cut the accepted rows (every split, in time order) where the
    /// best-fitting calibration changes (calib::segmentRecording) and fit each segment.
    bool segments{false};
};

/// Row::reason of a sample removed by the second, fitted-set screening pass (a replay code
/// after the calib::RejectReason values; reported as RESIDUAL_OUTLIER).
inline constexpr std::uint8_t RESIDUAL_OUTLIER_REASON =
    static_cast<std::uint8_t>(calib::REJECT_REASON_COUNT);

/// A reference-evaluated telemetry row (what screening and the plots need). Kept compact
/// (48 bytes): 1M rows are 48 MB; the --hk values are in ReplayResult::hkValues. σ of |B_ref|
/// is a figure per model (ReplayResult::refSigma_nT(row)), not stored per row.
struct Row {
    double t_unix_s{0.0};
    std::array<double, 3> mag_nT{};  ///< raw (after --uncalibrate) field, sensor frame [nT]
    double ref_nT{0.0};              ///< |B_ref| [nT]; 0 when the reference failed
    std::uint32_t line{0};           ///< CSV line number (a file of more lines is refused)
    std::uint8_t reason{0};          ///< calib::RejectReason, or RESIDUAL_OUTLIER_REASON
    std::uint8_t model{0};           ///< index into ReplayResult::modelNames
};
static_assert(sizeof(Row) == 48, "Row is kept at 48 bytes (1M rows: 48 MB)");

/// One compared parameter set and its figures.
struct SetResult {
    std::string name;    ///< "default", "existing", a --compare name, or a method name
    std::string origin;  ///< "default", "existing", "compare" or "fit"
    calib::ModelSpec model{};
    calib::CalibrationParams params{};
    bool hasSigma{false};
    double sigmaInflation{1.0};  ///< factor applied to the library's σ (correlated residuals)
    std::optional<calib::FitReport> fit;  ///< fitted sets only
    calib::ResidualStats train{}, val{}, test{};
    calib::Observability observability{};
    std::vector<double> lossTrain, lossVal;  ///< SGD loss per epoch (epoch 0 = start); plots only
    std::string error;                       ///< a fit that failed: why (the set is then absent)
};

struct AnglePair {
    std::string a, b;
    double mean_deg{0.0}, max_deg{0.0}, std_deg{0.0};
    std::size_t n{0};
};

struct ReplayResult;

/// The cold-start decision (coldstart.hpp): which path produced the set the screen calibrated
/// with, and the counts the reports print.
struct StartReport {
    std::string startSet{"identity"};  ///< "existing" (--uncalibrate) or "identity"
    calib::StartPath path{calib::StartPath::START_SET};
    std::uint64_t rows{0};  ///< rows that passed the physical checks (the rows checked)
    /// Of those, the rows the paper's 25 % rule against the start set alone rejects.
    std::uint64_t rejectedByStartSet{0};
    /// Bootstrap path: the rows the 25 % rule against the first set rejects (the
    /// REFERENCE_MISMATCH count of the report); the start-set path: = rejectedByStartSet.
    std::uint64_t rejectedByScreenSet{0};
    std::uint64_t bootstrapRows{0};  ///< rows the first set was fitted on (bootstrap path)
    calib::FirstSet first;           ///< the bootstrap's steps 1-2 (bootstrap path only)
    /// Parameters the bootstrap held at the factory set (a barely excited raw direction).
    std::vector<std::string> heldParameters;
};

/// The observations of a list of rows of a ReplayResult, built on demand from its compact
/// rows (calib::Observation is 128 bytes; 1M of them per split were ~15 % of a 1M-row replay,
/// mostly in first-touch page faults). A calib::ObservationSource, so NLLS reads it in blocks;
/// `materialise()` gives a vector for the estimators that take spans. A view: it borrows the
/// result's buffers and must not outlive the result or a change of its rows.
class ObservationRows final : public calib::ObservationSource {
public:
    ObservationRows(const ReplayResult& r, std::span<const std::size_t> rows) noexcept
        : m_r(&r), m_rows(rows) {}

    [[nodiscard]] std::size_t size() const noexcept override { return m_rows.size(); }
    [[nodiscard]] bool empty() const noexcept { return m_rows.empty(); }
    /// The observation of the i-th row of the list.
    [[nodiscard]] calib::Observation operator[](std::size_t i) const noexcept;
    [[nodiscard]] calib::Observation front() const noexcept { return (*this)[0]; }
    [[nodiscard]] calib::Observation back() const noexcept { return (*this)[size() - 1]; }
    void fill(std::size_t first, std::span<calib::Observation> out) const noexcept override;
    /// All of them as a vector (for the span-taking estimators and the plots).
    [[nodiscard]] std::vector<calib::Observation> materialise() const;
    /// Indices into ReplayResult::data.
    [[nodiscard]] std::span<const std::size_t> rows() const noexcept { return m_rows; }
    /// The result whose rows these are.
    [[nodiscard]] const ReplayResult& result() const noexcept { return *m_r; }

    class Iterator {
    public:
        using iterator_category = std::forward_iterator_tag;
        using value_type = calib::Observation;
        using difference_type = std::ptrdiff_t;
        using pointer = void;
        using reference = calib::Observation;
        Iterator() noexcept = default;
        Iterator(const ObservationRows* v, std::size_t i) noexcept : m_v(v), m_i(i) {}
        calib::Observation operator*() const noexcept { return (*m_v)[m_i]; }
        Iterator& operator++() noexcept {
            ++m_i;
            return *this;
        }
        Iterator operator++(int) noexcept {
            Iterator t = *this;
            ++m_i;
            return t;
        }
        bool operator==(const Iterator& o) const noexcept { return m_i == o.m_i; }

    private:
        const ObservationRows* m_v{nullptr};
        std::size_t m_i{0};
    };
    [[nodiscard]] Iterator begin() const noexcept { return {this, 0}; }
    [[nodiscard]] Iterator end() const noexcept { return {this, size()}; }

private:
    const ReplayResult* m_r;
    std::span<const std::size_t> m_rows;
};

/// The whole replay, ready for the reports.
struct ReplayResult {
    ReplayOptions options;
    std::uint64_t rows{0};         ///< good rows read
    std::uint64_t skippedRows{0};  ///< malformed rows skipped (non-strict)
    std::vector<std::string> skippedMessages;
    std::uint64_t accepted{0};
    std::vector<std::string> modelNames;  ///< reference models used, oldest first
    std::vector<double> modelSigma_nT;    ///< σ of |B_ref| per model (--ref-sigma or its figure)
    /// σ of the row's |B_ref| [nT]: its model's figure; 0 when the reference failed.
    [[nodiscard]] double refSigma_nT(const Row& row) const noexcept {
        return row.ref_nT > 0.0 && row.model < modelSigma_nT.size() ? modelSigma_nT[row.model]
                                                                    : 0.0;
    }
    std::vector<std::uint64_t> rejects;  ///< count per calib::RejectReason
    std::string splitKind;
    std::vector<Row> data;                  ///< every row, in time order
    std::vector<double> hkValues;           ///< --hk values, hkNames.size() per row, row-major
    std::vector<std::size_t> testRows;      ///< index into data of each test sample, in time order
    std::vector<std::size_t> trainValRows;  ///< index into data of train then val, each in order
    std::size_t trainCount{0};              ///< how many of trainValRows are train
    /// The accepted samples of each split, in time order, as observations (views of the rows).
    [[nodiscard]] ObservationRows train() const noexcept {
        return {*this, std::span<const std::size_t>(trainValRows).first(trainCount)};
    }
    [[nodiscard]] ObservationRows val() const noexcept {
        return {*this, std::span<const std::size_t>(trainValRows).subspan(trainCount)};
    }
    [[nodiscard]] ObservationRows test() const noexcept { return {*this, testRows}; }
    std::uint64_t residualOutliers{0};  ///< rows removed by the second (fitted-set) pass
    double residualLimit_nT{
        0.0};  ///< k·1.4826·MAD of that pass [nT] (a sample's own k·σ_r may be wider)
    double floor_nT{0.0};  ///< nominal floor sqrt(σ_s² + σ_ref²), σ_ref the model's figure
    /// Empirical floor from a simulation's truth (0: no truth file): sqrt(σ_sensor² +
    /// RMS(|B_true| − |B_ref|)²) over the test samples (training when there is no test),
    /// σ_sensor² = σ_noise² + quantum²/12, B_ref as this replay evaluated it.
    double floorEmpirical_nT{0.0};
    double truthRefErrorRms_nT{0.0};  ///< RMS(|B_true| − |B_ref|) [nT]
    double truthSensor_nT{0.0};       ///< sensor part [nT]
    std::size_t truthSamples{0};      ///< samples matched in the truth file
    std::string truthFile;            ///< the truth JSON used
    double sensorSigma_nT{0.0};
    double refSigmaRms_nT{0.0};
    std::vector<std::string> hkNames;
    std::vector<SetResult> sets;  ///< default, existing, compares, then fits in --methods order
    std::string baseline;         ///< the set the improvements and angles are measured against
    std::vector<AnglePair> angles;
    std::vector<std::string> warnings;  ///< observability and data warnings
    StartReport start;                  ///< the cold-start decision (coldstart.hpp)
    double readSeconds{0.0}, referenceSeconds{0.0}, fitSeconds{0.0};
    /// --segments: the segmentation of the accepted rows (Segment::begin/end and
    /// ChangePoint::index count accepted rows in time order); empty with segmentsError set
    /// when it failed.
    std::optional<calib::Segmentation> segmentation;
    std::string segmentsError;
};

/// The calib::Observation of row `row` (field, reference, sigmas, time, --hk values).
calib::Observation makeObservation(const ReplayResult& r, std::size_t row, double sensorSigma_nT);

/// Progress callback: stage name, items done, items total (0 = unknown).
using Progress = std::function<void(const char* stage, std::uint64_t done, std::uint64_t total)>;

/// Checks the option strings (unit, model, methods, split, sets) without reading any file.
/// A failure is a usage error (exit 2).
Result<void> checkOptions(const ReplayOptions& opts);

/// Runs the pipeline (no output files). Errors name the bad value, file and line.
Result<ReplayResult> runPipeline(const ReplayOptions& opts, const Progress& progress = {});

/// The truth JSON for `opts`: --truth, else FILE's sibling STEM.truth.json when it exists,
/// else empty.
std::filesystem::path truthFileFor(const ReplayOptions& opts);

/// Reads a truth JSON of magcal simulate (and its field_csv) and fills r's empirical floor.
Result<void> applyTruth(ReplayResult& r, const std::filesystem::path& truthJson);

/// The Markdown report (stdout of `magcal replay`).
std::string markdownReport(const ReplayResult& r);

/// The interfaces.md JSON document, serialised (2-space indent).
std::string jsonReport(const ReplayResult& r);

/// Writes `text` to `path` through `path.tmp.PID` and a rename, so a failure leaves nothing.
Result<void> writeFileAtomic(const std::filesystem::path& path, const std::string& text);

/// Writes the PNG plots into `dir` (created if missing) through gnuplot. Returns the files.
Result<std::vector<std::filesystem::path>> writePlots(const ReplayResult& r,
                                                      const std::filesystem::path& dir);

/// The whole command: pipeline, Markdown to `out`, JSON, plots, messages to `err`.
/// @return 0 success, 1 bad input (message on `err`), 2 usage error
int runReplay(const ReplayOptions& opts, std::FILE* out, std::FILE* err);

}  // namespace magcal::replay
