// SPDX-License-Identifier: Apache-2.0
// magcald: the composition root (design.md "Daemon"; set-up order in daemon/app/README.md).
//
// This is the skeleton of issue 7: flags, configuration, logging, signals, state store and
// sd_notify are wired; the sample source (RM3100 driver or emulator + simulator), the reference
// field, the estimators and DDS are not yet, so the daemon idles in its control loop until it is
// stopped (SIGTERM/SIGINT) or --duration runs out. It never sends READY=1 (nothing is probed),
// so it sends no RELOADING=1 either; STATUS= and STOPPING=1 are sent.
#include <algorithm>
#include <cerrno>
#include <charconv>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <string>

#include <CLI/CLI.hpp>

#include "app/config.hpp"
#include "app/file_system.hpp"
#include "app/health.hpp"
#include "app/lifecycle.hpp"
#include "app/log.hpp"
#include "app/signals.hpp"
#include "app/state_store.hpp"

namespace {

using namespace magcal;
using namespace magcal::daemon;

constexpr int EXIT_OK = 0;
constexpr int EXIT_BAD_INPUT = 1;
constexpr int EXIT_USAGE = 2;

/// Run control that is not configuration (interfaces.md flags).
struct RunOptions {
    std::optional<std::string> configFile;
    std::optional<std::string> sim;
    std::optional<double> speed;
    std::optional<double> orbits;
    std::optional<double> duration_s;
    std::optional<std::string> stateDir;
    std::optional<std::string> ddsConfig;
    std::optional<std::string> logLevel;
    bool dumpConfig{false};
};

double monotonic_s() {
    using namespace std::chrono;
    return duration<double>(steady_clock::now().time_since_epoch()).count();
}

/// Configuration from --config (or the defaults) with the command-line overrides applied.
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
    if (!r) {
        return tl::unexpected<Error>(r.error());
    }
    return cfg;
}

int run(const RunOptions& opt) {
    // 1. Signals first: the mask must be blocked before any thread exists (DDS, iceoryx).
    auto signals = SignalSet::create();
    if (!signals) {
        std::fprintf(stderr, "<3>magcald: %s\n", signals.error().message.c_str());
        return EXIT_BAD_INPUT;
    }
    // 2. Configuration: parse and validate, fail fast naming the bad key.
    auto cfg = buildConfig(opt);
    if (!cfg) {
        std::fprintf(stderr, "<3>magcald: %s\n", cfg.error().message.c_str());
        return EXIT_BAD_INPUT;
    }
    Logger log(*parseLogLevel(cfg->log.level));
    if (opt.orbits) {
        log.error("magcald: --orbits needs the simulator's orbit input, which is not wired yet");
        return EXIT_BAD_INPUT;
    }
    Notifier notifier;
    PosixFileSystem fileSystem;
    std::optional<StateStore> store;

    Lifecycle lifecycle;
    lifecycle.setObserver([&](std::string_view stage, bool up) {
        log.debug(std::string(up ? "set up: " : "tear down: ") + std::string(stage));
    });
    lifecycle.add(
        "state",
        [&]() -> Result<void> {
            StoreOptions so;
            so.dir = resolveStateDir(*cfg, std::getenv("STATE_DIRECTORY"));
            so.historyLen = static_cast<std::size_t>(cfg->state.historyLen);
            so.commandHistoryLen = static_cast<std::size_t>(cfg->state.commandHistoryLen);
            store.emplace(fileSystem, so);
            const bool clean = store->open();
            (clean ? log.info(std::string("state dir ") + so.dir + ": " + store->summary())
                   : log.warning(std::string("state dir ") + so.dir + ": " + store->summary()));
            if (store->active()) {
                log.info("active parameter set v" + std::to_string(store->active()->version) +
                         " (" + store->active()->model + ")");
            } else {
                log.info("no persisted parameter set: using the configured (factory) set");
            }
            return {};
        },
        [&] {
            if (store && !store->flush(monotonic_s())) {
                log.error("state not saved at exit: " + store->summary());
            }
            store.reset();
        });
    // Later stages (README.md): field model, frames, sensor probe + BIST, DDS, estimators,
    // sample loop; then READY=1.
    if (auto up = lifecycle.start(); !up) {
        log.error("magcald: start-up failed: " + up.error().message);
        (void)notifier.failure(EIO, up.error().message);
        return EXIT_BAD_INPUT;
    }
    log.notice("magcald skeleton running (driver " + cfg->sensor.driver +
               "; sample loop not wired yet)");
    (void)notifier.status("skeleton: no sample source wired; " + store->summary());

    const double start = monotonic_s();
    while (!signals->stopRequested()) {
        int timeoutMs = 200;
        if (opt.duration_s) {
            const double left = start + *opt.duration_s - monotonic_s();
            if (left <= 0) {
                break;
            }
            timeoutMs = std::min(timeoutMs, static_cast<int>(left * 1000.0) + 1);
        }
        const SignalEvents ev = signals->wait(timeoutMs);
        if (ev.stop) {
            log.notice("stop requested by signal " + std::to_string(ev.lastSignal));
        }
        if (ev.reload && !ev.stop) {
            log.info("SIGHUP: reloading configuration");
            auto next = buildConfig(opt);
            if (!next) {
                log.error("reload refused, keeping the running configuration: " +
                          next.error().message);
            } else {
                const auto diff = diffConfig(*cfg, *next);
                for (const auto& key : diff.needRestart) {
                    log.warning("reload: " + key + " changed but needs a restart; ignored");
                }
                cfg->log.level = next->log.level;  // the reloadable keys wired so far
                log.setLevel(*parseLogLevel(cfg->log.level));
                log.info("reloaded: " + std::to_string(diff.changed.size()) + " key(s) changed");
            }
            (void)notifier.status("reloaded; skeleton: no sample source wired");
        }
        store->service(monotonic_s());
    }
    (void)notifier.stopping("stopping: saving state");
    lifecycle.stop();
    log.info("magcald stopped");
    return EXIT_OK;
}

}  // namespace

int main(int argc, char** argv) {
    RunOptions opt;
    CLI::App app{"magcald: on-orbit magnetometer calibration daemon", "magcald"};
    app.add_option("--config", opt.configFile, "TOML configuration file (default: built-in)");
    app.add_option("--sim", opt.sim, "run the emulator fed by the simulator with SCENARIO");
    app.add_option("--speed", opt.speed, "simulated time acceleration")->check(CLI::PositiveNumber);
    auto* orbits =
        app.add_option("--orbits", opt.orbits, "stop after K orbits")->check(CLI::PositiveNumber);
    auto* duration = app.add_option("--duration", opt.duration_s, "stop after S seconds")
                         ->check(CLI::NonNegativeNumber);
    orbits->excludes(duration);
    app.add_option("--state-dir", opt.stateDir, "state directory (default: $STATE_DIRECTORY)");
    app.add_option("--dds-config", opt.ddsConfig, "Cyclone DDS XML (default: $CYCLONEDDS_URI)");
    app.add_flag("--dump-config", opt.dumpConfig,
                 "print every configuration key with its unit, range and default (or the value "
                 "from --config) as TOML, then exit");
    app.add_option("--log-level", opt.logLevel, "debug|info|notice|warning|error");
    try {
        app.parse(argc, argv);
    } catch (const CLI::CallForHelp& e) {
        return app.exit(e);
    } catch (const CLI::ParseError& e) {
        (void)app.exit(e);
        return EXIT_USAGE;
    }
    if (opt.dumpConfig) {
        auto cfg = buildConfig(opt);
        if (!cfg) {
            std::fprintf(stderr, "magcald: %s\n", cfg.error().message.c_str());
            return EXIT_BAD_INPUT;
        }
        std::fputs(dumpConfig(*cfg).c_str(), stdout);
        return EXIT_OK;
    }
    try {
        return run(opt);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "<2>magcald: fatal: %s\n", e.what());
        return EXIT_BAD_INPUT;
    }
}
