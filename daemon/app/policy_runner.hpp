// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file policy_runner.hpp
/// @brief magcald's side of the online policy (issue 8): owns `policy::Policy`, feeds it every
/// sample after the sample loop, answers `magcal/command` with `magcal/command_ack`, executes the
/// policy's events against the state store and the publishers, and fills the policy fields of
/// `magcal/status`. The DDS entities stay in app.cpp; this class sees only IDL structs.
///
/// Per sample (`learnNext`, `onSample`): no allocation, bounded work. Everything else is the
/// control path (commands, events, the status tick) and may allocate. Single-threaded.

#include <array>
#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <vector>

#include "app/config.hpp"
#include "app/log.hpp"
#include "app/orbit_buffer.hpp"
#include "app/sample_loop.hpp"
#include "app/state_store.hpp"
#include "calib/rls.hpp"
#include "calib/types.hpp"
#include "geo/transformer.hpp"
#include "idl/magcal.h"
#include "policy/policy.hpp"
#include "sim/scenario.hpp"

namespace magcal::daemon {

/// [policy], [calibration].holdout_every, [state], [dds].sensor_id and [sensor].dcm_body_sensor
/// as the policy's configuration (mode = policy.mode).
policy::PolicyConfig toPolicyConfig(const Config& cfg);

/// The factory set of a simulation: the scenario's on-board ("existing analytical") set when it
/// has one, B_C = g∘(B_M + b) as M = diag(g), o = −b; else the identity.
calib::CalibrationParams scenarioFactorySet(const sim::Scenario& sc);

/// The observability the gate sees: lib/calib's report with its weak directions re-judged by the
/// policy's limit (eigenvalue below λ_max / maxConditionNumber, or σ above weakSigma_nT).
calib::Observability gateObservability(const calib::Observability& o, double maxConditionNumber,
                                       double weakSigma_nT);

/// idl Command -> policy Command (ParamSet -> CalibrationParams; hk terms with HK_CHANNEL_NONE
/// are skipped). Enumerators are cast unchecked: the policy rejects unknown values.
policy::Command fromIdl(const magcal_Command& c);
/// A stored set with its hk terms in the configured channel order (`channels`, idl HkChannel
/// numbering = SampleInput::hk order): a term of a channel no longer configured is dropped, a
/// configured channel the set has no term for gets 0. Terms stored without channels (0, before
/// sets recorded them) keep their order. A re-mapping is described in `note` (if given).
/// restore() applies it to every persisted set, so a changed calibration.hk_channels never
/// applies a coefficient to another channel's regressor.
policy::VersionedSet withConfiguredHk(const StoredParameterSet& s,
                                      std::span<const std::uint32_t> channels,
                                      std::string* note = nullptr);
/// idl ParamSet -> CalibrationParams (matrix row-major, offset, hk terms in order).
calib::CalibrationParams fromIdl(const magcal_ParamSet& s);
/// CalibrationParams -> idl ParamSet. Term k's channel is hkChannels[k] (idl HkChannel
/// numbering, calibration.hk_channels) when given, else AUX_k (identity unknown).
void toIdl(const calib::CalibrationParams& p, magcal_ModelKind model, magcal_ParamSet& out,
           std::span<const std::uint32_t> hkChannels = {});
/// policy CommandResult -> idl CommandAck (message truncated to ACK_MESSAGE_CAPACITY - 1).
void toIdl(const policy::CommandResult& r, std::uint32_t sensorId, std::int64_t time_unix_ns,
           magcal_CommandAck& out);
/// policy CompareResult -> idl CompareResult (per leg: figures over the leg's own samples).
void toIdl(const policy::CompareResult& r, std::uint32_t sensorId, magcal_ModelKind model,
           std::int64_t time_unix_ns, magcal_CompareResult& out);

/// A versioned set -> idl CalibrationParams for magcal/params (sigma unknown: NaN, not valid;
/// validation.rms_nT = the held-out RMS that justified it).
void toIdl(const policy::VersionedSet& v, std::uint32_t sensorId, magcal_ModelKind model,
           magcal_ParamOrigin origin, magcal_CalibrationParams& out,
           std::span<const std::uint32_t> hkChannels = {});

/// The Sun direction in ITRS (unit vector from the spacecraft) at `t_unix_s`: ERFA's Earth
/// ephemeris through lib/sim's `sunPositionGcrs_m`, rotated with the daemon's frames. Allocation
/// free. Cached: the Sun moves ~1°/day, so the GCRS position is refreshed every 60 s.
class SunEphemeris {
public:
    explicit SunEphemeris(geo::FrameTransformer frames) noexcept : m_frames(frames) {}
    /// @param[in] pos_gcrs_m spacecraft position (parallax: 0.003° at 7000 km)
    /// @return false when the frames fail (leap table, NaN)
    bool sunItrs(double t_unix_s, const Eigen::Vector3d& pos_gcrs_m,
                 Eigen::Vector3d& sun_itrs) noexcept;
    /// The unit Sun direction from the spacecraft in GCRS.
    Eigen::Vector3d sunGcrs(double t_unix_s, const Eigen::Vector3d& pos_gcrs_m) noexcept;

private:
    geo::FrameTransformer m_frames;
    Eigen::Vector3d m_sun_gcrs_m{Eigen::Vector3d::UnitX()};
    double m_sunT{-1e300};
};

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
    };
    /// What the daemon does after the runner saw a sample.
    struct Step {
        std::uint64_t paramVersion{0};  ///< the active version (also during a comparison)
        std::uint32_t qualityFlags{0};  ///< QUALITY_COMPARE_B during phase B
        bool heldOut{false};
        bool events{false};  ///< events are queued: call `drainEvents` soon
    };
    /// Executes what the policy requests. Every member may be empty.
    struct Sinks {
        /// Publish the active set on magcal/params (after activation, rollback, revert, start).
        std::function<void(const policy::VersionedSet&, magcal_ParamOrigin)> publishActive;
        std::function<void(const magcal_CompareResult&)> publishCompare;
        /// Restart the online estimators from this set (reset command).
        std::function<void(const calib::CalibrationParams&)> resetEstimators;
        /// The loop screens with this set (the active one).
        std::function<void(const calib::CalibrationParams&)> setActive;
        /// Persist estimator state now (save command).
        std::function<void()> saveEstimators;
    };

    /// @param[in] factory the pre-flight set ("revert factory"; version 1 when nothing is stored)
    /// The options from the configuration.
    static Options optionsFrom(const Config& cfg, calib::ModelSpec spec);

    PolicyRunner(const Options& options, const calib::CalibrationParams& factory,
                 geo::FrameTransformer frames, StateStore& store, Logger& log, double now_unix_s);

    /// Restore the persisted mode, sets and command ids from the store (call once after
    /// construction, before samples flow). Logs what was restored.
    void restore();

    /// Hot path, before SampleLoop::process: may the loop train on this sample if it is accepted
    /// (not a held-out sample, not frozen)? Set it as SampleInput::learn.
    bool learnNext() const noexcept { return m_policy.nextAcceptedTrains(); }

    /// Hot path, after SampleLoop::process. Runs Policy::onSample and overwrites
    /// `out.calibrated_S_nT` with the set in use (the set under test during a comparison),
    /// its hk terms applied to `in.hk`. A sample flagged out_flag::HK_STALE is not accepted
    /// for the policy (neither validation nor training).
    /// `out.orbit`/`out.orbitState` (the position the loop used) give the node counting;
    /// `learned` is the online estimator's set.
    Step onSample(const SampleInput& in, SampleOutput& out,
                  const calib::CalibrationParams& learned) noexcept;

    /// The latest adcs/sun_vector (hot path, no allocation).
    void onSunVector(const magcal_SunVector& s) noexcept;

    /// Control path: execute one command, record it, log it; returns the ack to publish.
    /// @param[in] wall_unix_ns the ack's stamp; command time is the latest sample time
    /// @param[in] mono_s monotonic time for the state store's retry schedule
    magcal_CommandAck onCommand(const magcal_Command& cmd, std::int64_t wall_unix_ns,
                                double mono_s);

    /// Control path: execute the queued events (persist, publish, log).
    void drainEvents(const Sinks& sinks, std::int64_t wall_unix_ns, double mono_s);

    /// Control path (called from every control slice and the status tick): observability of
    /// what the estimators learned, for the gate; recomputed every 200 trained samples.
    void statusTick();

    /// Fill the policy fields of magcal/status: mode, active/candidate version, compare state
    /// and orbits, last command id, validation RMS, condition number, CANDIDATE_PENDING, and
    /// HK_STALE when the latest sample was flagged out_flag::HK_STALE (+hk models).
    void fillStatus(magcal_Status& s) const noexcept;

    const policy::Policy& policy() const noexcept { return m_policy; }
    double lastSampleTime_s() const noexcept { return m_lastT; }

private:
    void persistPolicyState(double mono_s);
    static magcal_ModelKind modelKind(calib::ModelKind k) noexcept;

    Options m_opt;
    policy::Policy m_policy;
    StateStore& m_store;
    Logger& m_log;
    SunEphemeris m_sun;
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
    /// +hk: running mean and centred scatter of the trained samples' regressors (Welford), for
    /// the hk terms' part of the observability gate (the RLS above has no hk terms).
    std::uint64_t m_hkN{0};
    Eigen::Vector4d m_hkMean{Eigen::Vector4d::Zero()};
    Eigen::Matrix4d m_hkScatter{Eigen::Matrix4d::Zero()};
};

/// The hk terms of a +hk model that the trained samples cannot determine, appended to
/// `weakParameters` as "c<k>": a channel that was not always zero whose variation not explained
/// by the other channels and a constant (the offset), 1/(Cov⁻¹)_kk, is below 1e-3 of its mean
/// square — lib/calib's weak rule (eigenvalue below λ_max/1e3) for a regressor. An always-zero
/// channel is not weak: its coefficient has no effect and SGD leaves it at its start value.
/// @param[in] mean, scatter Welford mean and centred scatter Σ(h−h̄)(h−h̄)ᵀ of n samples
void addWeakHkTerms(std::size_t channels, std::uint64_t n, const Eigen::Vector4d& mean,
                    const Eigen::Matrix4d& scatter, std::vector<std::string>& weakParameters);

}  // namespace magcal::daemon
