// SPDX-License-Identifier: Apache-2.0
// magcald's composition root: the only place that names the concrete parts. It sets them up as
// named Lifecycle stages in order (setupTopology), wires them (runTopology), runs the one loop
// and tears everything down in reverse. What each part owns: daemon/app/README.md.
#include "app/app.hpp"

#include <cerrno>
#include <cstdio>
#include <memory>
#include <optional>

#include "app/clock_map.hpp"
#include "app/controller.hpp"
#include "app/dds_adapter.hpp"
#include "app/estimator_state.hpp"
#include "app/exit_codes.hpp"
#include "app/file_system.hpp"
#include "app/health.hpp"
#include "app/lifecycle.hpp"
#include "app/log.hpp"
#include "app/orbit_buffer.hpp"
#include "app/paced_sim_source.hpp"
#include "app/policy_runner.hpp"
#include "app/realtime.hpp"
#include "app/rm3100_source.hpp"
#include "app/run_loop.hpp"
#include "app/run_report.hpp"
#include "app/sample_loop.hpp"
#include "app/sample_pipeline.hpp"
#include "app/setup.hpp"
#include "app/signals.hpp"
#include "app/sim_source.hpp"
#include "app/state_store.hpp"

namespace magcal::daemon {

namespace {

/// Every long-lived part, in set-up order; the lifecycle's tear-downs reset them in reverse.
struct Topology {
    Notifier notifier;
    PosixFileSystem fileSystem;
    std::unique_ptr<Rm3100Source> hw;  ///< sensor.driver rm3100 / rm3100-emulated
    std::optional<StateStore> store;
    StartState start;
    std::optional<field::ModelSet> models;
    std::optional<geo::FrameTransformer> frames;
    geo::FrameConfig frameConfig;
    std::unique_ptr<SimSource> sim;  ///< sensor.driver emulator, until `paced` takes it
    std::unique_ptr<DdsAdapter> dds;
    std::unique_ptr<PacedSimSource> paced;  ///< the simulation's sample source
    std::optional<OrbitBuffer> orbit;
    std::optional<HousekeepingHolder> hk;
    std::optional<PolicyRunner> policy;
    std::optional<SampleLoop> loop;

    bool simulated() const noexcept { return !hw; }
    SampleSource& source() noexcept { return hw ? static_cast<SampleSource&>(*hw) : *paced; }
    /// [s] UTC start of the run: the scenario's epoch in simulation, else now.
    double t0_unix_s() const noexcept {
        return paced ? paced->sim().scenario().epoch_unix_s : wallclock_s();
    }
};

template <typename T>
Result<void> keep(std::optional<T>& into, Result<T> made) {
    if (!made) {
        return tl::unexpected<Error>(made.error());
    }
    into.emplace(std::move(*made));
    return {};
}

/// The set-up steps in order (README "Set-up order"); each stage's tear-down undoes it.
void setupTopology(Lifecycle& lc, Topology& t, const Config& cfg, const RunOptions& opt,
                   Logger& log) {
    lc.add(
        "state",
        [&]() -> Result<void> {
            openStateStore(t.store, t.fileSystem, cfg, log);
            t.start = readStartState(*t.store, cfg.calibration.hkChannelIds, log);
            return {};
        },
        [&] {
            if (t.store && !t.store->flush(monotonic_s())) {
                log.error("state not saved at exit: " + t.store->summary());
            }
            t.store.reset();
        });
    lc.add(
        "field", [&] { return keep(t.models, loadFieldModels(cfg)); }, [&] { t.models.reset(); });
    lc.add(
        "frames",
        [&]() -> Result<void> {
            t.frameConfig = frameConfig(cfg);
            auto f = geo::FrameTransformer::create(t.frameConfig);
            if (!f) {
                return fail(f.error().code, "frames: " + f.error().message);
            }
            t.frames.emplace(*f);
            return {};
        },
        [&] { t.frames.reset(); });
    lc.add(
        "sensor",
        [&]() -> Result<void> {
            if (t.hw) {  // opened and probed before everything else (runMagcald)
                log.info("sensor: " + cfg.sensor.driver + ", " + t.hw->summary());
                return {};
            }
            auto s = createSimSource(cfg, opt.orbits, log);
            if (!s) {
                return tl::unexpected<Error>(s.error());
            }
            t.sim = std::move(*s);
            return {};
        },
        [&] {
            t.sim.reset();
            t.hw.reset();
        });
    lc.add(
        "dds",
        [&]() -> Result<void> {
            const rm3100::Rm3100& device = t.hw ? t.hw->device() : t.sim->device();
            auto d = DdsAdapter::create(ddsOptions(cfg, t.simulated(), device), log);
            if (!d) {
                return tl::unexpected<Error>(d.error());
            }
            t.dds = std::move(*d);
            if (t.sim) {  // the simulator side publishes through the adapter
                t.paced = std::make_unique<PacedSimSource>(std::move(t.sim), pacingOptions(cfg),
                                                           *t.frames, t.frameConfig, *t.dds, log);
            }
            return {};
        },
        [&] {
            t.paced.reset();
            t.dds.reset();
        });
    lc.add(
        "estimators",
        [&]() -> Result<void> {
            t.orbit.emplace(static_cast<std::size_t>(cfg.orbit.bufferLen),
                            cfg.orbit.stalenessLimit_s, cfg.orbit.maxGap_s);
            t.hk.emplace(cfg.orbit.hkStalenessLimit_s);
            const SampleLoopConfig loopCfg = loopConfig(cfg, log);
            // The policy decides the set in use: persisted, else the factory set (the
            // scenario's on-board set in simulation, identity on hardware).
            t.policy.emplace(PolicyRunner::optionsFrom(cfg),
                             t.paced ? scenarioFactorySet(t.paced->sim().scenario())
                                     : calib::CalibrationParams{},
                             *t.frames, *t.store, log, t.t0_unix_s());
            t.policy->restore();
            t.loop.emplace(
                *t.models, *t.frames, *t.orbit, loopCfg,
                t.start.resumed ? t.start.learnedSet : t.policy->policy().active().params);
            restoreEstimators(*t.loop, t.store->estimators(), loopCfg.model,
                              t.start.resumed ? t.start.resumedVersion : 0, log);
            return {};
        },
        [&] {
            t.loop.reset();
            t.policy.reset();
        });
    lc.add(
        "realtime",
        [&]() -> Result<void> {
            applyRealtime(cfg, log);
            return {};
        },
        [&] {
            if (cfg.realtime.mlockall) {
                (void)unlockMemory();  // the process ends next; nothing to do on failure
            }
        });
}

/// Wire the set-up parts, run the loop, print the summary, save state. The exit code.
int runTopology(Topology& t, Lifecycle& lifecycle, Config& cfg, const RunOptions& opt,
                SignalSet& signals, Logger& log) {
    SampleSource& source = t.source();
    t.dds->publishStartupParams(t.policy->policy().active(), t.start.resumed || t.start.hadActive,
                                t.t0_unix_s());
    WatchdogPolicy watchdog(t.notifier.watchdogUsec(), 2.0);
    SamplePipeline pipeline(
        PipelineParts{cfg, *t.dds, *t.orbit, *t.hk, *t.loop, *t.policy, t.notifier, watchdog});
    std::optional<SimReport> report;
    if (opt.summaryJson && !t.paced) {
        log.error("--summary-json " + *opt.summaryJson +
                  ": only a simulation run (--sim or sim.scenario) has a summary to write");
        lifecycle.stop();
        return exit_code::USAGE;
    }
    if (t.paced) {
        report.emplace(*t.paced, *t.loop, pipeline, t.policy->policy().active().params,
                       cfg.calibration.hkChannelIds);
    } else {
        t.hw->setSpin(static_cast<std::int64_t>(cfg.realtime.spin_us * 1e3),
                      cfg.realtime.spinAdaptive);
    }
    announceRunning(cfg, t.notifier, *t.store, *t.dds, t.paced.get(), t.hw.get(), log);
    const double start = monotonic_s();
    Controller controller(
        ControllerParts{cfg, signals, log, t.notifier, *t.store, *t.loop, *t.policy, *t.dds,
                        *t.orbit, pipeline, source, [&opt] { return buildConfig(opt); }},
        t.start.versions, start);
    RunLoop loop(source, pipeline, controller, signals, report ? &*report : nullptr);
    int exitCode = loop.run(start, opt.duration_s);
    if (report && opt.summaryJson) {
        if (auto w = report->writeJson(*opt.summaryJson, monotonic_s() - start,
                                       controller.sensorFaults());
            !w) {
            log.error(w.error().message);
            exitCode = exitCode == 0 ? exit_code::RUNTIME : exitCode;
        } else {
            log.info("summary written to " + *opt.summaryJson);
        }
    }
    if (opt.summary) {
        const double wall_s = monotonic_s() - start;
        if (report) {
            report->print(wall_s, controller.sensorFaults());
        } else {
            printHardwareSummary(cfg.sensor.driver, t.loop->counters(), wall_s,
                                 controller.sensorFaults(), t.hw->device().health(),
                                 t.hw->clockMap());
        }
    }
    controller.saveStateThenStopping();
    lifecycle.stop();
    log.info("magcald stopped");
    return exitCode;
}

}  // namespace

int runMagcald(const RunOptions& opt) {
    // Signals first: the mask must be blocked before any thread exists (DDS, iceoryx).
    auto signals = SignalSet::create();
    if (!signals) {
        std::fprintf(stderr, "<3>magcald: %s\n", signals.error().message.c_str());
        return exit_code::RUNTIME;
    }
    // Configuration: parse and validate, fail fast naming the bad key.
    auto cfgR = buildConfig(opt);
    if (!cfgR) {
        std::fprintf(stderr, "<3>magcald: %s\n", cfgR.error().message.c_str());
        return exit_code::CONFIG;
    }
    Config cfg = std::move(*cfgR);
    Logger log(cfg.log.levelValue);
    Topology t;
    // The hardware path (rm3100, or rm3100-emulated: the emulated chip in real time behind the
    // same DRDY-driven source) opens and probes the sensor before anything else, so a missing
    // device fails at once naming it and its key.
    if (cfg.sensor.driverKind != SensorDriver::EMULATOR) {
        auto opened = cfg.sensor.driverKind == SensorDriver::RM3100_EMULATED
                          ? Rm3100Source::openEmulated(cfg.sensor, EmulatedSensorOptions{})
                          : Rm3100Source::open(cfg.sensor);
        if (!opened) {
            log.error("magcald: " + opened.error().message);
            return exit_code::forSensorError(opened.error().code);
        }
        t.hw = std::move(*opened);
    }
    Lifecycle lifecycle;
    lifecycle.setObserver([&](std::string_view stage, bool up) {
        log.debug(std::string(up ? "set up: " : "tear down: ") + std::string(stage));
    });
    setupTopology(lifecycle, t, cfg, opt, log);
    if (auto up = lifecycle.start(); !up) {
        log.error("magcald: start-up failed: " + up.error().message);
        (void)t.notifier.failure(EIO, up.error().message);  // best effort, as every sd_notify
        return exit_code::forStartupError(up.error().code);
    }
    return runTopology(t, lifecycle, cfg, opt, *signals, log);
}

}  // namespace magcal::daemon
