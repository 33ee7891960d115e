// SPDX-License-Identifier: Apache-2.0
#include "app/controller.hpp"

#include <algorithm>
#include <cstdio>

#include "app/clock_map.hpp"
#include "app/estimator_state.hpp"
#include "app/store_mapping.hpp"
#include "core/time.hpp"

namespace magcal::daemon {

namespace {

std::int64_t wallclock_ns() noexcept {
    return static_cast<std::int64_t>(std::llround(wallclock_s() * 1e9));
}

}  // namespace

Controller::Controller(const ControllerParts& parts, LearnedVersions versions, double start_mono_s)
    : m_p(parts),
      m_versions(versions),
      m_start_s(start_mono_s),
      m_nextStatus_s(start_mono_s),
      m_nextCheckpoint_s(start_mono_s + parts.cfg.state.checkpoint_s),
      m_lastStatus_s(start_mono_s) {
    // Held with the acks until the state is durable (serviceCommands), so no subscriber sees a
    // version that a kill could still take back.
    m_sinks.publishActive = [this](const policy::VersionedSet& v) {
        m_paramsToPublish.push_back(v);
    };
    m_sinks.publishCompare = [this](const policy::CompareResult& r, std::int64_t wall_unix_ns) {
        m_p.dds.publishCompare(r, wall_unix_ns);
    };
    m_sinks.resetEstimators = [this](const calib::CalibrationParams& p) {
        m_p.loop.resetLearning(p);
        m_learnedDirty = true;
    };
    m_sinks.saveEstimators = [this] {
        m_learnedDirty = true;
        checkpoint(monotonic_s());
    };
}

void Controller::onSample(const PipelineStep& step) noexcept {
    m_faultStreak = 0;
    m_learnedDirty = m_learnedDirty || step.out.learnedChanged;
}

void Controller::onSensorFault(const rm3100::DeviceError& e) {
    ++m_sensorFaults;
    if (++m_faultStreak == 1) {
        m_p.log.warning("sensor fault (" + std::to_string(m_sensorFaults) +
                        " so far): " + rm3100::toError(e).message);
    }
}

void Controller::service(double now) {
    const SignalEvents ev = m_p.signals.poll();
    if (ev.stop) {
        m_p.log.notice("stop requested by signal " + std::to_string(ev.lastSignal));
    }
    if (ev.reload && !m_p.signals.stopRequested()) {
        reloadConfig();
    }
    if (now >= m_nextCheckpoint_s) {
        m_nextCheckpoint_s = now + m_p.cfg.state.checkpoint_s;
        checkpoint(now);  // magcal/params carries the active set only (policy events)
    }
    if (!m_leapWarned && m_p.runner.lastSampleTime_s() >= time::leapTableEnd_unix_s()) {
        // Once: from here TT (and so GCRS) rests on a TAI-UTC nobody has announced yet.
        m_leapWarned = true;
        const auto end = time::formatIso8601(time::leapTableEnd_unix_s(), 0);
        m_p.log.warning("sample time is past the leap-second table's end (" +
                        (end ? *end : std::string("?")) + "): " +
                        (m_p.cfg.frames.allowLeapTableExtrapolation
                             ? "TAI-UTC held at its last value "
                               "(frames.allow_leap_table_extrapolation = true)"
                             : "GCRS refused (frames.allow_leap_table_extrapolation = false)"));
    }
    m_p.store.service(now);
    serviceCommands(now);
    if (now >= m_nextStatus_s) {
        m_nextStatus_s = now + 1.0 / m_p.cfg.dds.statusRate_hz;
        publishStatus(now);
    }
}

void Controller::reloadConfig() {
    Logger& log = m_p.log;
    log.info("SIGHUP: reloading configuration");
    (void)m_p.notifier.reloading();  // sd_notify is best effort: systemd may not listen
    auto next = m_p.reload();
    if (!next) {
        log.error("reload refused, keeping the running configuration: " + next.error().message);
    } else {
        Config& cfg = m_p.cfg;
        const auto diff = diffConfig(cfg, *next);
        for (const auto& key : diff.needRestart) {
            log.warning("reload: " + key + " changed but needs a restart; ignored");
        }
        cfg.log = next->log;
        cfg.state.checkpoint_s = next->state.checkpoint_s;
        cfg.dds.ros2Rate_hz = next->dds.ros2Rate_hz;
        cfg.dds.publishRaw = next->dds.publishRaw;
        cfg.dds.statusRate_hz = next->dds.statusRate_hz;
        m_p.orbit.setLimits(next->orbit.stalenessLimit_s, next->orbit.maxGap_s);
        log.setLevel(cfg.log.levelValue);
        log.info("reloaded: " + std::to_string(diff.changed.size()) + " key(s) changed");
    }
    (void)m_p.notifier.ready("reloaded");
}

void Controller::checkpoint(double now) {
    if (!m_learnedDirty) {
        return;
    }
    const PolicyRunner::Options& ro = m_p.runner.options();
    m_versions.learned = m_versions.next++;
    auto st = learnedToStored(m_p.loop.learned(), m_versions.learned, ro.sensorId, ro.model,
                              "online sgd", wallclock_s(), ro.hkChannels);
    if (auto r = m_p.store.setLearned(st, now); !r) {
        m_p.log.warning("state: learned set v" + std::to_string(m_versions.learned) +
                        " not persisted yet: " + r.error().message);
    }
    // A failure is the store's to retry and report (storageFailing, on magcal/status).
    (void)m_p.store.saveEstimators(estimatorBlobs(m_p.loop, ro.spec, m_versions.learned), now);
    m_learnedDirty = false;
}

void Controller::serviceCommands(double now) {
    m_commands.clear();
    m_results.clear();
    m_busy.clear();
    m_p.dds.takeCommands(m_commands, m_busy);
    m_p.runner.statusTick();  // the observability gate's input, throttled by samples
    const std::int64_t wall_ns = wallclock_ns();
    for (const auto& c : m_busy) {
        // Not executed and not remembered (a retry of this id runs), no log line each: a flood
        // must not become a flood of log lines or state writes.
        policy::CommandResult r;
        r.commandId = c.commandId;
        r.kind = c.kind;
        r.accepted = false;
        r.reason = r.originalReason = policy::AckReason::BUSY;
        r.paramVersion = m_p.runner.policy().active().version;
        r.time_unix_s = m_p.runner.lastSampleTime_s();
        r.message = "busy: more than " + std::to_string(DdsAdapter::COMMAND_EXEC_MAX) +
                    " commands this slot, try again";
        m_p.dds.publishAck(r, wall_ns);
    }
    m_busyRefused += m_busy.size();
    for (const auto& c : m_commands) {
        m_results.push_back(m_p.runner.onCommand(c, now));
    }
    // Events first (persist, queue the params), then the acks: an operator who reads
    // magcal/params after the ack of "activate" sees the new set.
    m_paramsToPublish.clear();
    m_p.runner.drainEvents(m_sinks, wall_ns, now);
    // Both wait for the state they report to be on disk (written, fsynced, renamed, directory
    // fsynced): an acked command survives a kill at any moment after its ack, and a version
    // once published is never handed out again.
    const StateStore::DurabilityTicket ticket = m_p.store.ticket();
    const double deadline_s = now + m_p.store.options().flushTimeout_s;
    for (const auto& v : m_paramsToPublish) {
        m_held.push_back({ticket, deadline_s, wall_ns, false, {}, v});
    }
    m_paramsToPublish.clear();
    for (const auto& r : m_results) {
        m_held.push_back({ticket, deadline_s, wall_ns, true, r, {}});
    }
    releaseHeld(now, false);
}

void Controller::releaseHeld(double now, bool force) {
    while (!m_held.empty()) {
        Held& h = m_held.front();
        const bool durable = m_p.store.durable(h.ticket);
        if (!durable && !force && now < h.deadline_s && !m_p.store.storageFailing()) {
            return;  // later ones hold later tickets: keep the order
        }
        if (h.isAck) {
            if (!durable) {
                // Executed in memory but not on disk: the operator must know a restart may
                // lose it (ACK_MESSAGE_CAPACITY is 96 with the NUL: keep the note whole).
                static constexpr std::string_view NOTE = " [NOT PERSISTED: storage failing]";
                constexpr std::size_t CAP = 95;
                if (h.ack.message.size() + NOTE.size() > CAP) {
                    h.ack.message.resize(CAP - NOTE.size());
                }
                h.ack.message += NOTE;
                m_p.log.warning("command " + std::to_string(h.ack.commandId) +
                                " acked before its state was persisted: " + m_p.store.summary());
            }
            m_p.dds.publishAck(h.ack, h.wall_ns);
        } else {
            m_p.dds.publishParams(h.params);
        }
        m_held.pop_front();
    }
}

void Controller::publishStatus(double now) {
    const Config& cfg = m_p.cfg;
    StateStore& store = m_p.store;
    m_p.runner.statusTick();
    const auto& c = m_p.loop.counters();
    const double dt = std::max(1e-9, now - m_lastStatus_s);
    const double rate = static_cast<double>(c.samples - m_lastSamples) / dt;
    m_lastSamples = c.samples;
    m_lastStatus_s = now;
    char summary[96];
    std::snprintf(summary, sizeof summary, "%.0f samples/s, %llu/%llu accepted, sgd v%llu, %s",
                  rate, static_cast<unsigned long long>(c.accepted),
                  static_cast<unsigned long long>(c.samples),
                  static_cast<unsigned long long>(m_versions.learned),
                  store.storageFailing() ? "storage failing" : "storage ok");
    StatusReport r;
    r.uptime_s = now - m_start_s;
    r.degraded = store.storageFailing() || m_sensorFaults > 0;
    r.sampleRate_Hz = rate;
    r.samples = c.samples;
    r.accepted = c.accepted;
    r.rejects = c.rejects;
    r.deviceFaults = m_sensorFaults;
    r.busErrors = m_p.source.device().health().busErrors;
    r.writeFailures = m_p.dds.writeFailures();
    r.residualRms_nT = m_p.pipeline.recent().rms();
    // The emulated chip (emulator, rm3100-emulated) is flagged as simulated.
    r.simulated = cfg.sensor.driverKind != SensorDriver::RM3100;
    r.orbitStale = m_p.pipeline.lastOrbitStatus() == OrbitStatus::STALE;
    r.storeFault = store.storageFailing();
    r.sensorFault = m_sensorFaults > 0;
    r.shm = m_p.dds.shmEnabled();
    r.policy = m_p.runner.status();
    r.summary = summary;
    // A background write's failure is seen here first; a persist() in backoff logs it too, but
    // a retry that succeeds before the next persist() would leave it unlogged: the operator
    // gets one line when the storage starts failing (with the error) and one when it recovers.
    if (r.storeFault != m_storeFaultLogged) {
        if (r.storeFault) {
            m_p.log.warning("storage failing: " + store.summary());
        } else {
            m_p.log.notice("storage ok again: " + store.summary());
        }
        m_storeFaultLogged = r.storeFault;
    }
    m_p.dds.publishStatus(r);
    (void)m_p.notifier.status(summary);  // best effort, as every sd_notify
    if (m_busyRefused > m_busyLogged) {
        m_p.log.warning("commands: " + std::to_string(m_busyRefused - m_busyLogged) +
                        " refused BUSY since the last status (" + std::to_string(m_busyRefused) +
                        " in all): more than " + std::to_string(DdsAdapter::COMMAND_EXEC_MAX) +
                        " per control slot");
        m_busyLogged = m_busyRefused;
    }
    if (m_p.dds.writeFailures() > m_writeFailuresLogged) {
        m_p.log.warning("dds: " + std::to_string(m_p.dds.writeFailures() - m_writeFailuresLogged) +
                        " write(s) failed since the last status (" +
                        std::to_string(m_p.dds.writeFailures()) + " in all)");
        m_writeFailuresLogged = m_p.dds.writeFailures();
    }
}

void Controller::finish() {
    // At a stop the estimators are saved whenever this run learned from a sample, even when
    // the SGD has not stepped yet (the shadow estimators and the SGD's pre-step state did
    // change), so a restart resumes them and `systemctl stop` always leaves the state on disk.
    const SampleCounters& c = m_p.loop.counters();
    m_learnedDirty = m_learnedDirty || c.sgdSteps > 0 || c.accepted > 0;
    checkpoint(monotonic_s());
    serviceCommands(monotonic_s());
}

void Controller::saveStateThenStopping() {
    const bool saved = m_p.store.flush(monotonic_s());
    if (!saved) {
        m_p.log.error("state not saved at exit: " + m_p.store.summary());
    }
    releaseHeld(monotonic_s(), true);  // every command gets its answer before STOPPING=1
    (void)m_p.notifier.stopping(saved ? "stopping: state saved" : "stopping: state not saved");
}

}  // namespace magcal::daemon
