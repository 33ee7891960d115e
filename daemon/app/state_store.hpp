// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file state_store.hpp
/// @brief Persistent daemon state: the active parameter set (and a candidate), a history of the
/// last N sets, the estimators' opaque state and the command history (for idempotency).
///
/// Three records, each its own file in the state directory: `params.bin`, `estimators.bin`,
/// `commands.bin`. Every file is
///
///     "MAGCALST" | u16 format version | u16 record kind | u32 0 | u64 generation |
///     u64 payload length | payload | u32 CRC-32 of everything before it        (little-endian)
///
/// Writes are atomic: write `<name>.tmp`, fsync it, rename the current file (if it is known to be
/// good) to `<name>.prev`, rename the temp file over `<name>`, fsync the directory. A load tries
/// `<name>`, then `<name>.prev`; a fallback or a file that cannot be used sets a status flag. If
/// neither copy is good the record is empty and `outcome == NO_GOOD_COPY`: the composition root
/// then uses the configured (factory) set, never nothing.
///
/// Writes run on one background I/O thread (`StateWriter`, app/state_writer.hpp): a mutator
/// changes the record in memory, serialises it into a reused buffer and hands it over; it never
/// waits for I/O. A newer hand-over of a record whose write is still pending replaces the pending
/// one (coalesced, counted in `RecordStatus::coalescedWrites`). Results come back as values:
/// `service(now)`, `status()`, `storageFailing()` and `summary()` take them in. Reads (`open()`)
/// stay synchronous. `StoreOptions::backgroundWrites = false` writes inline instead (tests; the
/// benchmark's baseline).
///
/// Storage failures are values: a failed write keeps the new state in memory, marks the record
/// dirty and schedules a retry with exponential backoff (`service(now)` hands the retry to the
/// I/O thread); the daemon keeps running. Not for the per-sample path (the hand-over encodes the
/// record and takes a mutex): call it from the control work, on the thread that owns the store.

#include <array>
#include <cstdint>
#include <deque>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "app/file_system.hpp"
#include "app/state_writer.hpp"
#include "core/result.hpp"

namespace magcal::daemon {

/// Where a parameter set came from (mirrors idl ParamOrigin).
enum class ParamOrigin : std::uint8_t { UNKNOWN, FACTORY, GROUND, LEARNED, RESTORED };

/// One hard-iron term driven by a housekeeping channel.
struct HkTerm {
    std::uint32_t channel{0};                     ///< idl HkChannel value
    std::array<double, 3> coeff_S_nT_per_unit{};  ///< [nT per channel unit], sensor frame
    bool operator==(const HkTerm&) const = default;
};

/// Residual statistics of a set's training or validation window (calib::ResidualStats).
struct StoredResidualStats {
    std::uint64_t n{0};
    double mean_nT{0.0};     ///< [nT] signed mean
    double meanAbs_nT{0.0};  ///< [nT] mean |r|
    double rms_nT{0.0};      ///< [nT]
    double max_nT{0.0};      ///< [nT] max |r|
    bool operator==(const StoredResidualStats&) const = default;
};

/// What a learned set carries about its own quality (policy::SetQuality as plain values; format
/// >= 3). The vectors are in the order of calib::paramNames({modelKind, hkCount}): p entries,
/// the covariance p × p row-major. Without `known` the σ, covariance and weakest direction are
/// empty (the estimator and the counts may still be known).
struct StoredQuality {
    bool known{false};               ///< σ, covariance, condition number and statistics are filled
    std::uint8_t estimator{0};       ///< policy::Estimator value (0 = none)
    std::uint8_t modelKind{0};       ///< calib::ModelKind value of the vectors' layout
    std::uint8_t hkCount{0};         ///< hk channels in that layout
    std::vector<double> sigma;       ///< 1σ per parameter (√τ inflated)
    std::vector<double> covariance;  ///< p × p, row-major
    std::uint64_t undetermined{0};   ///< bit i: parameter i is undetermined
    double conditionNumber{0.0};
    std::vector<double> weakestDirection;  ///< unit vector (field-effect units)
    double sigmaInflation{1.0};            ///< the √τ factor already in sigma
    StoredResidualStats train{}, val{};
    double trainStart_unix_s{0.0}, trainEnd_unix_s{0.0};  ///< [s] the window judged
    std::uint64_t steps{0};
    std::uint32_t epochs{0};
    std::uint32_t heldOutSamples{0};
    bool operator==(const StoredQuality&) const = default;
};

/// A parameter set as persisted: B_C = M·(B_M − o − Σ c_k·h_k), sensor frame.
struct StoredParameterSet {
    std::uint64_t version{0};   ///< monotonically increasing per sensor
    std::uint32_t sensorId{0};  ///< the params topic key
    std::string model;          ///< "bias" | "diag" | "sym" (+hk)
    std::array<double, 9> matrix{1, 0, 0, 0, 1, 0, 0, 0, 1};  ///< M, row-major [-]
    std::array<double, 3> offset_S_nT{};                      ///< o [nT]
    std::vector<HkTerm> hk;                                   ///< housekeeping terms
    std::vector<double> sigma;  ///< 1σ in the same layout; empty if not estimated
    ParamOrigin origin{ParamOrigin::UNKNOWN};
    std::string reason;              ///< why it became active (e.g. "validation improved")
    double activated_unix_s{0.0};    ///< [s] UTC when it became active / was stored
    double validationRms_nT{0.0};    ///< [nT] held-out RMS residual when stored; NaN if none
    std::uint64_t parentVersion{0};  ///< the set it came from (0 = none); format >= 2
    double created_unix_s{0.0};      ///< [s] UTC when the set was made; format >= 2 (v1: 0)
    /// Its quality (format >= 3); none: unknown (an older file, a factory or ground set, or a
    /// block refused by validateStoredQuality on restore).
    std::optional<StoredQuality> quality{};
    bool operator==(const StoredParameterSet&) const = default;
};

/// One estimator's state, opaque to the store. The estimator owns `schemaVersion`: on load a
/// blob whose version it does not understand must be discarded by the estimator (start fresh).
struct EstimatorBlob {
    std::string name;                ///< e.g. "sgd", "rls"
    std::uint32_t schemaVersion{0};  ///< the estimator's own format version
    std::vector<std::uint8_t> data;  ///< encoded with ByteWriter (app/bytes.hpp) or anything
    bool operator==(const EstimatorBlob&) const = default;
};

/// One executed command, kept so a repeated command id gets the first ack again.
struct CommandRecord {
    std::uint64_t commandId{0};
    std::string kind;  ///< e.g. "activate"
    bool accepted{false};
    std::uint32_t reasonCode{0};  ///< idl AckReason value
    std::string message;          ///< the ack text
    std::uint64_t paramVersion{0};
    double time_unix_s{0.0};
    bool operator==(const CommandRecord&) const = default;
};

/// Versions at or above this are refused on restore: the next activation would wrap to 0.
inline constexpr std::uint64_t MAX_RESTORED_VERSION = std::uint64_t{1} << 62;

/// Check a restored set as strictly as a command's set: version in [1, MAX_RESTORED_VERSION),
/// the sensor id (when `sensorId` is given), the model string ("bias" | "diag" | "sym", optional
/// "+hk"), every number finite and sane (|M_ij| <= 100, |o_i| <= 2e6 nT, |c_k,i| <= 1e7 nT per
/// unit, at most 4 hk terms), and M not singular (|det M| >= 1e-6). The error names the field.
Result<void> validateStoredSet(const StoredParameterSet& set,
                               std::optional<std::uint32_t> sensorId = std::nullopt);

/// Check a restored quality block as strictly as the set: a known model layout (bias, diag or
/// sym, at most 8 hk channels; no richer than the set's model string), an estimator this build
/// knows; when `known`, σ, covariance and weakest direction of exactly p, p × p and p entries,
/// every number finite and σ ≥ 0 (the condition number may be +inf: a singular Fisher matrix),
/// the covariance symmetric and positive definite; statistics finite, counts and magnitudes
/// non-negative. Without `known` the vectors must be empty. The error names the field.
Result<void> validateStoredQuality(const StoredQuality& q, std::string_view setModel);

/// The three records.
enum class RecordId : std::uint8_t { PARAMS = 0, ESTIMATORS = 1, COMMANDS = 2 };
inline constexpr std::size_t RECORD_COUNT = 3;

/// What is wrong with one file copy.
enum class FileFault : std::uint8_t {
    NONE,           ///< good
    MISSING,        ///< no such file
    READ_ERROR,     ///< the OS refused to read it
    TRUNCATED,      ///< shorter than its header says (or than a header)
    BAD_MAGIC,      ///< not a magcal state file
    BAD_CHECKSUM,   ///< CRC mismatch (bit flip, torn write)
    WRONG_VERSION,  ///< a format version this build does not read
    WRONG_KIND,     ///< a different record's file
    UNDECODABLE,    ///< checksum fine, payload malformed
};
std::string_view toString(FileFault f) noexcept;

/// Which copy a record was loaded from.
enum class LoadOutcome : std::uint8_t {
    FRESH,         ///< neither file exists (first start): empty, no flag
    PRIMARY,       ///< the current file
    FELL_BACK,     ///< the current file was unusable; the `.prev` copy was used
    NO_GOOD_COPY,  ///< a file exists but neither copy is usable: empty record
};
std::string_view toString(LoadOutcome o) noexcept;

/// Health of one record.
struct RecordStatus {
    LoadOutcome outcome{LoadOutcome::FRESH};
    FileFault primaryFault{FileFault::MISSING};
    FileFault prevFault{FileFault::MISSING};
    std::uint64_t generation{0};       ///< of the last good write or load
    bool dirty{false};                 ///< memory is newer than disk (a write failed)
    std::uint32_t failedWrites{0};     ///< consecutive failures
    double nextRetry_s{0.0};           ///< [s] monotonic time of the next retry when dirty
    std::string lastError;             ///< message of the last failure; empty when healthy
    std::uint64_t coalescedWrites{0};  ///< hand-overs replaced by a newer one before written
    bool writePending{false};          ///< a hand-over is queued or being written
};

/// Limits and retry policy.
struct StoreOptions {
    std::string dir;                     ///< state directory (created if missing)
    std::size_t historyLen{16};          ///< parameter sets kept besides the active one
    std::size_t commandHistoryLen{256};  ///< commands remembered
    double retryInitial_s{1.0};          ///< [s] first retry delay after a failed write
    double retryMax_s{60.0};             ///< [s] cap of the doubling delay
    bool backgroundWrites{true};         ///< writes on the I/O thread (false: inline, blocking)
    double flushTimeout_s{5.0};          ///< [s] longest wait of flush() for the writes to drain
    /// The configured dds.sensor_id: a restored set of another sensor is refused (unset: any).
    std::optional<std::uint32_t> sensorId{};
};

/// The state store. Its API is single-threaded: own it from one thread (the control work); the
/// I/O thread behind it is private.
class StateStore {
public:
    /// No I/O and no thread here. `fs` must outlive the store; with background writes it is
    /// called from the I/O thread (never from two threads at once).
    StateStore(FileSystem& fs, StoreOptions options);
    /// Writes what was handed over, then stops the I/O thread (unbounded: call flush() first for
    /// the bounded wait).
    ~StateStore();
    StateStore(const StateStore&) = delete;
    StateStore& operator=(const StateStore&) = delete;

    /// Create the directory and load every record (with fallback), synchronously, then start
    /// the I/O thread (before the caller raises itself to SCHED_FIFO). Never fails: what went
    /// wrong is in `status()`. Returns true when every record was loaded from its primary file
    /// or was fresh (no corruption, no I/O error).
    bool open();

    // --- parameter sets
    const std::optional<StoredParameterSet>& active() const noexcept { return m_active; }
    const std::optional<StoredParameterSet>& candidate() const noexcept { return m_candidate; }
    /// Previously active sets, newest first, at most historyLen.
    const std::deque<StoredParameterSet>& history() const noexcept { return m_history; }
    /// Make `set` active; the previous active set goes to the front of the history. Handed to
    /// the writer at once (unless in backoff); the in-memory state changes even if the write
    /// fails. Every mutator returns an error when storage is known to be failing (in backoff:
    /// not handed over; else handed over but the last write failed); inline writes return the
    /// write's own error.
    /// @param[in] now_s [s] monotonic time, for the retry schedule
    Result<void> activate(StoredParameterSet set, double now_s);
    /// Make history()[index] active again (revert); the current one goes to the history.
    Result<void> revertTo(std::size_t index, double now_s);
    /// Store (or clear) the candidate set waiting for approval.
    Result<void> setCandidate(std::optional<StoredParameterSet> set, double now_s);
    /// The last ground upload ("load"), the target of "revert ground" (format >= 2).
    const std::optional<StoredParameterSet>& ground() const noexcept { return m_ground; }
    /// The online estimator's latest set (its checkpoint, where learning resumes; format >= 2).
    /// A format-1 file kept this in the candidate slot: it is read back here.
    const std::optional<StoredParameterSet>& learned() const noexcept { return m_learned; }
    Result<void> setLearned(std::optional<StoredParameterSet> set, double now_s);
    /// The operator's policy mode (idl Mode value), if one was ever set (format >= 2).
    std::optional<std::uint8_t> policyMode() const noexcept { return m_policyMode; }

    /// The whole policy view of the parameter record, replaced and persisted in one write
    /// (the policy owns its history: revert and rollback pop it, which activate() cannot).
    struct PolicySnapshot {
        std::optional<StoredParameterSet> active;
        std::deque<StoredParameterSet> history;  ///< newest first (trimmed to historyLen)
        std::optional<StoredParameterSet> candidate;
        std::optional<StoredParameterSet> ground;
        std::optional<std::uint8_t> mode;
    };
    Result<void> replacePolicyState(PolicySnapshot snapshot, double now_s);

    // --- estimator state
    const std::vector<EstimatorBlob>& estimators() const noexcept { return m_estimators; }
    Result<void> saveEstimators(std::vector<EstimatorBlob> blobs, double now_s);

    // --- command history
    /// The earlier record of this command id, or nullptr.
    const CommandRecord* findCommand(std::uint64_t commandId) const noexcept;
    /// Remember a command (oldest dropped beyond commandHistoryLen) and persist.
    Result<void> recordCommand(CommandRecord record, double now_s);
    const std::deque<CommandRecord>& commands() const noexcept { return m_commands; }

    // --- persistence health
    /// Take in write results; hand dirty records whose backoff has expired to the writer again
    /// (the retry runs on the I/O thread). Returns true when nothing is dirty (a retry just
    /// handed over counts as dirty until it succeeds).
    bool service(double now_s);
    /// At shutdown: hand every dirty record over now, ignoring the backoff, and wait until every
    /// write has completed, at most `flushTimeout_s` (then `summary()` says so). True if all
    /// writes completed and succeeded.
    bool flush(double now_s);
    /// Wait until every handed-over write has completed (at most `timeout_s`) and take in the
    /// results. True when idle. For tests and tools; flush() is the shutdown path.
    bool waitForWrites(double timeout_s);
    const RecordStatus& status(RecordId id) const;

    /// The changes made so far, one count per record: what must be on disk for the state as it
    /// is now. The controller holds a command's ack until `durable(ticket())` taken after the
    /// command (and its events) is true.
    using DurabilityTicket = std::array<std::uint64_t, RECORD_COUNT>;
    DurabilityTicket ticket() const noexcept { return m_changeSeq; }
    /// Every change counted in `t` has been written, fsynced, renamed into place and the
    /// directory fsynced (takes in the writer's results; no wait).
    bool durable(const DurabilityTicket& t) const;
    /// Any record fell back or has no good copy (the status flag for magcal/status).
    bool corruptionDetected() const noexcept;
    /// Storage failing: a record is dirty, or the directory could not be created at open()
    /// (cleared by the next successful write).
    bool storageFailing() const;
    /// Restored sets refused by validateStoredSet at open(), one line each (what replaced it),
    /// and quality blocks refused by validateStoredQuality (the set is kept, quality unknown).
    const std::vector<std::string>& refusedSets() const noexcept { return m_refused; }
    /// The largest version among the refused sets (below MAX_RESTORED_VERSION; 0: none): new
    /// versions continue above it too, so a refused set's number is never handed out again.
    std::uint64_t refusedMaxVersion() const noexcept { return m_refusedMaxVersion; }
    /// One line for STATUS= / logs, e.g. "state ok" or "state: params fell back to .prev (...)".
    std::string summary() const;

    const StoreOptions& options() const noexcept { return m_options; }

    /// File name of a record ("params.bin", ...).
    static std::string_view fileName(RecordId id) noexcept;
    /// The current file format version (written). 2 added parentVersion/created time of every
    /// set, the ground and learned slots and the policy mode to params.bin; 3 added each set's
    /// quality block (StoredQuality) to params.bin. estimators.bin and commands.bin are the same
    /// in every version.
    static constexpr std::uint16_t FORMAT_VERSION = 3;
    /// The oldest format version this build still reads (migrated on the next write).
    static constexpr std::uint16_t MIN_FORMAT_VERSION = 1;

private:
    /// Serialise a record into `out` (cleared; its capacity is reused) as an unsealed state
    /// file: header room, payload, CRC room (sealStateFile fills them).
    void encode(RecordId id, std::vector<std::uint8_t>& out) const;
    bool decode(RecordId id, std::span<const std::uint8_t> payload, std::uint16_t formatVersion);
    void clear(RecordId id);
    Result<void> persist(RecordId id, double now_s, bool ignoreBackoff);
    std::string path(RecordId id, std::string_view suffix) const;
    void load(RecordId id);
    /// Take in the writer's newest result of a record (owner thread; const accessors call it,
    /// hence the mutable status).
    /// `wait`: also when the I/O thread is posting a result right now (flush, tests).
    void absorb(std::size_t i, bool wait = false) const;
    void absorbAll(bool wait = false) const;

    FileSystem& m_fs;
    StoreOptions m_options;
    std::optional<StoredParameterSet> m_active;
    std::optional<StoredParameterSet> m_candidate;
    std::deque<StoredParameterSet> m_history;
    std::optional<StoredParameterSet> m_ground;
    std::optional<StoredParameterSet> m_learned;
    std::optional<std::uint8_t> m_policyMode;
    std::vector<EstimatorBlob> m_estimators;
    std::deque<CommandRecord> m_commands;
    mutable std::array<RecordStatus, RECORD_COUNT> m_status{};
    mutable std::array<ErrorCode, RECORD_COUNT> m_lastErrorCode{};
    mutable std::array<std::uint64_t, RECORD_COUNT> m_seenSeq{};  ///< writer results taken in
    /// Memory changed while in backoff and was not handed over: still to write.
    std::array<bool, RECORD_COUNT> m_unsubmitted{};
    std::array<std::vector<std::uint8_t>, RECORD_COUNT> m_encoded;  ///< reused encode buffers
    std::vector<std::string> m_refused;                             ///< see refusedSets()
    std::uint64_t m_refusedMaxVersion{0};
    /// Drop restored sets that fail validateStoredSet (the active one: the newest valid previous
    /// set takes its place, else none, i.e. the factory set), quality blocks that fail
    /// validateStoredQuality (the set kept); commands with a wrapping version.
    void validateRestored();
    std::array<bool, RECORD_COUNT> m_promoteTmp{};          ///< load(): the .tmp is the newest copy
    std::array<std::uint64_t, RECORD_COUNT> m_changeSeq{};  ///< mutations so far
    mutable std::array<std::uint64_t, RECORD_COUNT> m_durableSeq{};  ///< of them, on disk
    mutable std::string m_dirError;  ///< why the directory could not be created at open(), if so
    bool m_flushTimedOut{false};     ///< the last flush() ran out of time
    std::unique_ptr<StateWriter> m_writer;  ///< last: destroyed (drained, joined) first
};

/// Bytes before and after the payload in a state file.
inline constexpr std::size_t STATE_FILE_HEADER_SIZE = 32;
inline constexpr std::size_t STATE_FILE_TRAILER_SIZE = 4;

/// Frame a state file in place: `file` is STATE_FILE_HEADER_SIZE bytes of room, the payload and
/// STATE_FILE_TRAILER_SIZE bytes of room; the header (magic, versions, generation, length) and
/// the CRC-32 are written into the room. No allocation (the I/O thread's write path).
void sealStateFile(std::span<std::uint8_t> file, std::uint16_t formatVersion, std::uint16_t kind,
                   std::uint64_t generation) noexcept;

/// Encode a whole state file (header + payload + CRC). Exposed for tests and tools.
std::vector<std::uint8_t> encodeStateFile(std::uint16_t formatVersion, std::uint16_t kind,
                                          std::uint64_t generation,
                                          std::span<const std::uint8_t> payload);

/// Check a state file; on success `payload` and `generation` are set. Any version in
/// [MIN_FORMAT_VERSION, FORMAT_VERSION] is accepted; `formatVersion` receives it.
FileFault checkStateFile(std::span<const std::uint8_t> file, std::uint16_t expectedKind,
                         std::span<const std::uint8_t>& payload, std::uint64_t& generation,
                         std::uint16_t& formatVersion);
FileFault checkStateFile(std::span<const std::uint8_t> file, std::uint16_t expectedKind,
                         std::span<const std::uint8_t>& payload, std::uint64_t& generation);

}  // namespace magcal::daemon
