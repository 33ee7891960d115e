// SPDX-License-Identifier: Apache-2.0
#include "app/setup.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "app/clock_map.hpp"
#include "app/realtime.hpp"
#include "app/store_mapping.hpp"

namespace magcal::daemon {

void openStateStore(std::optional<StateStore>& store, FileSystem& fs, const Config& cfg,
                    Logger& log) {
    StoreOptions so;
    so.dir = resolveStateDir(cfg, std::getenv("STATE_DIRECTORY"));
    so.historyLen = static_cast<std::size_t>(cfg.state.historyLen);
    so.commandHistoryLen = static_cast<std::size_t>(cfg.state.commandHistoryLen);
    so.sensorId = static_cast<std::uint32_t>(cfg.dds.sensorId);  // refuse another sensor's sets
    store.emplace(fs, so);
    // A damaged or unreadable directory is not fatal: the store keeps what it could read.
    const bool clean = store->open();
    (clean ? log.info("state dir " + so.dir + ": " + store->summary())
           : log.warning("state dir " + so.dir + ": " + store->summary()));
}

StartState readStartState(const StateStore& store, std::span<const std::uint32_t> hkIds,
                          Logger& log) {
    StartState s;
    std::uint64_t activeVersion = 1;  // the factory set
    if (store.active()) {
        s.hadActive = true;
        activeVersion = store.active()->version;
        log.info("active parameter set v" + std::to_string(activeVersion) + " (" +
                 store.active()->model + ")");
    } else {
        log.info("no persisted parameter set: using the configured (factory) set");
    }
    s.versions.next = std::max(activeVersion, store.refusedMaxVersion()) + 1;
    if (store.learned()) {
        // Its hk terms matched to the configured channels by channel id, as the policy's
        // restore does, so a changed calibration.hk_channels never applies a coefficient to
        // another channel's regressor.
        s.learnedSet = withConfiguredHk(*store.learned(), hkIds).params;
        s.resumedVersion = store.learned()->version;
        s.versions.next = std::max(s.versions.next, s.resumedVersion + 1);
        s.versions.learned = s.versions.next - 1;
        s.resumed = true;
        log.notice("resuming learning from persisted set v" + std::to_string(s.resumedVersion));
    }
    return s;
}

std::vector<std::filesystem::path> modelDirs(const Config& cfg) {
    std::vector<std::filesystem::path> overrides;
    if (!cfg.field.modelDir.empty()) {
        overrides.emplace_back(cfg.field.modelDir);
    }
    return field::modelSearchPath(overrides, field::SearchEnvironment::from(std::getenv),
                                  field::runningFromBuildTree());
}

Result<field::ModelSet> loadFieldModels(const Config& cfg) {
    auto m = field::ModelSet::load(cfg.field.model, modelDirs(cfg));
    if (!m) {
        return fail(m.error().code, "field.model: " + m.error().message);
    }
    return m;
}

geo::FrameConfig frameConfig(const Config& cfg) {
    geo::FrameConfig fc;
    fc.time.dut1_s = cfg.frames.dut1_s;
    fc.time.allowLeapTableExtrapolation = cfg.frames.allowLeapTableExtrapolation;
    constexpr double ARCSEC = 3.14159265358979323846 / (180.0 * 3600.0);
    fc.xp_rad = cfg.frames.xp_arcsec * ARCSEC;
    fc.yp_rad = cfg.frames.yp_arcsec * ARCSEC;
    fc.refreshInterval_s = cfg.frames.pnRefresh_s;
    return fc;
}

Result<std::unique_ptr<SimSource>> createSimSource(const Config& cfg, std::optional<double> orbits,
                                                   Logger& log) {
    SimSourceOptions so;
    so.scenario = cfg.sim.scenario;
    so.orbits = orbits;
    so.seed = static_cast<std::uint64_t>(cfg.sim.seed);
    so.sensorDeadAfter_s = cfg.sim.sensorDeadAfter_s;
    if (cfg.sim.epochKind == SimEpoch::NOW) {
        so.epoch_unix_s = std::floor(wallclock_s());
    }
    so.modelDirs = modelDirs(cfg);
    so.frames = frameConfig(cfg);
    auto s = SimSource::create(so);
    if (!s) {
        return fail(s.error().code, "sensor (emulator): " + s.error().message);
    }
    const SimSource& src = **s;
    char idText[48];
    std::snprintf(idText, sizeof idText, "REVID 0x%02X, BIST 0x%02X",
                  static_cast<unsigned>(src.device().health().lastRevid),
                  static_cast<unsigned>(src.device().health().lastBist));
    log.info(std::string("sensor: rm3100 emulator, ") + idText + "; scenario " +
             src.scenario().name + ", " + std::to_string(src.totalSamples()) + " samples");
    return s;
}

PacingOptions pacingOptions(const Config& cfg) {
    PacingOptions p;
    p.speed = cfg.sim.speed;
    p.epochNow = cfg.sim.epochKind == SimEpoch::NOW;
    p.orbitFrame = cfg.sim.orbitFrameKind;
    p.orbitDropoutAfter_s = cfg.sim.orbitDropoutAfter_s;
    p.spin_ns = static_cast<std::int64_t>(cfg.realtime.spin_us * 1e3);
    p.spinAdaptive = cfg.realtime.spinAdaptive;
    for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) {
            p.dcmBodySensor(r, c) = cfg.sensor.dcmBodySensor[static_cast<std::size_t>(3 * r + c)];
        }
    }
    return p;
}

calib::ModelSpec modelSpec(const Config& cfg) {
    calib::ModelSpec spec;
    spec.kind = cfg.calibration.modelKind;
    spec.hkCount = static_cast<std::uint8_t>(cfg.calibration.hkChannelIds.size());
    return spec;
}

SampleLoopConfig loopConfig(const Config& cfg, Logger& log) {
    const CalibrationConfig& cal = cfg.calibration;
    SampleLoopConfig lc;
    lc.model = modelSpec(cfg);
    lc.sgd.gainLearningRate = cal.sgdRateGain;
    lc.sgd.biasLearningRate = cal.sgdRateBias;
    lc.sgd.batchSize = static_cast<std::uint32_t>(cal.batchSize);
    lc.sgd.preconditioned = cal.runs.sgdPre;
    lc.sgd.fullFisher = cal.runs.sgdPre;
    lc.screening.maxRelativeMismatch = cal.rejectFraction;
    lc.screening.maxPositionAge_s = cfg.orbit.stalenessLimit_s;
    lc.sensorSigma_nT = cfg.field.sigmaSensor_nT;
    lc.sigmaRefOverride_nT = cfg.field.sigmaRef_nT;
    lc.shadowRls = cal.runs.rls;
    lc.shadowEkf = cal.runs.ekf;
    // +hk: the terms' channels; plain SGD steps d_k with the bias rate (∂S_C/∂d_k = ŷ·h_k has
    // the bias gradient's scale for h ~ 1 unit); sgd-pre has one rate.
    lc.hkChannels.count = lc.model.hkCount;
    for (std::size_t k = 0; k < cal.hkChannelIds.size(); ++k) {
        lc.hkChannels.channel[k] = cal.hkChannelIds[k];
    }
    lc.sgd.hkLearningRate = cal.sgdRateBias;
    lc.screening.rejectPayloadCurrent = payloadScreenOn(cal);
    if (lc.model.hkCount > 0) {
        log.info("calibration model " + cal.model + "+hk: " + std::to_string(lc.model.hkCount) +
                 " housekeeping channel(s); payload screen " +
                 (lc.screening.rejectPayloadCurrent ? "on" : "off") +
                 (lc.shadowRls ? "; the shadow RLS estimates the hk terms too" : ""));
    }
    return lc;
}

DdsAdapter::Options ddsOptions(const Config& cfg, bool simulated, const rm3100::Rm3100& device) {
    DdsAdapter::Options o;
    o.domainId = static_cast<std::uint32_t>(cfg.dds.domain);
    o.config = cfg.dds.configFile;
    // One below the sample loop, so a busy receive thread cannot starve it.
    o.cycloneFifoPriority =
        cfg.realtime.schedFifo ? std::max(1, static_cast<int>(cfg.realtime.priority) - 1) : 0;
    o.simulated = simulated;
    o.dataSimulated = cfg.sensor.driverKind != SensorDriver::RM3100;
    o.sensorId = static_cast<std::uint32_t>(cfg.dds.sensorId);
    o.model = cfg.calibration.modelKind;
    o.hkChannels = cfg.calibration.hkChannelIds;
    o.gain_lsb_per_uT = device.gain_lsb_per_uT();
    o.cycleCount = device.config().cycleCount;
    return o;
}

void announceRunning(const Config& cfg, Notifier& notifier, const StateStore& store,
                     const DdsAdapter& dds, const PacedSimSource* sim, const Rm3100Source* hw,
                     Logger& log) {
    const std::string domain =
        "dds domain " + std::to_string(cfg.dds.domain) + (dds.shmEnabled() ? " (shm)" : " (udp)");
    // sd_notify is best effort: without systemd nobody listens.
    if (sim != nullptr) {
        const SimSource& s = sim->sim();
        const sim::Scenario& sc = s.scenario();
        (void)notifier.ready("running: scenario " + sc.name + ", " + store.summary());
        char speed[32];
        std::snprintf(speed, sizeof speed, "%g", cfg.sim.speed);
        log.notice("magcald running: emulator + simulator '" + sc.name + "' at speed " + speed +
                   "x, " + std::to_string(s.totalSamples()) + " samples (" +
                   std::to_string(s.totalSamples() * sc.sampleInterval_s / s.orbitPeriod_s()) +
                   " orbits); " + domain);
        return;
    }
    (void)notifier.ready("running: " + cfg.sensor.driver + ", " + store.summary());
    char rate[32];
    std::snprintf(rate, sizeof rate, "%.1f Hz",
                  1e9 / static_cast<double>(hw->device().expectedPeriod_ns()));
    log.notice("magcald running: " + cfg.sensor.driver + " (" + hw->summary() + ") at " + rate +
               ", DRDY-driven; adcs/orbit and adcs/housekeeping from DDS; " + domain);
}

void applyRealtime(const Config& cfg, Logger& log) {
    if (cfg.realtime.mlockall) {
        if (auto r = lockMemory(); !r) {
            log.warning("realtime.mlockall: " + r.error().message);
        }
    }
    // Timer slack 1 ns instead of the default 50 µs of a SCHED_OTHER thread: the pacing and
    // DRDY waits wake on time (SCHED_FIFO threads have no slack anyway).
    if (auto r = setTimerSlack(1); !r) {
        log.warning("timer slack: " + r.error().message);
    }
    if (cfg.realtime.cpu >= 0) {
        if (auto r = pinToCpu(static_cast<int>(cfg.realtime.cpu)); !r) {
            log.warning("realtime.cpu: " + r.error().message);
        }
    }
    if (cfg.realtime.schedFifo) {
        if (auto r = setFifoPriority(static_cast<int>(cfg.realtime.priority)); !r) {
            log.warning("realtime.sched_fifo: " + r.error().message);
        }
    }
}

}  // namespace magcal::daemon
