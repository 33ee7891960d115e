// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file policy_runner.hpp
/// @brief magcald's side of the online policy: owns `policy::Policy` (the only owner of the set
/// in use), feeds it every sample after the sample loop, executes operator commands (recorded in
/// the state store), executes the policy's events against the state store and the sinks the
/// controller gives it, and reports the policy's part of magcal/status. It sees only the
/// daemon's and the policy's types; the DDS adapter converts to and from the IDL.
///
/// Per sample (`learnNext`, `onSample`, `onSunVector`): no allocation, bounded work. Everything
/// else is the control path (commands, events, the status tick) and may allocate.
/// Single-threaded.

#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "app/config.hpp"
#include "app/log.hpp"
#include "app/orbit_buffer.hpp"
#include "app/records.hpp"
#include "app/sample_loop.hpp"
#include "app/state_store.hpp"
#include "app/store_mapping.hpp"
#include "calib/bootstrap.hpp"
#include "calib/change_detector.hpp"
#include "calib/rls.hpp"
#include "calib/training_window.hpp"
#include "calib/types.hpp"
#include "geo/sun.hpp"
#include "geo/transformer.hpp"
#include "policy/observability.hpp"
#include "policy/policy.hpp"

namespace magcal::daemon {

/// [policy], [calibration].holdout_every, [state], [dds].sensor_id and [sensor].dcm_body_sensor
/// as the policy's configuration (mode = policy.mode).
policy::PolicyConfig toPolicyConfig(const Config& cfg);

class PolicyRunner {
public:
    struct Options {
        policy::PolicyConfig policy{};
        std::uint32_t sensorId{0};
        std::string model{"sym"};  ///< calibration.model, "+hk" with hk channels (stored sets)
        calib::ModelSpec spec{};
        /// The hk terms' channels (idl HkChannel numbering), persisted with every stored set.
        std::vector<std::uint32_t> hkChannels;
        double sensorSigma_nT{15.0};
        double sunMaxAge_s{2.0};  ///< [s] an adcs/sun_vector older than this is not used
        /// The estimator whose set the policy judges (learnedEstimator()): the label and the
        /// σ of every learned set on magcal/params.
        policy::Estimator learnedEstimator{policy::Estimator::SGD};
        /// Trained samples kept to judge a learned set at its final point (σ, statistics):
        /// the newest ones; 128 bytes each, allocated at construction.
        std::size_t qualityWindowSamples{8192};
        /// [s] cold start window (calibration.cold_start_window_s); 0 = no cold start
        double coldStartWindow_s{0.0};
        /// Its capacity (calibration.cold_start_max_samples), allocated at construction.
        std::size_t coldStartMaxSamples{20000};
        /// [orbits] policy.change_false_alarm_interval_orbits (0 = no change detection)
        double changeFalseAlarmInterval_orbits{100.0};
        std::uint64_t changeArmSamples{300};  ///< policy.change_arm_samples
        double changeArmOrbits{1.0};          ///< [orbit] policy.change_arm_orbits
    };
    /// Where the cold start is (no persisted and no ground set: a first set from the data).
    enum class ColdStart : std::uint8_t {
        OFF,         ///< disabled, or a persisted or ground set exists
        COLLECTING,  ///< samples that pass the physical checks go to the window
        DONE,        ///< a first set was handed to the policy, or the factory set explains the data
    };
    /// What the daemon does after the runner saw a sample.
    struct Step {
        std::uint64_t paramVersion{0};  ///< the active version (also during a comparison)
        bool compareB{false};           ///< phase B of a comparison (QUALITY_COMPARE_B)
        bool heldOut{false};
        bool events{false};          ///< events are queued: call `drainEvents` soon
        bool changeDetected{false};  ///< the change detector alarmed on this sample
        /// ... in auto mode: the caller makes the online estimators re-learn now
        /// (SampleLoop::relearnAfterChange), in sample time, not at the next control slice.
        bool relearn{false};
    };
    /// Executes what the policy requests. Every member may be empty.
    struct Sinks {
        /// Publish the active set on magcal/params (after activation, rollback, revert).
        std::function<void(const policy::VersionedSet&)> publishActive;
        /// Publish a finished or aborted comparison (magcal/compare_result), stamped.
        std::function<void(const policy::CompareResult&, std::int64_t wall_unix_ns)> publishCompare;
        /// Restart the online estimators from this set (reset command).
        std::function<void(const calib::CalibrationParams&)> resetEstimators;
        /// Persist estimator state now (save command).
        std::function<void()> saveEstimators;
    };

    /// The options from the configuration.
    static Options optionsFrom(const Config& cfg);

    /// @param[in] factory the pre-flight set ("revert factory"; version 1 when nothing is stored)
    PolicyRunner(const Options& options, const calib::CalibrationParams& factory,
                 geo::FrameTransformer frames, StateStore& store, Logger& log, double now_unix_s);

    /// Restore the persisted mode, sets and command ids from the store (call once after
    /// construction, before samples flow). Logs what was restored.
    void restore();

    /// Hot path, before SampleLoop::evaluate: may the loop train on this sample if it is
    /// accepted (not a held-out sample, not frozen)? Set it as SampleInput::learn.
    bool learnNext() const noexcept { return m_policy.nextAcceptedTrains(); }

    /// Hot path, after SampleLoop::evaluate. Runs Policy::onSample and sets
    /// `out.calibrated_S_nT` with the set in use (the set under test during a comparison),
    /// its hk terms applied to `in.hk`: the one place a published sample is calibrated. A
    /// sample flagged out_flag::HK_STALE is not accepted for the policy (neither validation nor
    /// training). `out.orbit`/`out.orbitState` (the position the loop used) give the node
    /// counting; `learned` is the online estimator's set. It is the one owner of
    /// out_flag::UNCALIBRATED (QUALITY_UNCALIBRATED): set while the active set is in use and is
    /// the identity (M = I, o = 0, no hk term), whatever its origin (factory, an operator-loaded
    /// identity): the published vector is then the raw field. Decided once per active version.
    Step onSample(const SampleInput& in, SampleOutput& out,
                  const calib::CalibrationParams& learned) noexcept;

    /// The latest adcs/sun_vector (hot path, no allocation).
    void onSunVector(const SunVectorInput& s) noexcept;

    /// Control path: execute one command, record it, log it; returns the outcome to ack.
    /// The command's time is the latest sample time.
    /// @param[in] mono_s monotonic time for the state store's retry schedule
    policy::CommandResult onCommand(const policy::Command& cmd, double mono_s);

    /// Control path: execute the queued events (persist, publish, log).
    void drainEvents(const Sinks& sinks, std::int64_t wall_unix_ns, double mono_s);

    /// Control path (called from every control slice and the status tick): observability of
    /// what the estimators learned, for the gate; recomputed every 200 trained samples. When the
    /// cold-start window is complete, runs the bootstrap on it (`runColdStart`).
    void statusTick();

    /// Control path: the cold start's bootstrap on the window now (statusTick calls it when the
    /// window is complete). calib::BootstrapWindow::run with the factory set as the start set:
    /// when the factory set explains the window, nothing is offered (DONE); otherwise the first
    /// set goes to Policy::offerFirstSet with its fit's observability. A failure (degenerate
    /// window, a set refused by the bounds or the gate) is logged and a new window collected.
    void runColdStart();
    /// The quality a learned set gets when it becomes the candidate or active: the first set's
    /// own (m_firstSetQuality) for the cold start's first set, otherwise qualityOf() on the
    /// trained window at the set, with the held-out count it already carries.
    policy::SetQuality learnedQuality(const policy::VersionedSet& set) const;
    ColdStart coldStart() const noexcept { return m_coldStart; }
    /// Samples in the cold-start window now; its capacity (0 without a window).
    std::size_t coldStartSamples() const noexcept { return m_window ? m_window->size() : 0; }
    std::size_t coldStartCapacity() const noexcept { return m_window ? m_window->capacity() : 0; }
    /// The last bootstrap's final fit (σ, covariance, statistics), when one produced a set.
    const calib::FitReport* coldStartFit() const noexcept {
        return m_coldStartFit ? &*m_coldStartFit : nullptr;
    }

    /// The policy's fields of magcal/status: mode, active/candidate version, compare state and
    /// orbits, last command id, validation RMS, condition number, and whether the latest
    /// sample's housekeeping was stale (+hk models).
    PolicyStatus status() const noexcept;

    /// Hot path: the learned estimator's parameter updates so far (SGD steps, RLS samples), for
    /// the `steps` of the next learned set. No allocation.
    void noteLearnedSteps(std::uint64_t steps) noexcept { m_learnedSteps = steps; }
    /// Control path: the quality of `set` as the learned estimator's final point on the kept
    /// trained samples (σ with the √τ inflation, statistics); known = false with too few.
    policy::SetQuality qualityOf(const calib::CalibrationParams& set, policy::Estimator estimator,
                                 std::uint64_t steps) const;
    /// The trained samples kept for qualityOf().
    const calib::TrainingWindow& trainedWindow() const noexcept { return m_trained; }

    /// A policy event for the end-of-run summary (`magcald --summary-json`): activations,
    /// rollbacks, candidates, estimator resets, and whatever other parts record (cold-start
    /// bootstrap, change detection) through recordEvent().
    struct EventRecord {
        std::string kind;  ///< e.g. "activated", "rolled-back", "candidate", "bootstrap"
        double t_unix_s{0.0};
        std::uint64_t version{0};  ///< the set concerned (0: none)
        std::string message;
    };
    /// Control path: add an event to the log (the oldest beyond EVENT_LOG_CAP are dropped).
    void recordEvent(std::string kind, double t_unix_s, std::uint64_t version, std::string message);
    const std::vector<EventRecord>& eventLog() const noexcept { return m_eventLog; }
    std::uint64_t eventsDropped() const noexcept { return m_eventLogDropped; }
    static constexpr std::size_t EVENT_LOG_CAP = 1024;

    const policy::Policy& policy() const noexcept { return m_policy; }
    const Options& options() const noexcept { return m_opt; }
    double lastSampleTime_s() const noexcept { return m_lastT; }

private:
    void persistPolicyState(double mono_s);
    /// Judge the policy's challenger once per held-out window (qualityOf), so a set the window
    /// activates carries its σ from its first sample on.
    void judgeChallenger();
    /// Restart the gate's RLS and the sinks' estimators from `set` (reset, first activation).
    void resetEstimatorsTo(const calib::CalibrationParams& set, const Sinks& sinks);
    /// Change detection on the active set's normalised residual of one accepted sample; true
    /// when it alarmed (an event is queued). No allocation.
    bool feedDetector(const calib::Observation& obs, const Eigen::Vector3d& calibrated_S_nT,
                      const SampleOutput& out) noexcept;
    void logCompare(const policy::CompareResult& r) const;

    Options m_opt;
    policy::Policy m_policy;
    StateStore& m_store;
    Logger& m_log;
    geo::SunEphemeris m_sun;
    calib::RlsEstimator m_rls;  ///< observability of what the estimators learn from
    double m_sumRef_nT{0.0};
    std::uint64_t m_nRef{0};
    std::uint64_t m_nRefAtObs{0};  ///< m_nRef at the last observability report
    double m_lastT{0.0};
    // latest sun vector
    bool m_sunValid{false};
    double m_sunT{-1e300};
    std::array<double, 3> m_sun_B{};
    policy::ObservabilitySummary m_obs{};
    std::uint64_t m_droppedLogged{0};
    bool m_weakLogged{false};
    bool m_hkStale{false};  ///< the latest sample's housekeeping was not fresh (+hk)
    // Whether the active set is the identity, decided once per active version (onSample).
    std::uint64_t m_identityVersion{0};
    bool m_identityKnown{false};
    bool m_activeIsIdentity{false};
    /// +hk: the trained samples' regressor moments, for the hk terms' part of the observability
    /// gate (the RLS above has no hk terms).
    policy::HkMoments m_hkMoments;
    calib::TrainingWindow m_trained;      ///< the newest trained samples (qualityOf)
    std::uint64_t m_learnedSteps{0};      ///< noteLearnedSteps
    calib::CalibrationParams m_judged{};  ///< the challenger judgeChallenger() last judged
    bool m_challengerJudged{false};
    std::vector<EventRecord> m_eventLog;
    std::uint64_t m_eventLogDropped{0};
    // cold start
    ColdStart m_coldStart{ColdStart::OFF};
    std::optional<calib::BootstrapWindow> m_window;  ///< allocated at construction
    double m_windowStart_s{0.0};                     ///< time of the window's first sample
    double m_nextWindow_s{-1e300};  ///< thinning: the next sample time the window takes
    bool m_windowReady{false};      ///< complete: the control path runs the bootstrap
    std::uint32_t m_coldStartAttempts{0};
    std::optional<calib::FitReport> m_coldStartFit;
    /// The cold start's first set, until its activation (auto at once, manual by `activate`)
    /// restarts the estimators from it: they learned only from samples the factory set
    /// happened to accept.
    bool m_resetOnFirstActivation{false};
    calib::CalibrationParams m_firstSet{};
    /// The first set's quality: its bootstrap fit on the whole window (nlls, σ with the √τ
    /// factor), not the trained window, which then holds only the samples the factory set
    /// accepted. Attached when the first set becomes the candidate or active.
    std::optional<policy::SetQuality> m_firstSetQuality;
    // Change detection. The detector is designed once the sample interval (from the first
    // accepted samples) and the orbit period (from the first position) are known.
    calib::ChangeDetector m_detector;
    bool m_detectorReady{false};
    std::uint32_t m_dtCount{0};
    double m_dtStart_s{0.0};
    double m_orbitPeriod_s{0.0};
    /// Samples of the current arm window (since the last alarm or a re-armed active set), and
    /// the time of its first sample.
    std::uint64_t m_inControl{0};
    double m_armStart_s{0.0};
    bool m_armed{false};                 ///< the detector's alarms are detections
    bool m_detectorHeld{false};          ///< a detection on this active set: none until a new one
    std::uint64_t m_detectorVersion{0};  ///< the active version the detector's statistics are of
};

}  // namespace magcal::daemon
