// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file controller.hpp
/// @brief magcald's control work, everything that is not one sample: signals and the SIGHUP
/// reload, the learned set's checkpoints and the state store's hand-over to its I/O thread,
/// operator commands and the policy's events, and magcal/status (+ sd_notify STATUS=). The run
/// loop calls service() every control slot (~20 ms, and at once on a signal); the rest is
/// bookkeeping the run loop hands over (samples, sensor faults). Control path: allocates.

#include <cstdint>
#include <deque>
#include <functional>
#include <string>
#include <vector>

#include "app/config.hpp"
#include "app/dds_adapter.hpp"
#include "app/health.hpp"
#include "app/log.hpp"
#include "app/orbit_buffer.hpp"
#include "app/policy_runner.hpp"
#include "app/sample_loop.hpp"
#include "app/sample_pipeline.hpp"
#include "app/sample_source.hpp"
#include "app/signals.hpp"
#include "app/state_store.hpp"

namespace magcal::daemon {

/// What the controller works on; every reference must outlive it (the composition root).
struct ControllerParts {
    Config& cfg;  ///< the running configuration: reloadable keys change on SIGHUP
    SignalSet& signals;
    Logger& log;
    Notifier& notifier;
    StateStore& store;
    SampleLoop& loop;
    PolicyRunner& runner;
    DdsAdapter& dds;
    OrbitBuffer& orbit;
    const SamplePipeline& pipeline;
    const SampleSource& source;
    /// The configuration as it would be read now (SIGHUP); the composition root's buildConfig.
    std::function<Result<Config>()> reload;
};

/// The learned set's version numbers at start-up (the state stage).
struct LearnedVersions {
    std::uint64_t learned{0};  ///< the version last persisted (0: none yet)
    std::uint64_t next{2};     ///< the next version a checkpoint takes
};

class Controller {
public:
    Controller(const ControllerParts& parts, LearnedVersions versions, double start_mono_s);

    /// One control slot at `now_mono_s`: signals (+ reload), checkpoint when due, the state
    /// store's service, commands and policy events, magcal/status when due.
    void service(double now_mono_s);

    /// A sample went through the pipeline (ends a sensor-fault streak).
    void onSample(const PipelineStep& step) noexcept;
    /// A failed read: counted; the first of a streak is logged (the driver re-initialises itself
    /// after sensor.reinit_after_faults). No WATCHDOG=1 while no samples flow.
    void onSensorFault(const rm3100::DeviceError& e);

    /// End of the run: the final checkpoint of the learned set, then the pending commands.
    void finish();
    /// Shutdown: the state store's I/O thread drains (bounded by StoreOptions::flushTimeout_s,
    /// logged if exceeded), then STOPPING=1.
    void saveStateThenStopping();

    std::uint64_t sensorFaults() const noexcept { return m_sensorFaults; }
    std::uint64_t learnedVersion() const noexcept { return m_versions.learned; }

private:
    void reloadConfig();
    void checkpoint(double now_mono_s);
    void serviceCommands(double now_mono_s);
    void publishStatus(double now_mono_s);

    ControllerParts m_p;
    PolicyRunner::Sinks m_sinks;
    LearnedVersions m_versions;
    double m_start_s;
    double m_nextStatus_s;
    double m_nextCheckpoint_s;
    double m_lastStatus_s;
    std::uint64_t m_lastSamples{0};
    std::uint64_t m_sensorFaults{0};
    std::uint64_t m_faultStreak{0};
    std::uint64_t m_writeFailuresLogged{0};
    bool m_learnedDirty{false};
    bool m_leapWarned{false};  ///< the leap-second table's end was passed (logged once)
    std::vector<policy::Command> m_commands;
    std::vector<policy::CommandResult> m_results;
    std::vector<policy::Command> m_busy;  ///< taken beyond the slot's share: refused BUSY
    std::uint64_t m_busyRefused{0};       ///< since start-up (logged once per status period)
    std::uint64_t m_busyLogged{0};
    bool m_storeFaultLogged{false};  ///< the storage state last logged (publishStatus)

    /// An ack or a magcal/params sample held until the state it reports is durable.
    struct Held {
        StateStore::DurabilityTicket ticket{};
        double deadline_s{0.0};  ///< [s] monotonic: published then anyway, saying so
        std::int64_t wall_ns{0};
        bool isAck{true};
        policy::CommandResult ack{};
        policy::VersionedSet params{};
    };
    /// Publish what is durable now, in order; with `force` (shutdown, storage failing, past the
    /// deadline) the rest too, an ack's message saying it was not persisted.
    void releaseHeld(double now_mono_s, bool force);
    std::deque<Held> m_held;
    std::vector<policy::VersionedSet> m_paramsToPublish;  ///< from the events being drained
};

}  // namespace magcal::daemon
