// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file policy.hpp
/// @brief The online-calibration operations logic of magcald: parameter bounds, the
/// activation policy (auto / manual / frozen) with held-out validation, automatic rollback, the
/// observability gate, the operator commands with idempotency, and the on-orbit A/B comparison.
///
/// Pure logic: no DDS, threads, clocks or I/O. Sample time comes in with the sample; persistence
/// and publication are requested through events (`popEvent`) that the daemon executes. The
/// per-sample call `onSample` allocates nothing; commands and setters are control-path calls and
/// may allocate. Single-threaded: the daemon calls everything from one thread (or serialises).
///
/// Commands are assumed authenticated: unauthorised senders are stopped by DDS Security at the
/// transport (the operator identity's permissions), before a Command reaches `handle`.
///
/// The enums below have the numeric values of the idl/magcal.idl enums of the same name, so the
/// DDS mapping is a static_cast in both directions.

#include <array>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <string>
#include <string_view>
#include <vector>

#include "calib/change_detector.hpp"
#include "calib/metrics.hpp"
#include "calib/types.hpp"

namespace magcal::policy {

/// = idl Mode.
enum class Mode : std::uint32_t { AUTO = 0, MANUAL = 1, FROZEN = 2 };
/// = idl CommandKind.
enum class CommandKind : std::uint32_t {
    SET_MODE = 0,
    LOAD = 1,
    ACTIVATE = 2,
    REVERT = 3,
    RESET = 4,
    COMPARE = 5,
    SAVE = 6
};
/// = idl RevertTarget.
enum class RevertTarget : std::uint32_t { PREVIOUS = 0, GROUND = 1, FACTORY = 2 };
/// = idl AckReason.
enum class AckReason : std::uint32_t {
    OK = 0,
    DUPLICATE = 1,
    BAD_ARGUMENT = 2,
    OUT_OF_BOUNDS = 3,
    WRONG_MODE = 4,
    NO_SUCH_SET = 5,
    BUSY = 6,
    UNKNOWN_SENSOR = 7,
    UNSUPPORTED = 8,
    INTERNAL = 9
};
/// = idl ParamOrigin (and daemon::ParamOrigin of the state store).
enum class Origin : std::uint32_t {
    UNKNOWN = 0,
    FACTORY = 1,
    GROUND = 2,
    LEARNED = 3,
    RESTORED = 4
};
/// = idl CompareState for values 0..3. WAITING_FOR_NODE (the test is armed and waits for the
/// first ascending node) has no IDL value yet: publish it as COMPARE_RUNNING_A with 0 orbits done.
enum class CompareState : std::uint32_t {
    IDLE = 0,
    RUNNING_A = 1,
    RUNNING_B = 2,
    DONE = 3,
    WAITING_FOR_NODE = 4
};

const char* toString(Mode m) noexcept;         ///< "auto" | "manual" | "frozen"
const char* toString(CommandKind k) noexcept;  ///< interfaces.md spelling, e.g. "set-mode"
const char* toString(AckReason r) noexcept;    ///< e.g. "OUT_OF_BOUNDS"

/// Fixed-capacity NUL-terminated text (= idl ACK_MESSAGE_CAPACITY), so hot-path events carry a
/// message without allocating.
using Text = std::array<char, 96>;
inline std::string_view view(const Text& t) noexcept {
    return std::string_view(t.data());
}

/// Bounds on every parameter (config `[policy]`). A set outside them is refused, learned or
/// uploaded. Matrix form B_C = M·(B_M − o − Σ c_k h_k): "gain" = diagonal of M.
struct Bounds {
    double gainMin{0.5};                  ///< [-] lower bound on M11, M22, M33
    double gainMax{2.0};                  ///< [-] upper bound on M11, M22, M33
    double offDiagMax{0.2};               ///< [-] bound on |M_ij|, i != j
    double offsetMax_nT{200'000.0};       ///< [nT] bound on |o_i| (200 µT)
    double hkCoeffMax_nT{100'000.0};      ///< [nT per unit] bound on |c_k,i|
    double maxGainChange{0.2};            ///< [-] largest change of any M entry per activation
    double maxOffsetChange_nT{20'000.0};  ///< [nT] largest change of any o_i per activation
};

/// Outcome of a bounds check. `ok` false: `param` names the entry ("M22", "o_x", "c0_y"), `value`
/// its value (or its change), `bound` the limit, and `message` says it in one line.
struct BoundsCheck {
    bool ok{true};
    bool nonFinite{false};  ///< a NaN/inf entry (reported as BAD_ARGUMENT, not OUT_OF_BOUNDS)
    bool change{false};     ///< the per-activation change bound was exceeded
    std::array<char, 8> param{};
    double value{0.0};
    double bound{0.0};
    Text message{};
};

/// Check absolute bounds, and the change bound against `from` when it is not null. No allocation.
BoundsCheck checkBounds(const calib::CalibrationParams& set, const Bounds& bounds,
                        const calib::CalibrationParams* from = nullptr) noexcept;

/// Absolute bounds of a first set: a set with no parent to bound its change against (the
/// daemon's cold start, with no persisted and no ground set). Config `[policy]` first_set_*.
struct FirstSetBounds {
    double gainMin{0.5};             ///< [-] lower bound on M11, M22, M33
    double gainMax{2.0};             ///< [-] upper bound on M11, M22, M33
    double offsetMax_nT{800'000.0};  ///< [nT] bound on |o_i|: the sensor's range (RM3100 ±800 µT)
};

/// Check a first set: diagonal gains within [first.gainMin, first.gainMax] and every |o_i| within
/// first.offsetMax_nT (messages name `first_set_gain_min`, ...), then the other absolute bounds
/// of `bounds` (finiteness, off-diagonal, hk terms); no change bound. No allocation.
BoundsCheck checkFirstSetBounds(const calib::CalibrationParams& set, const FirstSetBounds& first,
                                const Bounds& bounds) noexcept;

/// Policy configuration. Keys that exist in `[policy]` / `[calibration]` are marked (key); the
/// others are new keys, listed in daemon/policy/README.md with unit, range and default.
struct PolicyConfig {
    Mode mode{Mode::AUTO};           ///< (policy.mode)
    Bounds bounds{};                 ///< (policy.gain_min ... max_offset_change_nT)
    FirstSetBounds firstSet{};       ///< (policy.first_set_*) a set without a parent (cold start)
    std::uint32_t holdoutEvery{10};  ///< (calibration.holdout_every) every k-th accepted
    std::uint32_t minValidationSamples{200};  ///< (policy.min_validation_samples) window size
    double minImprovement{0.05};  ///< [-] challenger RMS must be below (1 − this)·active RMS
    double rollbackMargin{0.1};   ///< (policy.rollback_margin) rollback if RMS > (1+m)·previous
    /// Held-out samples watched after an activation (0 = minValidationSamples). Rollback happens
    /// at the latest after rollbackWindow·holdoutEvery accepted samples.
    std::uint32_t rollbackWindow{0};
    double maxConditionNumber{1e4};      ///< (policy.max_condition_number) observability gate
    bool requireObservability{true};     ///< no learned activation before an observability report
    std::uint32_t maxCompareOrbits{16};  ///< [orbits] largest N of `compare`
    double compareOrbitTimeout_s{10'800.0};  ///< [s] abort a comparison without orbit input
    std::uint32_t sensorId{0};               ///< commands for another sensor are UNKNOWN_SENSOR
    std::size_t commandHistoryLen{256};      ///< command ids remembered for idempotency
    std::size_t historyLen{16};              ///< previously active sets kept (revert previous)
    /// v_B = dcmBodySensor · v_S: the sensor's mounting, to compare the sun (body frame) with the
    /// calibrated field (sensor frame).
    Eigen::Matrix3d dcmBodySensor{Eigen::Matrix3d::Identity()};
    /// (policy.change_settle_s) [s] auto mode, after a detected change: the first validation
    /// window starts this long after the detection, so that its challenger is a set the
    /// estimators re-learned from samples after the change, not the old one.
    double changeSettle_s{900.0};
    /// The daemon's model as idl ModelKind (1 bias, 2 diag, 3 sym; 0 = not checked): a ground
    /// set (load, compare) must declare a model no richer than this and have its structure.
    std::uint32_t modelKind{0};
    /// The configured hk channels (idl HkChannel), in term order: a ground set's hk terms must
    /// name these, in this order (a term of another channel would scale the wrong regressor).
    std::vector<std::uint32_t> hkChannels;
};

/// What a command's set declared beside its numbers (the IDL ParamSet's model and hk channel
/// of each term). `declared` false (sets made in-process): nothing to check.
struct SetDeclaration {
    bool declared{false};
    std::uint32_t model{0};                     ///< idl ModelKind; 0 = MODEL_UNKNOWN
    std::array<std::uint32_t, 4> hkChannels{};  ///< idl HkChannel per IDL term slot (0 = NONE)
};

/// = idl EstimatorKind: the estimator that produced a set.
enum class Estimator : std::uint32_t {
    NONE = 0,  ///< not estimated (factory, ground upload)
    SGD = 1,
    SGD_PRE = 2,
    NLLS = 3,
    TWOSTEP = 4,
    RLS = 5,
    EKF = 6
};
const char* toString(Estimator e) noexcept;  ///< "none" | "sgd" | "sgd-pre" | ... | "rls" | "ekf"

/// What a learned set carries about its own quality (magcal/params): fixed size, so a set is
/// copied on the hot path without allocating. The daemon fills it off the hot path, at the set's
/// final point on its training window (calib::TrainingWindow::report: inverse Fisher × reduced
/// χ² × τ), and attaches it to the policy's copy (Policy::attachQuality).
struct SetQuality {
    bool known{false};  ///< σ, covariance, condition number and statistics are filled
    Estimator estimator{Estimator::NONE};
    calib::ModelSpec spec{};           ///< the model the vectors below are in (names' order)
    calib::ParamVec sigma;             ///< 1σ per parameter (√τ inflated)
    calib::ParamMat covariance;        ///< parameter covariance (names' order)
    std::uint64_t undetermined{0};     ///< bit i: parameter i is undetermined (σ not a number)
    double conditionNumber{0.0};       ///< of the field-effect-scaled Fisher matrix
    calib::ParamVec weakestDirection;  ///< unit vector, names' order (field-effect units)
    double sigmaInflation{1.0};        ///< the √τ factor already in sigma
    calib::ResidualStats train{}, val{};
    double trainStart_unix_s{0.0}, trainEnd_unix_s{0.0};  ///< [s] the window judged
    std::uint64_t steps{0};   ///< parameter updates (SGD steps, RLS samples)
    std::uint32_t epochs{0};  ///< passes over the data (streaming: 0)
    /// Held-out samples behind VersionedSet::validationRms_nT (the policy's window; 0: none)
    std::uint32_t heldOutSamples{0};
};

/// A parameter set with its identity. Versions come from one counter and strictly increase:
/// every activation (also a revert or rollback) gives the active set a new version, whose
/// parentVersion is the set it came from.
struct VersionedSet {
    std::uint64_t version{0};
    std::uint64_t parentVersion{0};
    Origin origin{Origin::UNKNOWN};
    calib::CalibrationParams params{};
    double created_unix_s{0.0};    ///< [s] when the set was made (learned, loaded)
    double activated_unix_s{0.0};  ///< [s] when it became active (0 = never)
    double validationRms_nT{0.0};  ///< [nT] held-out RMS that justified it; NaN when none
    SetQuality quality{};          ///< σ and statistics of a learned set (known: filled)
};

/// Observability of the learned set, reduced to what the gate needs (fixed size).
struct ObservabilitySummary {
    bool known{false};
    double conditionNumber{0.0};
    std::uint32_t weakCount{0};  ///< number of poorly determined parameters
    Text weakParameters{};       ///< their names, comma-separated (e.g. "M33,o_z")
};
/// Reduce a calib::Observability (allocates nothing beyond its input; call off the hot path).
ObservabilitySummary summarise(const calib::Observability& obs);

/// Orbit input of one sample, for counting orbits (ascending-node crossings: the position's z,
/// along the Earth's axis, changes from negative to non-negative). GCRS, TEME and ITRS all work:
/// they share the polar axis to well within what node counting needs.
struct OrbitInput {
    bool valid{false};
    std::array<double, 3> pos_m{};
};

/// Sun input of one sample (adcs/sun_vector) with the reference sun–field angle the daemon
/// computes in the reference frame (`referenceSunMagAngle`).
struct SunInput {
    bool valid{false};
    std::array<double, 3> sun_B{};   ///< unit vector, body frame
    double refSunMagAngle_rad{0.0};  ///< angle(sun, B_ref), both in the reference frame
};
/// angle(sun_ref, field_ref) [rad] with atan2(|a×b|, a·b) (as lib/calib's metrics).
double referenceSunMagAngle(const std::array<double, 3>& sun_ref,
                            const std::array<double, 3>& field_ref) noexcept;

/// One sample as the policy sees it.
struct SampleInput {
    calib::Observation obs{};  ///< raw field, |B_ref|, sigmas, hk; obs.t_unix_s is "now"
    bool accepted{false};      ///< passed screening (only accepted samples validate/compare)
    /// The online estimator's current set (nullptr: none yet). Read during the call only.
    const calib::CalibrationParams* learned{nullptr};
    OrbitInput orbit{};
    SunInput sun{};
};

/// Which set calibrates the output.
enum class InUse : std::uint8_t { ACTIVE, COMPARE_A, COMPARE_B };

/// What the daemon does with the sample. No allocation.
struct SampleOutcome {
    bool heldOut{false};  ///< a validation sample: do not train on it
    bool train{false};    ///< feed it to the estimators (accepted, not held out, not frozen)
    /// The set that calibrates this sample's output (the set under test during a comparison).
    const calib::CalibrationParams* inUse{nullptr};
    std::uint64_t inUseVersion{0};  ///< the active version (also during a comparison)
    InUse which{InUse::ACTIVE};     ///< COMPARE_B: set idl QUALITY_COMPARE_B
    std::uint32_t events{0};        ///< number of events queued by this call (see popEvent)
};

/// Something the daemon publishes and/or persists.
enum class EventKind : std::uint8_t {
    ACTIVATED,           ///< `set` is the new active set: persist (StateStore::activate), publish
    ROLLED_BACK,         ///< automatic rollback: `set` active again; persist, publish, log
    CANDIDATE,           ///< `set` is the new candidate (StateStore::setCandidate); publish
    CANDIDATE_CLEARED,   ///< the candidate was activated or dropped (setCandidate(nullopt))
    ACTIVATION_BLOCKED,  ///< a better learned set failed a gate (observability or bounds): log
    MODE_CHANGED,        ///< `mode` is now in force; publish in status
    RESET_ESTIMATOR,     ///< restart the online estimators from the active set (`set`)
    SAVE,                ///< persist the active set and estimator state now
    COMPARE_STARTED,     ///< set A is in use from this sample (phase A)
    COMPARE_PHASE_B,     ///< set B is in use from this sample
    COMPARE_DONE,        ///< `compareResult()` holds the figures: publish them
    COMPARE_ABORTED,     ///< no valid orbit input for compareOrbitTimeout_s: figures so far
    /// The cold start's bootstrap produced a first set (`set`, its message the figures); an
    /// ACTIVATED, CANDIDATE or ACTIVATION_BLOCKED event for it follows. Log it.
    COLD_START,
    /// A calibration change was detected (`onChangeDetected`): log, publish the count in status;
    /// when the event's mode is AUTO, make the online estimators re-learn.
    CHANGE_DETECTED,
};
const char* toString(EventKind k) noexcept;

struct Event {
    EventKind kind{EventKind::ACTIVATED};
    double t_unix_s{0.0};
    VersionedSet set{};  ///< the set concerned (active, candidate), when there is one
    Mode mode{Mode::AUTO};
    Text message{};  ///< why, e.g. "validation 812.3 nT -> 301.2 nT over 200 held-out samples"
};

/// A command (= idl Command, with ParamSet converted to calib::CalibrationParams).
struct Command {
    std::uint64_t commandId{0};  ///< must be non-zero; a repeat returns the first ack
    std::uint32_t sensorId{0};
    CommandKind kind{CommandKind::SAVE};
    Mode mode{Mode::AUTO};                              ///< SET_MODE
    RevertTarget revertTarget{RevertTarget::PREVIOUS};  ///< REVERT
    std::uint64_t targetVersion{0};                     ///< ACTIVATE: 0 = the newest candidate
    calib::CalibrationParams setA{};                    ///< LOAD, COMPARE
    calib::CalibrationParams setB{};                    ///< COMPARE
    std::uint32_t compareOrbits{0};                     ///< COMPARE: orbits per set
    std::string issuer;                                 ///< for the log
    SetDeclaration declA{};                             ///< LOAD, COMPARE: setA's declaration
    SetDeclaration declB{};                             ///< COMPARE: setB's declaration
};

/// The ack (= idl CommandAck) and the record for StateStore::recordCommand (same fields as
/// daemon::CommandRecord: commandId, kind, accepted, reasonCode, message, paramVersion, time).
struct CommandResult {
    std::uint64_t commandId{0};
    CommandKind kind{CommandKind::SAVE};
    bool accepted{false};
    AckReason reason{AckReason::OK};  ///< DUPLICATE for a repeated id (accepted as the first)
    AckReason originalReason{AckReason::OK};  ///< the first execution's reason
    std::uint64_t paramVersion{0};  ///< active version after it (LOAD: the stored candidate)
    double time_unix_s{0.0};
    std::string message;    ///< short, names the bad value; fits idl 96 bytes (truncated)
    bool duplicate{false};  ///< true: nothing was executed, nothing to record
};

/// Figures of one set in a comparison (the paper's Table 4 row).
struct CompareFigures {
    calib::ResidualStats magnitude{};  ///< |B_C| − |B_ref| over its own phase (Table 4 col. 1)
    calib::AngleStats sunMag{};        ///< |angle(sun, B_C) − angle(sun, B_ref)| (Table 4 col. 2)
    /// The same two figures with this set applied to the samples of BOTH phases (same data for
    /// A and B, so the winner does not depend on where in the orbit each phase fell).
    calib::ResidualStats magnitudeAll{};
    calib::AngleStats sunMagAll{};
};
struct CompareResult {
    std::uint64_t commandId{0};
    CompareState state{CompareState::IDLE};
    std::uint32_t orbitsPerSet{0};
    std::uint32_t orbitsDone{0};  ///< completed orbits in the current phase
    calib::CalibrationParams setA{}, setB{};
    CompareFigures a{}, b{};
    calib::AngleStats angularChange{};  ///< angle(A·x, B·x) over all samples (Fig. 11)
    double startA_unix_s{0.0}, startB_unix_s{0.0}, end_unix_s{0.0};
    char winner{'?'};     ///< 'A' or 'B': lower magnitudeAll.mean_abs_nT; '?' before DONE
    bool aborted{false};  ///< ended by COMPARE_ABORTED, not by the orbit count
};

/// Previously active sets, newest first, in fixed storage (pushing never allocates). Holds at most
/// CAPACITY; PolicyConfig::historyLen (clamped to CAPACITY) limits it further.
class SetHistory {
public:
    static constexpr std::size_t CAPACITY = 32;
    std::size_t size() const noexcept { return m_size; }
    bool empty() const noexcept { return m_size == 0; }
    /// i = 0 is the newest.
    const VersionedSet& operator[](std::size_t i) const noexcept {
        return m_sets[(m_head + i) % CAPACITY];
    }
    const VersionedSet& front() const noexcept { return (*this)[0]; }
    /// Add as the newest; the oldest beyond `limit` (<= CAPACITY) is dropped.
    void pushFront(const VersionedSet& set, std::size_t limit) noexcept;
    void popFront() noexcept;
    void clear() noexcept { m_size = 0; }

private:
    std::array<VersionedSet, CAPACITY> m_sets{};
    std::size_t m_head{0}, m_size{0};
};

/// Persisted state to restore after a restart (from the state store).
struct RestoredState {
    VersionedSet active{};
    std::deque<VersionedSet> history;  ///< previously active, newest first
    bool hasCandidate{false};
    VersionedSet candidate{};
    bool hasGround{false};
    VersionedSet ground{};
    std::uint64_t maxVersionSeen{0};     ///< versions continue above this
    std::deque<CommandResult> commands;  ///< executed commands, oldest first
    bool hasMode{false};                 ///< the operator's last set-mode (persisted)
    Mode mode{Mode::AUTO};
};

class Policy {
public:
    /// `factory` is the pre-flight set (version 1 when nothing is restored). It is the revert
    /// target of "revert factory" and is not bounds-checked (it is the last resort).
    Policy(const PolicyConfig& config, const calib::CalibrationParams& factory,
           double now_unix_s = 0.0);

    /// Restore the persisted sets and command memory (control path, before samples flow).
    void restore(const RestoredState& state);

    /// One sample. Real-time safe: no allocation, bounded work (a few set applications).
    SampleOutcome onSample(const SampleInput& in) noexcept;
    /// Whether the next sample, if accepted, will be trained on (`SampleOutcome::train`): not
    /// held out and not frozen. For a daemon whose sample loop trains before `onSample` runs.
    bool nextAcceptedTrains() const noexcept {
        const std::uint32_t k = m_cfg.holdoutEvery > 0 ? m_cfg.holdoutEvery : 1U;
        return m_mode != Mode::FROZEN && ((m_accepted + 1) % k) != 0;
    }

    /// Execute one command (control path). Results also queue events for persistence.
    CommandResult handle(const Command& cmd, double now_unix_s);

    /// The daemon's cold start (control path): a first set found from the data alone, with no
    /// persisted and no ground set, `obs` its own fit's observability. Queues COLD_START, then:
    /// with the first-set bounds (checkFirstSetBounds) and the observability gate passed, in
    /// auto mode the set becomes active (origin LEARNED, watched for rollback, ACTIVATED), in
    /// manual mode the candidate (CANDIDATE; `activate` then applies the first-set bounds, not
    /// the change bound); otherwise ACTIVATION_BLOCKED naming the bound or the weak parameters
    /// (also in frozen mode and during a comparison). Returns true when the set became active
    /// or the candidate.
    bool offerFirstSet(const calib::CalibrationParams& set, const ObservabilitySummary& obs,
                       double validationRms_nT, double t_unix_s, const char* why);
    /// The candidate is a first set (offerFirstSet, or restored while the factory set is active
    /// and no ground set exists): `activate` checks it with the first-set bounds.
    bool candidateIsFirstSet() const noexcept { return m_hasCandidate && m_candidateFirstSet; }
    /// A change detector (on the active set's residuals) alarmed. Counted and queued as
    /// CHANGE_DETECTED in every mode. AUTO: the validation window and any rollback watch in
    /// progress end (their samples straddle the change), the next window starts
    /// `changeSettle_s` after the detection; the candidate then passes the usual gates, the
    /// change bound relative to the active set (the set in use when the change was detected:
    /// re-learning ends at the next activation). MANUAL and FROZEN: reported only. Ignored
    /// during a comparison. No allocation.
    void onChangeDetected(const calib::ChangeEvent& ev) noexcept;
    std::uint64_t changeDetections() const noexcept { return m_changeCount; }
    /// [s] time of the last detection (0 = none) and the detector's onset estimate.
    double lastChange_unix_s() const noexcept { return m_lastChange_s; }
    double lastChangeOnset_unix_s() const noexcept { return m_lastChangeOnset_s; }
    /// AUTO after a detection, until a learned set is activated.
    bool relearning() const noexcept { return m_relearning; }

    /// Observability of the learned set (control path, e.g. at the 1 Hz status tick).
    void setLearnedObservability(const ObservabilitySummary& obs) noexcept { m_obs = obs; }
    /// Attach the quality the daemon computed for the set `version` (the active set, the
    /// candidate, or a previously active one); false when no such set is held. Control path.
    bool attachQuality(std::uint64_t version, const SetQuality& q) noexcept;
    /// The learned set under held-out validation (nullptr when no window runs), so the daemon
    /// can judge it (control path) before the window closes.
    const calib::CalibrationParams* challenger() const noexcept {
        return m_window.active ? &m_window.challenger : nullptr;
    }
    /// The quality of the challenger `params` (control path): the learned set made from it
    /// carries it from its first sample on. False (ignored) when `params` is not the current
    /// challenger.
    bool setChallengerQuality(const calib::CalibrationParams& params, const SetQuality& q) noexcept;
    /// Change the configuration (SIGHUP); mode is not changed here (use set-mode).
    void setConfig(const PolicyConfig& config) noexcept;

    /// Pop the oldest queued event; false when none. The queue holds 32; older events beyond
    /// that are dropped and counted (`droppedEvents`).
    bool popEvent(Event& out) noexcept;
    std::uint64_t droppedEvents() const noexcept { return m_droppedEvents; }

    // --- status
    Mode mode() const noexcept { return m_mode; }
    const VersionedSet& active() const noexcept { return m_active; }
    const VersionedSet* candidate() const noexcept {
        return m_hasCandidate ? &m_candidate : nullptr;
    }
    const VersionedSet* ground() const noexcept { return m_hasGround ? &m_ground : nullptr; }
    const VersionedSet& factory() const noexcept { return m_factory; }
    const SetHistory& history() const noexcept { return m_history; }
    /// The history as a container, newest first (control path, for persistence).
    std::deque<VersionedSet> historyCopy() const;
    std::uint64_t lastVersion() const noexcept { return m_lastVersion; }
    /// Held-out RMS of the active set over the last completed window [nT] (NaN before one).
    double validationRms_nT() const noexcept { return m_lastActiveRms_nT; }
    /// Rollback watch in progress after an activation.
    bool monitoring() const noexcept { return m_monitor.active; }
    const CompareResult& compareResult() const noexcept { return m_compare; }
    /// The set calibrating the output now (the set under test during a comparison).
    const calib::CalibrationParams& inUse() const noexcept;
    std::uint64_t acceptedSamples() const noexcept { return m_accepted; }
    std::uint64_t lastCommandId() const noexcept { return m_lastCommandId; }
    const PolicyConfig& config() const noexcept { return m_cfg; }

private:
    struct Window {  ///< challenger vs active on held-out samples
        bool active{false};
        calib::CalibrationParams challenger{};
        SetQuality quality{};  ///< setChallengerQuality (unknown until the daemon judged it)
        std::uint32_t n{0};
        double sumSqActive{0.0}, sumSqChallenger{0.0};
    };
    struct Monitor {  ///< after an activation: new active vs the previous set
        bool active{false};
        calib::CalibrationParams previous{};
        std::uint64_t startAccepted{0};
        std::uint32_t n{0};
        double sumSqNew{0.0}, sumSqPrevious{0.0};
    };
    struct Acc {  ///< running sums with the same arithmetic as lib/calib's metrics
        std::size_t n{0};
        double sum{0.0}, sumAbs{0.0}, sumSq{0.0}, mx{0.0};
    };

    void push(EventKind kind, double t, const VersionedSet* set, const char* fmt, ...) noexcept
        __attribute__((format(printf, 5, 6)));
    void makeActive(VersionedSet set, double now, EventKind kind, bool watch,
                    const Text& why) noexcept;
    void onHeldOut(const SampleInput& in) noexcept;
    void closeWindow(double t) noexcept;
    void compareSample(const SampleInput& in, bool node) noexcept;
    void finishCompare(double t, CompareState endState) noexcept;
    std::uint32_t rollbackWindow() const noexcept;
    CommandResult execute(const Command& cmd, double now);
    // The longer commands of execute() (policy_commands.cpp); `r` carries the active version.
    CommandResult activateCandidate(const Command& cmd, double now, CommandResult r);
    CommandResult revert(const Command& cmd, double now, CommandResult r);
    CommandResult armCompare(const Command& cmd, double now, CommandResult r);
    bool comparing() const noexcept;

    PolicyConfig m_cfg;
    Mode m_mode;
    VersionedSet m_factory, m_active, m_candidate, m_ground;
    bool m_hasCandidate{false}, m_hasGround{false};
    bool m_candidateFirstSet{false};  ///< the candidate has no parent set (offerFirstSet)
    SetHistory m_history;
    std::uint64_t m_lastVersion{0};
    ObservabilitySummary m_obs{};

    std::uint64_t m_accepted{0};
    double m_lastActiveRms_nT;
    Window m_window{};
    Monitor m_monitor{};

    // orbit counting
    bool m_havePrevZ{false};
    double m_prevZ{0.0};
    double m_lastOrbit_s{0.0};  ///< time of the last valid orbit input

    // comparison
    CompareResult m_compare{};
    std::array<Acc, 4> m_cmpMag{};  ///< A own phase, B own phase, A all, B all
    std::array<Acc, 4> m_cmpSun{};  ///< same for sun–mag (only sum, sumSq, mx used)
    Acc m_cmpAngle{};

    // change detection
    std::uint64_t m_changeCount{0};
    double m_lastChange_s{0.0};
    double m_lastChangeOnset_s{0.0};
    bool m_relearning{false};
    double m_windowNotBefore_s{-1e300};  ///< no validation window starts before this time

    // events
    std::array<Event, 32> m_events{};
    std::size_t m_evHead{0}, m_evCount{0};
    std::uint64_t m_droppedEvents{0};
    std::uint32_t m_eventsThisCall{0};

    // commands
    std::deque<CommandResult> m_commands;
    std::uint64_t m_lastCommandId{0};
};

}  // namespace magcal::policy
