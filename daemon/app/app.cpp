// SPDX-License-Identifier: Apache-2.0
// magcald's composition root (design.md "Daemon"; set-up order in daemon/app/README.md).
#include "app/app.hpp"

#include <algorithm>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "app/bytes.hpp"
#include "app/command_service.hpp"
#include "app/estimator_state.hpp"
#include "app/file_system.hpp"
#include "app/health.hpp"
#include "app/lifecycle.hpp"
#include "app/log.hpp"
#include "app/orbit_buffer.hpp"
#include "app/policy_runner.hpp"
#include "app/realtime.hpp"
#include "app/rm3100_source.hpp"
#include "app/sample_loop.hpp"
#include "app/sample_pipeline.hpp"
#include "app/signals.hpp"
#include "app/sim_source.hpp"
#include "app/state_store.hpp"
#include "app/wake_lead.hpp"
#include "dds/names.hpp"
#include "dds/participant.hpp"
#include "dds/reader.hpp"
#include "dds/ros2.hpp"
#include "dds/topics.hpp"
#include "dds/writer.hpp"
#include "field/model_catalogue.hpp"
#include "geo/transformer.hpp"

namespace magcal::daemon {

namespace {

constexpr int EXIT_OK = 0;
constexpr int EXIT_BAD_INPUT = 1;
constexpr int EXIT_FAILURE_RUNTIME = 3;

double monotonic_s() {
    using namespace std::chrono;
    return duration<double>(steady_clock::now().time_since_epoch()).count();
}

double wallclock_s() {
    using namespace std::chrono;
    return duration<double>(system_clock::now().time_since_epoch()).count();
}

std::int64_t toNs(double t_s) {
    return static_cast<std::int64_t>(std::llround(t_s * 1e9));
}

/// A stored set with its hk terms matched to the configured channels by channel id
/// (withConfiguredHk, as the policy's restore does), so a changed calibration.hk_channels never
/// applies a coefficient to another channel's regressor.
calib::CalibrationParams fromStored(const StoredParameterSet& s,
                                    std::span<const std::uint32_t> hkChannels) {
    return withConfiguredHk(s, hkChannels).params;
}

/// hkChannels[k] (idl HkChannel) is recorded with hk term k, for fromStored on the next start.
StoredParameterSet toStored(const calib::CalibrationParams& p, std::uint64_t version,
                            std::uint32_t sensorId, const std::string& model, ParamOrigin origin,
                            const std::string& reason, double t_unix_s,
                            std::span<const std::uint32_t> hkChannels) {
    StoredParameterSet s;
    s.version = version;
    s.sensorId = sensorId;
    s.model = model;
    for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) {
            s.matrix[static_cast<std::size_t>(3 * r + c)] = p.matrix(r, c);
        }
        s.offset_S_nT[static_cast<std::size_t>(r)] = p.offset_nT[r];
    }
    for (int k = 0; k < p.hkCount; ++k) {
        HkTerm t;
        const auto ku = static_cast<std::size_t>(k);
        t.channel = ku < hkChannels.size() ? hkChannels[ku] : 0U;
        for (int i = 0; i < 3; ++i) {
            t.coeff_S_nT_per_unit[static_cast<std::size_t>(i)] = p.hk_nT_per_unit(i, k);
        }
        s.hk.push_back(t);
    }
    s.origin = origin;
    s.reason = reason;
    s.activated_unix_s = t_unix_s;
    s.validationRms_nT = std::nan("");
    return s;
}

/// A set for the summary: calib::formatSet, then each hk term labelled with its channel and
/// unit (nT per the channel's unit: nT/A, nT/(A m2), nT/degC; nT/unit for aux channels), e.g.
/// `...; payload_current_A=-848.75,1234.21,556.87 nT/A`.
std::string summarySet(const calib::CalibrationParams& p, std::span<const std::uint32_t> hkIds) {
    std::string t = calib::formatSet(p);
    for (int k = 0; k < p.hkCount; ++k) {
        const auto ku = static_cast<std::size_t>(k);
        const std::string_view name = hkChannelName(ku < hkIds.size() ? hkIds[ku] : 0U);
        const std::string_view suffix = name.substr(name.rfind('_') + 1);
        const char* unit = suffix == "A"     ? "nT/A"
                           : suffix == "Am2" ? "nT/(A m2)"
                           : suffix == "C"   ? "nT/degC"
                                             : "nT/unit";
        char buf[160];
        std::snprintf(buf, sizeof buf, "; %.*s=%.2f,%.2f,%.2f %s", static_cast<int>(name.size()),
                      name.data(), p.hk_nT_per_unit(0, k), p.hk_nT_per_unit(1, k),
                      p.hk_nT_per_unit(2, k), unit);
        t += buf;
    }
    return t;
}

/// The Cyclone DDS threads that receive and deliver (recv; dq.builtins, dq.user) and handle
/// timed events (tev): their
/// Domain/Threads/Thread[@Name]/Scheduling (Cyclone 0.10 ddsi_cfgelems.h; class realtime is
/// SCHED_FIFO), appended to `config` (CYCLONEDDS_URI syntax; empty: $CYCLONEDDS_URI, which
/// dds::effectiveConfig would otherwise read, is kept first).
std::string withFifoCycloneThreads(std::string config, int priority) {
    if (config.empty()) {
        if (const char* env = std::getenv("CYCLONEDDS_URI"); env != nullptr) {
            config = env;
        }
    }
    std::string xml = "<CycloneDDS><Domain id=\"any\"><Threads>";
    // Only the names Cyclone validates: "recvUC"/"recvMC" are refused as unknown threads.
    for (const char* name : {"recv", "tev", "dq.builtins", "dq.user"}) {
        xml += std::string("<Thread Name=\"") + name +
               "\"><Scheduling><Class>realtime</Class><Priority>" + std::to_string(priority) +
               "</Priority></Scheduling></Thread>";
    }
    xml += "</Threads></Domain></CycloneDDS>";
    return config.empty() ? xml : config + "," + xml;
}

magcal_ModelKind toIdl(calib::ModelKind k) {
    switch (k) {
        case calib::ModelKind::BIAS:
            return magcal_MODEL_BIAS;
        case calib::ModelKind::SYM:
            return magcal_MODEL_SYM;
        case calib::ModelKind::DIAG:
        default:
            return magcal_MODEL_DIAG;
    }
}

using Stats = ResidualTally;  // Table 2 columns (sample_pipeline.hpp)

/// What the summary evaluates: the accepted samples of the last orbit. Preallocated.
struct EvalSample {
    std::array<double, 3> raw{};
    std::array<double, calib::MAX_HK> hk{};  ///< +hk: the sample's regressors (SampleInput::hk)
    std::uint8_t hkCount{0};
    double ref{0.0};
    double trueMag{0.0};  ///< |B_true| in the sensor frame, noise-free [nT]
};

}  // namespace

Result<Config> buildConfig(const RunOptions& opt) {
    Config cfg = defaultConfig();
    if (opt.configFile) {
        auto loaded = loadConfigFile(*opt.configFile);
        if (!loaded) {
            return tl::unexpected<Error>(loaded.error());
        }
        cfg = std::move(*loaded);
    }
    const auto set = [&](std::string_view key, const std::string& value,
                         std::string_view flag) -> Result<void> {
        auto r = setConfigValue(cfg, key, value);
        if (!r) {
            return fail(r.error().code, std::string(flag) + ": " + r.error().message);
        }
        return {};
    };
    Result<void> r;
    if (opt.sim && r) {
        r = set("sim.scenario", *opt.sim, "--sim");
        if (r) {
            r = set("sensor.driver", "emulator", "--sim");
        }
    }
    if (opt.speed && r) {
        char buf[32];
        const auto res = std::to_chars(buf, buf + sizeof buf, *opt.speed);
        r = set("sim.speed", std::string(buf, res.ptr), "--speed");
    }
    if (opt.stateDir && r) {
        r = set("state.dir", *opt.stateDir, "--state-dir");
    }
    if (opt.ddsConfig && r) {
        r = set("dds.config_file", *opt.ddsConfig, "--dds-config");
    }
    if (opt.logLevel && r) {
        r = set("log.level", *opt.logLevel, "--log-level");
    }
    if (opt.domain && r) {
        r = set("dds.domain", std::to_string(*opt.domain), "--domain");
    }
    if (!r) {
        return tl::unexpected<Error>(r.error());
    }
    return cfg;
}

int runMagcald(const RunOptions& opt) {
    // 0. Signals first: the mask must be blocked before any thread exists (DDS, iceoryx).
    auto signals = SignalSet::create();
    if (!signals) {
        std::fprintf(stderr, "<3>magcald: %s\n", signals.error().message.c_str());
        return EXIT_BAD_INPUT;
    }
    // 1. Configuration: parse and validate, fail fast naming the bad key.
    auto cfgR = buildConfig(opt);
    if (!cfgR) {
        std::fprintf(stderr, "<3>magcald: %s\n", cfgR.error().message.c_str());
        return EXIT_BAD_INPUT;
    }
    Config cfg = std::move(*cfgR);
    // 2. Log.
    Logger log(*parseLogLevel(cfg.log.level));
    // The hardware path (rm3100, or rm3100-emulated: the emulated chip in real time behind the
    // same DRDY-driven source) opens and probes the sensor before anything else, so a missing
    // device fails at once naming it and its key.
    const bool simulated = cfg.sensor.driver == "emulator";
    std::unique_ptr<Rm3100Source> hw;
    if (!simulated) {
        auto opened = cfg.sensor.driver == "rm3100-emulated"
                          ? Rm3100Source::openEmulated(cfg.sensor, EmulatedSensorOptions{})
                          : Rm3100Source::open(cfg.sensor);
        if (!opened) {
            log.error("magcald: " + opened.error().message);
            return EXIT_BAD_INPUT;
        }
        hw = std::move(*opened);
    }
    Notifier notifier;
    PosixFileSystem fileSystem;

    // The parts, in set-up order (their lifetimes end in reverse, via the lifecycle).
    std::optional<StateStore> store;
    std::optional<field::ModelSet> models;
    std::optional<geo::FrameTransformer> frames;
    std::unique_ptr<SimSource> source;
    std::optional<dds::Participant> participant;
    std::optional<dds::Writer<magcal_MagRaw>> rawWriter;
    std::optional<dds::Writer<magcal_MagCalibrated>> calWriter;
    std::optional<dds::Writer<magcal_CalibrationParams>> paramsWriter;
    std::optional<dds::Writer<magcal_Status>> statusWriter;
    std::optional<dds::Writer<sensor_msgs_msg_dds__MagneticField_>> rosWriter;
    std::optional<dds::Reader<magcal_OrbitState>> orbitReader;
    std::optional<dds::Reader<magcal_Housekeeping>> hkReader;
    std::optional<dds::Writer<magcal_OrbitState>> simOrbitWriter;
    std::optional<dds::Writer<magcal_Housekeeping>> simHkWriter;
    std::optional<OrbitBuffer> orbit;
    std::optional<HousekeepingHolder> hk;
    std::optional<SampleLoop> loop;
    std::optional<CommandService> commands;  // policy (issue 8): command/ack/compare/sun topics
    std::optional<PolicyRunner> policyRunner;
    std::optional<SunEphemeris> simSun;
    geo::FrameConfig simFrameConfig;  // the simulator side's frames (sim.orbit_frame)

    calib::ModelSpec spec;
    spec.kind = cfg.calibration.model == "bias"  ? calib::ModelKind::BIAS
                : cfg.calibration.model == "sym" ? calib::ModelKind::SYM
                                                 : calib::ModelKind::DIAG;
    // +hk (calibration.hk_channels): one bias term per channel, in the list's order.
    spec.hkCount = static_cast<std::uint8_t>(cfg.calibration.hkChannels.size());
    // Their idl HkChannel ids: recorded with stored sets and labelling the terms on magcal/params.
    const std::vector<std::uint32_t> hkIds = PolicyRunner::optionsFrom(cfg, spec).hkChannels;
    calib::CalibrationParams activeSet;   // factory: identity
    calib::CalibrationParams learnedSet;  // where learning starts (or resumes)
    std::uint64_t activeVersion = 1;
    std::uint64_t nextVersion = 2;
    bool resumed = false;

    Lifecycle lifecycle;
    lifecycle.setObserver([&](std::string_view stage, bool up) {
        log.debug(std::string(up ? "set up: " : "tear down: ") + std::string(stage));
    });
    lifecycle.add(
        "state",
        [&]() -> Result<void> {
            StoreOptions so;
            so.dir = resolveStateDir(cfg, std::getenv("STATE_DIRECTORY"));
            so.historyLen = static_cast<std::size_t>(cfg.state.historyLen);
            so.commandHistoryLen = static_cast<std::size_t>(cfg.state.commandHistoryLen);
            store.emplace(fileSystem, so);
            const bool clean = store->open();
            (clean ? log.info("state dir " + so.dir + ": " + store->summary())
                   : log.warning("state dir " + so.dir + ": " + store->summary()));
            if (store->active()) {
                activeSet = fromStored(*store->active(), hkIds);
                activeVersion = store->active()->version;
                log.info("active parameter set v" + std::to_string(activeVersion) + " (" +
                         store->active()->model + ")");
            } else {
                log.info("no persisted parameter set: using the configured (factory) set");
            }
            learnedSet = activeSet;
            nextVersion = activeVersion + 1;
            if (store->learned()) {
                learnedSet = fromStored(*store->learned(), hkIds);
                nextVersion = std::max(nextVersion, store->learned()->version + 1);
                resumed = true;
                log.notice("resuming learning from persisted set v" +
                           std::to_string(store->learned()->version));
            }
            return {};
        },
        [&] {
            if (store && !store->flush(monotonic_s())) {
                log.error("state not saved at exit: " + store->summary());
            }
            store.reset();
        });
    // Shutdown: the state store's I/O thread drains (bounded by StoreOptions::flushTimeout_s,
    // logged if exceeded) before STOPPING=1; the tear-down's flush() then has nothing left.
    const auto saveStateThenStopping = [&] {
        const bool saved = !store || store->flush(monotonic_s());
        if (!saved) {
            log.error("state not saved at exit: " + store->summary());
        }
        (void)notifier.stopping(saved ? "stopping: state saved" : "stopping: state not saved");
    };
    lifecycle.add(
        "field",
        [&]() -> Result<void> {
            std::vector<std::filesystem::path> overrides;
            if (!cfg.field.modelDir.empty()) {
                overrides.emplace_back(cfg.field.modelDir);
            }
            const char* env = std::getenv("GEOGRAPHICLIB_MAGNETIC_PATH");
            const auto dirs = field::modelSearchPath(overrides, env != nullptr ? env : "");
            auto m = field::ModelSet::load(cfg.field.model, dirs);
            if (!m) {
                return fail(m.error().code, "field.model: " + m.error().message);
            }
            models.emplace(std::move(*m));
            return {};
        },
        [&] { models.reset(); });
    lifecycle.add(
        "frames",
        [&]() -> Result<void> {
            geo::FrameConfig fc;
            fc.time.dut1_s = cfg.frames.dut1_s;
            fc.time.allowLeapTableExtrapolation = cfg.frames.allowLeapTableExtrapolation;
            constexpr double ARCSEC = 3.14159265358979323846 / (180.0 * 3600.0);
            fc.xp_rad = cfg.frames.xp_arcsec * ARCSEC;
            fc.yp_rad = cfg.frames.yp_arcsec * ARCSEC;
            fc.refreshInterval_s = cfg.frames.pnRefresh_s;
            auto f = geo::FrameTransformer::create(fc);
            if (!f) {
                return fail(f.error().code, "frames: " + f.error().message);
            }
            frames.emplace(*f);
            simFrameConfig = fc;
            return {};
        },
        [&] { frames.reset(); });
    lifecycle.add(
        "sensor",
        [&]() -> Result<void> {
            if (hw) {
                log.info("sensor: " + cfg.sensor.driver + ", " + hw->summary());
                return {};
            }
            SimSourceOptions so;
            so.scenario = cfg.sim.scenario;
            so.orbits = opt.orbits;
            so.seed = static_cast<std::uint64_t>(cfg.sim.seed);
            so.sensorDeadAfter_s = cfg.sim.sensorDeadAfter_s;
            if (cfg.sim.epoch == "now") {
                so.epoch_unix_s = std::floor(wallclock_s());
            }
            const char* env = std::getenv("GEOGRAPHICLIB_MAGNETIC_PATH");
            std::vector<std::filesystem::path> overrides;
            if (!cfg.field.modelDir.empty()) {
                overrides.emplace_back(cfg.field.modelDir);
            }
            so.modelDirs = field::modelSearchPath(overrides, env != nullptr ? env : "");
            auto s = SimSource::create(so);
            if (!s) {
                return fail(s.error().code, "sensor (emulator): " + s.error().message);
            }
            source = std::move(*s);
            char idText[48];
            std::snprintf(idText, sizeof idText, "REVID 0x%02X, BIST 0x%02X",
                          static_cast<unsigned>(source->device().health().lastRevid),
                          static_cast<unsigned>(source->device().health().lastBist));
            log.info(std::string("sensor: rm3100 emulator, ") + idText + "; scenario " +
                     source->scenario().name + ", " + std::to_string(source->totalSamples()) +
                     " samples");
            return {};
        },
        [&] {
            source.reset();
            hw.reset();
        });
    int cycloneFifo = 0;  // SCHED_FIFO priority given to Cyclone's threads (0: none)
    lifecycle.add(
        "dds",
        [&]() -> Result<void> {
            dds::ParticipantOptions po;
            po.domainId = static_cast<std::uint32_t>(cfg.dds.domain);
            po.config = cfg.dds.configFile;
            if (cfg.realtime.schedFifo) {
                // Cyclone's own threads (receive, timed events, delivery) get SCHED_FIFO one
                // below the sample loop, through its configuration: they exist before the
                // realtime step makes the main thread FIFO, and do not inherit it.
                const int prio = std::max(1, static_cast<int>(cfg.realtime.priority) - 1);
                if (auto ok = fifoPermitted(prio); !ok) {
                    log.warning("realtime.sched_fifo: Cyclone DDS threads stay as they are: " +
                                ok.error().message);
                } else {
                    po.config = withFifoCycloneThreads(po.config, prio);
                    cycloneFifo = prio;
                }
            }
            po.onWarning = [&](std::string_view w) { log.warning(std::string(w)); };
            auto p = dds::Participant::create(po);
            if (!p) {
                return tl::unexpected<Error>(p.error());
            }
            if (cycloneFifo > 0) {
                // With multiple receive threads Cyclone names them recvMC/recvUC, names its
                // configuration refuses: they get SCHED_FIFO by thread id.
                std::string err;
                const int n = fifoThreadsNamed({"recvMC", "recvUC"}, cycloneFifo, err);
                log.info(
                    "realtime.sched_fifo: Cyclone DDS threads recv, tev, dq.builtins, "
                    "dq.user (configuration) and " +
                    std::to_string(n) + " of recvMC/recvUC (by thread id) at SCHED_FIFO " +
                    std::to_string(cycloneFifo) + (err.empty() ? "" : "; " + err));
            }
            participant.emplace(std::move(*p));
#define MAGCAL_MAKE(var, expr)                          \
    {                                                   \
        auto made = (expr);                             \
        if (!made) {                                    \
            return tl::unexpected<Error>(made.error()); \
        }                                               \
        var.emplace(std::move(*made));                  \
    }
            MAGCAL_MAKE(rawWriter, dds::Writer<magcal_MagRaw>::create(*participant));
            MAGCAL_MAKE(calWriter, dds::Writer<magcal_MagCalibrated>::create(*participant));
            MAGCAL_MAKE(paramsWriter, dds::Writer<magcal_CalibrationParams>::create(*participant));
            MAGCAL_MAKE(statusWriter, dds::Writer<magcal_Status>::create(*participant));
            MAGCAL_MAKE(rosWriter,
                        dds::Writer<sensor_msgs_msg_dds__MagneticField_>::create(*participant));
            MAGCAL_MAKE(orbitReader, dds::Reader<magcal_OrbitState>::create(*participant));
            MAGCAL_MAKE(hkReader, dds::Reader<magcal_Housekeeping>::create(*participant));
            // The simulator side: its own writers of the ADCS inputs, so the daemon consumes
            // them through the real DDS input path. On the hardware path they come only from
            // other processes.
            if (simulated) {
                MAGCAL_MAKE(simOrbitWriter, dds::Writer<magcal_OrbitState>::create(*participant));
                MAGCAL_MAKE(simHkWriter, dds::Writer<magcal_Housekeeping>::create(*participant));
            }
            MAGCAL_MAKE(commands, CommandService::create(*participant, simulated));
#undef MAGCAL_MAKE
            return {};
        },
        [&] {
            commands.reset();
            simHkWriter.reset();
            simOrbitWriter.reset();
            hkReader.reset();
            orbitReader.reset();
            rosWriter.reset();
            statusWriter.reset();
            paramsWriter.reset();
            calWriter.reset();
            rawWriter.reset();
            participant.reset();
        });
    lifecycle.add(
        "estimators",
        [&]() -> Result<void> {
            orbit.emplace(static_cast<std::size_t>(cfg.orbit.bufferLen), cfg.orbit.stalenessLimit_s,
                          cfg.orbit.maxGap_s);
            hk.emplace(cfg.orbit.hkStalenessLimit_s);
            SampleLoopConfig lc;
            lc.model = spec;
            lc.sgd.gainLearningRate = cfg.calibration.sgdRateGain;
            lc.sgd.biasLearningRate = cfg.calibration.sgdRateBias;
            lc.sgd.batchSize = static_cast<std::uint32_t>(cfg.calibration.batchSize);
            const bool pre =
                std::find(cfg.calibration.estimators.begin(), cfg.calibration.estimators.end(),
                          "sgd-pre") != cfg.calibration.estimators.end();
            lc.sgd.preconditioned = pre;
            lc.sgd.fullFisher = pre;
            lc.screening.maxRelativeMismatch = cfg.calibration.rejectFraction;
            lc.screening.maxPositionAge_s = cfg.orbit.stalenessLimit_s;
            lc.sensorSigma_nT = cfg.field.sigmaSensor_nT;
            lc.sigmaRefOverride_nT = cfg.field.sigmaRef_nT;
            lc.shadowRls =
                std::find(cfg.calibration.estimators.begin(), cfg.calibration.estimators.end(),
                          "rls") != cfg.calibration.estimators.end();
            // +hk: the terms' channels; plain SGD steps d_k with the bias rate (∂S_C/∂d_k =
            // ŷ·h_k has the bias gradient's scale for h ~ 1 unit); sgd-pre has one rate.
            lc.hkChannels.count = spec.hkCount;
            for (std::size_t k = 0; k < cfg.calibration.hkChannels.size(); ++k) {
                lc.hkChannels.channel[k] = hkChannelFromName(cfg.calibration.hkChannels[k]);
            }
            lc.sgd.hkLearningRate = cfg.calibration.sgdRateBias;
            lc.screening.rejectPayloadCurrent = payloadScreenOn(cfg.calibration);
            if (spec.hkCount > 0) {
                log.info("calibration model " + cfg.calibration.model + "+hk: " +
                         std::to_string(spec.hkCount) + " housekeeping channel(s); payload " +
                         "screen " + (lc.screening.rejectPayloadCurrent ? "on" : "off") +
                         (lc.shadowRls ? "; the shadow RLS estimates the hk terms too" : ""));
            }
            // The policy decides the active set (persisted, else the scenario's on-board set).
            // Factory set: the scenario's on-board set in simulation, identity on hardware.
            policyRunner.emplace(
                PolicyRunner::optionsFrom(cfg, spec),
                simulated ? scenarioFactorySet(source->scenario()) : calib::CalibrationParams{},
                *frames, *store, log, simulated ? source->scenario().epoch_unix_s : wallclock_s());
            policyRunner->restore();
            activeSet = policyRunner->policy().active().params;
            activeVersion = policyRunner->policy().active().version;
            learnedSet = resumed ? learnedSet : activeSet;
            if (simulated) {
                simSun.emplace(*frames);
            }
            loop.emplace(*models, *frames, *orbit, lc, activeSet, learnedSet);
            restoreEstimators(*loop, store->estimators(), spec,
                              resumed ? store->learned()->version : 0, log);
            return {};
        },
        [&] {
            loop.reset();
            simSun.reset();
            policyRunner.reset();
        });
    lifecycle.add(
        "realtime",
        [&]() -> Result<void> {
            if (cfg.realtime.mlockall) {
                if (auto r = lockMemory(); !r) {
                    log.warning("realtime.mlockall: " + r.error().message);
                }
            }
            // Timer slack 1 ns instead of the default 50 µs of a SCHED_OTHER thread: the pacing
            // and DRDY waits wake on time (SCHED_FIFO threads have no slack anyway).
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
            return {};
        },
        [&] {
            if (cfg.realtime.mlockall) {
                (void)unlockMemory();
            }
        });

    if (auto up = lifecycle.start(); !up) {
        log.error("magcald: start-up failed: " + up.error().message);
        (void)notifier.failure(EIO, up.error().message);
        return EXIT_BAD_INPUT;
    }

    const std::uint32_t sensorId = static_cast<std::uint32_t>(cfg.dds.sensorId);
    rm3100::Rm3100& device = simulated ? source->device() : hw->device();
    const double t0 = simulated ? source->scenario().epoch_unix_s : wallclock_s();

    // The set in use at start-up on magcal/params, with the mapping every activation uses
    // (policy_runner.hpp toIdl); a start-up set is published without a parent, stamped t0.
    {
        magcal_CalibrationParams m;
        toIdl(policyRunner->policy().active(), sensorId, toIdl(spec.kind),
              resumed || store->active() ? magcal_ORIGIN_RESTORED : magcal_ORIGIN_FACTORY, m,
              hkIds);
        m.parent_version = 0;
        m.created_time_unix_ns = m.activated_time_unix_ns = toNs(t0);
        m.estimator = magcal_ESTIMATOR_NONE;
        (void)paramsWriter->write(m);
    }

    WatchdogPolicy watchdog(notifier.watchdogUsec(), 2.0);
    if (simulated) {
        const sim::Scenario& sc = source->scenario();
        (void)notifier.ready("running: scenario " + sc.name + ", " + store->summary());
        log.notice(
            "magcald running: emulator + simulator '" + sc.name + "' at speed " +
            [&] {
                char b[32];
                std::snprintf(b, sizeof b, "%g", cfg.sim.speed);
                return std::string(b);
            }() +
            "x, " + std::to_string(source->totalSamples()) + " samples (" +
            std::to_string(source->totalSamples() * sc.sampleInterval_s / source->orbitPeriod_s()) +
            " orbits); dds domain " + std::to_string(cfg.dds.domain) +
            (participant->shmEnabled() ? " (shm)" : " (udp)"));
    } else {
        (void)notifier.ready("running: " + cfg.sensor.driver + ", " + store->summary());
        char rate[32];
        std::snprintf(rate, sizeof rate, "%.1f Hz",
                      1e9 / static_cast<double>(device.expectedPeriod_ns()));
        log.notice("magcald running: " + cfg.sensor.driver + " (" + hw->summary() + ") at " + rate +
                   ", DRDY-driven; adcs/orbit and adcs/housekeeping from DDS; dds domain " +
                   std::to_string(cfg.dds.domain) +
                   (participant->shmEnabled() ? " (shm)" : " (udp)"));
    }

    const double wallStart = monotonic_s();
    double nextStatus = wallStart;
    double nextCheckpoint = wallStart + cfg.state.checkpoint_s;
    std::uint64_t sensorFaults = 0;
    std::uint64_t faultStreak = 0;
    std::uint64_t lastSamples = 0;
    double lastStatusWall = wallStart;
    bool learnedDirty = false;
    std::uint64_t learnedVersion = resumed ? nextVersion - 1 : 0;
    int exitCode = EXIT_OK;
    bool pendingReload = false;  // SIGHUP seen while waiting

    auto checkpoint = [&](double now) {
        if (!learnedDirty) {
            return;
        }
        learnedVersion = nextVersion++;
        auto st = toStored(loop->learned(), learnedVersion, sensorId,
                           cfg.calibration.model + (spec.hkCount > 0 ? "+hk" : ""),
                           ParamOrigin::LEARNED, "online sgd", wallclock_s(), hkIds);
        if (auto r = store->setLearned(st, now); !r) {
            log.warning("state: learned set v" + std::to_string(learnedVersion) +
                        " not persisted yet: " + r.error().message);
        }
        (void)store->saveEstimators(estimatorBlobs(*loop, spec, learnedVersion), now);
        learnedDirty = false;
    };

    PolicyRunner::Sinks policySinks;
    policySinks.publishActive = [&](const policy::VersionedSet& v, magcal_ParamOrigin origin) {
        magcal_CalibrationParams m;
        toIdl(v, sensorId, toIdl(spec.kind), origin, m, hkIds);
        (void)paramsWriter->write(m);
        activeVersion = v.version;
    };
    policySinks.resetEstimators = [&](const calib::CalibrationParams& p) {
        loop->resetLearning(p);
        learnedDirty = true;
    };
    policySinks.setActive = [&](const calib::CalibrationParams& p) { loop->setActive(p); };
    policySinks.saveEstimators = [&] {
        learnedDirty = true;
        checkpoint(monotonic_s());
    };

    // The daemon side of every sample, one copy for both paths (sample_pipeline.hpp).
    SamplePipeline pipeline(PipelineParts{cfg, *orbitReader, *hkReader, *orbit, *hk, *loop,
                                          *policyRunner, *commands, *rawWriter, *calWriter,
                                          *rosWriter, notifier, watchdog, sensorId,
                                          device.gain_lsb_per_uT(), device.config().cycleCount});

    // A failed read: counted; the first of a streak is logged (the driver re-initialises itself
    // after sensor.reinit_after_faults). No WATCHDOG=1 while no samples flow.
    auto onSensorFault = [&](const rm3100::DeviceError& e) {
        ++sensorFaults;
        if (++faultStreak == 1) {
            log.warning("sensor fault (" + std::to_string(sensorFaults) +
                        " so far): " + rm3100::toError(e).message);
        }
    };

    // Control work (both paths, every ~20 ms and on a signal): signals and SIGHUP reload,
    // checkpoint, state store, commands and policy events, magcal/status + STATUS=.
    auto control = [&](double now) {
        const SignalEvents ev = signals->poll();
        if (ev.stop) {
            log.notice("stop requested by signal " + std::to_string(ev.lastSignal));
        }
        if ((ev.reload || pendingReload) && !signals->stopRequested()) {
            pendingReload = false;
            log.info("SIGHUP: reloading configuration");
            (void)notifier.reloading();
            auto next = buildConfig(opt);
            if (!next) {
                log.error("reload refused, keeping the running configuration: " +
                          next.error().message);
            } else {
                const auto diff = diffConfig(cfg, *next);
                for (const auto& key : diff.needRestart) {
                    log.warning("reload: " + key + " changed but needs a restart; ignored");
                }
                cfg.log.level = next->log.level;
                cfg.state.checkpoint_s = next->state.checkpoint_s;
                cfg.dds.ros2Rate_hz = next->dds.ros2Rate_hz;
                cfg.dds.publishRaw = next->dds.publishRaw;
                cfg.dds.statusRate_hz = next->dds.statusRate_hz;
                orbit->setLimits(next->orbit.stalenessLimit_s, next->orbit.maxGap_s);
                log.setLevel(*parseLogLevel(cfg.log.level));
                log.info("reloaded: " + std::to_string(diff.changed.size()) + " key(s) changed");
            }
            (void)notifier.ready("reloaded");
        }
        if (now >= nextCheckpoint) {
            nextCheckpoint = now + cfg.state.checkpoint_s;
            checkpoint(now);  // magcal/params carries the active set only (policy events)
        }
        store->service(now);
        (void)commands->service(*policyRunner, policySinks, toNs(wallclock_s()), now);
        if (now < nextStatus) {
            return;
        }
        nextStatus = now + 1.0 / cfg.dds.statusRate_hz;
        policyRunner->statusTick();
        const auto& c = loop->counters();
        const double dt = std::max(1e-9, now - lastStatusWall);
        const double rate = static_cast<double>(c.samples - lastSamples) / dt;
        lastSamples = c.samples;
        lastStatusWall = now;
        const bool stale = pipeline.lastOrbitStatus() == OrbitStatus::STALE;
        char summary[96];
        std::snprintf(summary, sizeof summary, "%.0f samples/s, %llu/%llu accepted, sgd v%llu, %s",
                      rate, static_cast<unsigned long long>(c.accepted),
                      static_cast<unsigned long long>(c.samples),
                      static_cast<unsigned long long>(learnedVersion),
                      store->storageFailing() ? "storage failing" : "storage ok");
        (void)statusWriter->publish([&](magcal_Status& s) {
            s.sensor_id = sensorId;
            s.idl_version = magcal_IDL_CONTRACT_VERSION;
            s.time_unix_ns = toNs(wallclock_s());
            s.uptime_s = now - wallStart;
            s.health = store->storageFailing() || sensorFaults > 0 ? magcal_HEALTH_DEGRADED
                                                                   : magcal_HEALTH_OK;
            s.mode = magcal_MODE_MANUAL;
            s.sample_rate_Hz = rate;
            s.publish_rate_Hz = rate;
            s.samples_total = c.samples;
            s.samples_accepted = c.accepted;
            for (std::size_t i = 1; i < calib::REJECT_REASON_COUNT && i < 16; ++i) {
                s.reject_count[i] = c.rejects[i];
            }
            s.device_faults = sensorFaults;
            s.bus_errors = device.health().busErrors;
            s.residual_rms_nT = pipeline.recent().rms();
            s.validation_rms_nT = std::nan("");
            s.step_norm = std::nan("");
            s.condition_number = std::nan("");
            s.active_param_version = activeVersion;
            s.candidate_param_version = learnedVersion;
            // The emulated chip (emulator, rm3100-emulated) is flagged as simulated.
            s.flags = (cfg.sensor.driver != "rm3100" ? magcal_STATUS_SIMULATED : 0U) |
                      (stale ? magcal_STATUS_ORBIT_STALE : 0U) |
                      (store->storageFailing() ? magcal_STATUS_STATE_STORE_FAULT : 0U) |
                      (sensorFaults > 0 ? magcal_STATUS_SENSOR_FAULT : 0U) |
                      (participant->shmEnabled() ? magcal_STATUS_SHM_ACTIVE : 0U);
            policyRunner->fillStatus(s);  // mode, versions, compare state, last command
            dds::copyText(s.summary, summary);
        });
        (void)notifier.status(summary);
    };

    // End of the run in both paths: final checkpoint of the learned set, pending commands.
    auto finish = [&] {
        learnedDirty = learnedDirty || loop->counters().sgdSteps > 0;
        checkpoint(monotonic_s());
        (void)commands->service(*policyRunner, policySinks, toNs(wallclock_s()), monotonic_s());
    };

    // "rejects by reason: REFERENCE_MISMATCH=12 ...; sensor faults N" (both summaries).
    auto printRejects = [&] {
        const auto& c = loop->counters();
        std::printf("rejects by reason:");
        bool anyReject = false;
        for (std::size_t i = 1; i < calib::REJECT_REASON_COUNT; ++i) {
            if (c.rejects[i] > 0) {
                std::printf(" %s=%llu", calib::toString(static_cast<calib::RejectReason>(i)),
                            static_cast<unsigned long long>(c.rejects[i]));
                anyReject = true;
            }
        }
        std::printf("%s; sensor faults %llu\n", anyReject ? "" : " none",
                    static_cast<unsigned long long>(sensorFaults));
    };

    if (!simulated) {
        // The hardware path: one thread does sample and control work (README "Decisions").
        // Rm3100Source::next polls {DRDY fd, signalfd} up to the next control slot.
        SampleInput in;
        hw->setSpin(static_cast<std::int64_t>(cfg.realtime.spin_us * 1e3),
                    cfg.realtime.spinAdaptive);
        double nextControl = wallStart;
        while (!signals->stopRequested()) {
            const double now = monotonic_s();
            if (opt.duration_s && now - wallStart >= *opt.duration_s) {
                break;
            }
            if (now >= nextControl) {
                nextControl = now + 0.02;
                control(now);
                continue;
            }
            const auto maxWait_ns = static_cast<std::int64_t>((nextControl - now) * 1e9) + 1;
            switch (hw->next(in, maxWait_ns, signals->fd())) {
                case Rm3100Source::Next::SAMPLE: {
                    faultStreak = 0;
                    const PipelineStep& step = pipeline.process(in, monotonic_s());
                    learnedDirty = learnedDirty || step.out.learnedChanged;
                    break;
                }
                case Rm3100Source::Next::SENSOR_FAULT:
                    onSensorFault(hw->lastError());
                    break;
                case Rm3100Source::Next::WAKE:
                    nextControl = 0.0;  // a signal: handle it now
                    break;
                case Rm3100Source::Next::IDLE:
                    break;
            }
        }
        finish();
        const auto& c = loop->counters();
        const auto& h = device.health();
        if (opt.summary) {
            std::printf(
                "\nmagcald summary: %s, %llu samples (%llu accepted), %.1f s wall; sensor faults "
                "%llu, drdy timeouts %llu, status-poll samples %llu, re-inits %llu; UTC mapping "
                "bracket %lld ns over %llu refreshes\n",
                cfg.sensor.driver.c_str(), static_cast<unsigned long long>(c.samples),
                static_cast<unsigned long long>(c.accepted), monotonic_s() - wallStart,
                static_cast<unsigned long long>(sensorFaults),
                static_cast<unsigned long long>(h.drdyTimeouts),
                static_cast<unsigned long long>(h.statusPollSamples),
                static_cast<unsigned long long>(h.reinits),
                static_cast<long long>(hw->clockMap().pair().bracket_ns),
                static_cast<unsigned long long>(hw->clockMap().updates()));
            printRejects();
            std::fflush(stdout);
        }
        saveStateThenStopping();
        lifecycle.stop();
        log.info("magcald stopped");
        return exitCode;
    }

    // ---- The simulation path: emulator + simulator, paced to sim.speed. ----
    const sim::Scenario& sc = source->scenario();
    const double period_s = source->orbitPeriod_s();
    // Evaluation window: the accepted samples of the last orbit (preallocated ring).
    // Capped at 65536 samples (2.6 MB): a 1 kHz scenario's orbit would be 5.7 M samples, 228 MB
    // of RSS; the summary then covers the last 65536 accepted samples instead.
    const std::size_t evalOrbit =
        static_cast<std::size_t>(std::ceil(period_s / sc.sampleInterval_s)) + 1;
    const std::size_t evalCap = std::min<std::size_t>(evalOrbit, 65536);
    std::vector<EvalSample> eval(evalCap);
    std::size_t evalHead = 0;
    std::size_t evalCount = 0;
    const calib::CalibrationParams initialSet = activeSet;
    // Pacing origin: sample t is due at paceStart + (t − t0)/speed. With sim.epoch = "now" it is
    // anchored to the wall clock, so at speed 1 a sample's time is the wall-clock instant of its
    // emulated DRDY edge (what the latency benchmark compares a subscriber's clock with).
    const double paceStart =
        cfg.sim.epoch == "now" ? monotonic_s() - (wallclock_s() - t0) : wallStart;
    double nextProgressOrbit = 1.0;
    bool ended = false;
    bool pendingSample = false;  // a sample read but not yet due (paced)

    SampleInput in;
    sim::SimSample truth;
    WakeLead wakeLead(static_cast<std::int64_t>(cfg.realtime.spin_us * 1e3),
                      cfg.realtime.spinAdaptive);
    // The simulator side converts its GCRS orbit into sim.orbit_frame with its own transformer.
    geo::FrameTransformer simFrames = *frames;
    const OrbitFrame simOrbitFrame = cfg.sim.orbitFrame == "itrs"   ? OrbitFrame::ITRS
                                     : cfg.sim.orbitFrame == "teme" ? OrbitFrame::TEME
                                                                    : OrbitFrame::GCRS;
    const calib::CalibrationParams truthSet = [&] {
        calib::CalibrationParams p;
        p.matrix = source->simulator().truth().matrix;
        p.offset_nT = source->simulator().truth().offset_nT;
        // +hk: the simulator's coefficient of each configured channel (0 for one it does not
        // drive), so the truth row is scored with the same model as the learned set.
        const sim::TruthParams& tr = source->simulator().truth();
        p.hkCount = spec.hkCount;
        for (std::size_t k = 0; k < spec.hkCount; ++k) {
            const std::string& ch = cfg.calibration.hkChannels[k];
            const Eigen::Vector3d c = ch == "payload_current_A"      ? tr.payload_nT_per_A
                                      : ch == "array_current_A"      ? tr.array_nT_per_A
                                      : ch == "sensor_temperature_C" ? tr.temp_nT_per_C
                                                                     : Eigen::Vector3d::Zero();
            p.hk_nT_per_unit.col(static_cast<int>(k)) = c;
        }
        return p;
    }();
    // The simulator side publishes the ADCS inputs of a sample as soon as it has computed it,
    // before the pacing wait, as an external ADCS process would have: off the critical path
    // from the (emulated) DRDY edge to magcal/calibrated.
    auto publishSimInputs = [&] {
        if (cfg.sim.orbitDropoutAfter_s <= 0 || truth.t_unix_s - t0 < cfg.sim.orbitDropoutAfter_s) {
            OrbitState os;
            (void)simOrbitInFrame(simFrames, simFrameConfig, simOrbitFrame, truth.t_unix_s,
                                  truth.orbit.pos_gcrs_m, truth.orbit.vel_gcrs_m_s, os);
            (void)simOrbitWriter->publish([&](magcal_OrbitState& o) {
                o.seq = truth.index;
                o.epoch_unix_ns = toNs(truth.t_unix_s);
                o.frame = simOrbitFrame == OrbitFrame::ITRS   ? magcal_FRAME_ITRS
                          : simOrbitFrame == OrbitFrame::TEME ? magcal_FRAME_TEME
                                                              : magcal_FRAME_GCRS;
                for (int i = 0; i < 3; ++i) {
                    o.pos_m[i] = os.pos_m[static_cast<std::size_t>(i)];
                    o.vel_m_s[i] = os.vel_m_s[static_cast<std::size_t>(i)];
                }
                o.pos_sigma_m = std::nan("");
                o.source = magcal_ORBIT_SOURCE_SIMULATOR;
                o.valid = true;
            });
        }
        (void)simHkWriter->publish([&](magcal_Housekeeping& h) {
            h.seq = truth.index;
            h.time_unix_ns = toNs(truth.t_unix_s);
            h.payload_current_A = truth.payloadCurrent_A;
            h.payload_on = truth.payloadCurrent_A != 0.0;
            h.array_current_A = truth.arrayCurrent_A;
            h.sensor_temperature_C = truth.temp_C;
            h.board_temperature_C = truth.temp_C;
            h.eclipse = truth.eclipse;
            h.valid_mask = 0x3F;
        });
        commands->onSimSample(truth, policyRunner->policy().config().dcmBodySensor, *simSun);
    };

    while (!signals->stopRequested() && !ended) {
        // A slice of samples, then the control work (signals, store, status).
        const double sliceEnd = monotonic_s() + 0.02;
        while (monotonic_s() < sliceEnd) {
            const bool fresh = !pendingSample;
            const SimSource::Next nx =
                pendingSample ? SimSource::Next::SAMPLE : source->next(in, truth);
            pendingSample = false;
            if (nx == SimSource::Next::END) {
                ended = true;
                break;
            }
            if (nx == SimSource::Next::SENSOR_FAULT) {
                onSensorFault(source->lastError());
                if (opt.duration_s && monotonic_s() - wallStart >= *opt.duration_s) {
                    ended = true;  // --duration ends a run whose sensor is dead, too
                    break;
                }
                if (faultStreak > 10) {
                    // A dead sensor: retry at ~100 Hz instead of spinning; no WATCHDOG=1 is
                    // sent until samples flow again.
                    const SignalEvents ev = signals->wait(10);
                    pendingReload = pendingReload || ev.reload;
                    break;
                }
                continue;
            }
            faultStreak = 0;
            if (nx == SimSource::Next::SIM_FAULT) {
                log.error("simulator fault at sample " + std::to_string(truth.index));
                exitCode = EXIT_FAILURE_RUNTIME;
                ended = true;
                break;
            }
            if (fresh) {
                publishSimInputs();
                // Take them now, off the DRDY → published path (SamplePipeline::prefetchInputs).
                pipeline.prefetchInputs();
            }
            // Pace to the requested acceleration.
            const double due = paceStart + (in.t_unix_s - t0) / cfg.sim.speed;
            double wait = due - monotonic_s();
            if (opt.duration_s) {
                wait = std::min(wait, wallStart + *opt.duration_s - monotonic_s());
            }
            if (wait > 2e-6) {  // with 1 ns timer slack even short waits end on time
                // realtime.spin_us: sleep until that long before the due time, then spin
                // (realtime.spin_adaptive: as long as the measured wake-ups need, wake_lead.hpp).
                const double spin_s = static_cast<double>(wakeLead.lead_ns()) * 1e-9;
                const double sleep_s = std::min(0.2, wait - spin_s);
                const double asleep = monotonic_s();
                const SignalEvents ev = signals->waitFor(sleep_s);
                if (ev.count == 0 && sleep_s > 0 && sleep_s < 0.2) {
                    wakeLead.onTimedWake(toNs(monotonic_s() - asleep - sleep_s));
                }
                pendingReload = pendingReload || ev.reload;
                if (ev.stop) {
                    log.notice("stop requested by signal " + std::to_string(ev.lastSignal));
                    break;
                }
                if (due - monotonic_s() > spin_s) {
                    pendingSample = true;  // woken early: process this sample next time round
                    break;
                }
                while (monotonic_s() < due) {
                }
            }
            if (opt.duration_s && monotonic_s() - wallStart >= *opt.duration_s) {
                ended = true;
                break;
            }
            const PipelineStep& step = pipeline.process(in, monotonic_s());
            const SampleOutput& out = step.out;
            // What the policy treats as accepted: a HK_STALE sample's regressors are held values.
            if (out.reason == calib::RejectReason::ACCEPTED && !(out.flags & out_flag::HK_STALE)) {
                EvalSample& e = eval[evalHead];
                e.raw = in.field_S_nT;
                e.hk = in.hk;
                e.hkCount = in.hkCount;
                e.ref = out.refMagnitude_nT;
                e.trueMag = truth.fieldTrue_S_nT.norm();
                evalHead = (evalHead + 1) % evalCap;
                evalCount = std::min(evalCount + 1, evalCap);
            }
            if (out.learnedChanged) {
                learnedDirty = true;
            }
            const double orbitsDone = (in.t_unix_s - t0) / period_s;
            if (orbitsDone >= nextProgressOrbit) {
                nextProgressOrbit += 1.0;
                const auto& c = loop->counters();
                std::fprintf(stderr,
                             "<6>magcald: orbit %.0f: %llu samples, %llu accepted, residual rms "
                             "%.1f nT active set, %.1f nT learned set, sgd steps %llu\n",
                             orbitsDone, static_cast<unsigned long long>(c.samples),
                             static_cast<unsigned long long>(c.accepted), pipeline.recent().rms(),
                             pipeline.recentLearned().rms(),
                             static_cast<unsigned long long>(c.sgdSteps));
                pipeline.resetRecent();
            }
        }
        control(monotonic_s());
    }
    finish();
    const double wall = monotonic_s() - wallStart;
    const auto& c = loop->counters();
    if (opt.summary) {
        Stats sInit, sLearned, sTruth, sFloor, sRls;
        calib::CalibrationParams rlsSet;
        const bool haveRls = loop->shadowRls().estimate(rlsSet);
        for (std::size_t i = 0; i < evalCount; ++i) {
            const EvalSample& e = eval[i];
            // Every set with its hk terms on the sample's regressors (none: the raw field).
            calib::Observation o;
            o.field_S_nT = e.raw;
            o.hk = e.hk;
            o.hkCount = e.hkCount;
            sInit.add(calib::apply(initialSet, o).norm() - e.ref);
            sLearned.add(calib::apply(loop->learned(), o).norm() - e.ref);
            sTruth.add(calib::apply(truthSet, o).norm() - e.ref);
            sRls.add(calib::apply(rlsSet, o).norm() - e.ref);
            sFloor.add(e.trueMag - e.ref);
        }
        std::printf(
            "\nmagcald summary: scenario %s, %.2f orbits, %llu samples (%llu accepted), "
            "%.1f s wall (%.0fx)\n",
            sc.name.c_str(), (in.t_unix_s - t0) / period_s,
            static_cast<unsigned long long>(c.samples), static_cast<unsigned long long>(c.accepted),
            wall, (in.t_unix_s - t0) / std::max(wall, 1e-9));
        printRejects();
        std::printf(
            "\n| |B_C| - |B_ref|, %s (%zu accepted samples) | mean abs [nT] | rms [nT] "
            "| max abs [nT] |\n|---|---|---|---|\n",
            evalOrbit > evalCap ? "last 65536 samples" : "last orbit", evalCount);
        const auto row = [](const char* name, const Stats& s) {
            std::printf("| %-28s | %8.1f | %8.1f | %8.1f |\n", name, s.mean(), s.rms(), s.maxAbs);
        };
        row("initial (active) set", sInit);
        row("learned set (online sgd)", sLearned);
        if (haveRls) {
            row("shadow rls set", sRls);
        }
        row("truth set", sTruth);
        row("floor (|B_true| - |B_ref|)", sFloor);
        std::printf("learned: %s\n", summarySet(loop->learned(), hkIds).c_str());
        if (haveRls) {
            std::printf("rls:     %s\n", summarySet(rlsSet, hkIds).c_str());
        }
        std::printf("truth:   %s\n", summarySet(truthSet, hkIds).c_str());
        std::fflush(stdout);
    }
    saveStateThenStopping();
    lifecycle.stop();
    log.info("magcald stopped");
    return exitCode;
}

}  // namespace magcal::daemon
