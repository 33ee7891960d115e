// SPDX-License-Identifier: Apache-2.0
// magcald: flags only; the composition root is app.cpp (set-up order in daemon/app/README.md).
#include <cstdio>
#include <exception>
#include <string>

#include <CLI/CLI.hpp>

#include "app/app.hpp"
#include "app/exit_codes.hpp"
#include "magcal_version.hpp"
#include "sim/scenario.hpp"

using namespace magcal::daemon;

int main(int argc, char** argv) {
    RunOptions opt;
    CLI::App app{"magcald: on-orbit magnetometer calibration daemon", "magcald"};
    app.set_version_flag("--version", "magcald " MAGCAL_VERSION_STRING);
    app.add_option("--config", opt.configFile, "TOML configuration file (default: built-in)");
    app.add_option("--sim", opt.sim,
                   "run on the register-level emulator fed by the simulator with SCENARIO: a "
                   "shipped name (" +
                       std::string(magcal::sim::SHIPPED_SCENARIOS) +
                       ") or a scenario TOML file (sim.scenario; sets sensor.driver = "
                       "\"emulator\"); every sample is flagged QUALITY_SIMULATED");
    app.add_option("--speed", opt.speed,
                   "simulated time acceleration (sim.speed; 1 = real time, the default; at "
                   "most 1e5)")
        ->check(CLI::PositiveNumber);
    auto* orbits = app.add_option("--orbits", opt.orbits,
                                  "stop after K orbits and print the summary "
                                  "(default: the scenario's own length, e.g. 15 orbits)")
                       ->check(CLI::PositiveNumber);
    auto* duration =
        app.add_option("--duration", opt.duration_s,
                       "stop after S seconds of simulated time [s] and print the summary")
            ->check(CLI::NonNegativeNumber);
    orbits->excludes(duration);
    app.add_option("--state-dir", opt.stateDir,
                   "state directory (state.dir; default: $STATE_DIRECTORY as systemd sets it, "
                   "else /var/lib/magcald)");
    app.add_option("--dds-config", opt.ddsConfig,
                   "Cyclone DDS XML or file:// URI (dds.config_file; default: $CYCLONEDDS_URI)");
    app.add_flag("--dump-config", opt.dumpConfig,
                 "print every configuration key with its unit, range and default (or the value "
                 "from --config) as TOML, then exit");
    app.add_option("--log-level", opt.logLevel,
                   "debug|info|notice|warning|error (log.level; default info)");
    app.add_option("--domain", opt.domain,
                   "DDS domain id, 0-230 (overrides dds.domain; default 0)");
    app.footer(
        "Exit status: 0 stopped cleanly; 1 runtime failure (systemd retries it); 2 usage error;\n"
        "3 the simulator ended the run on a fault; 69 the sensor is absent or does not answer\n"
        "(EX_UNAVAILABLE); 78 bad configuration or installed file (EX_CONFIG). magcald.service\n"
        "does not restart on 2, 69 or 78.");
    bool noSummary = false;
    app.add_flag("--no-summary", noSummary, "do not print the end-of-run summary (simulation)");
    app.add_option("--summary-json", opt.summaryJson,
                   "simulation only: also write the end-of-run summary as JSON to FILE "
                   "(scenario, samples, rejects, last orbit's figures per set, parameters with "
                   "1 sigma, policy events); written atomically (FILE.tmp, then rename), also "
                   "with --no-summary");
    try {
        app.parse(argc, argv);
    } catch (const CLI::CallForHelp& e) {
        return app.exit(e);
    } catch (const CLI::ParseError& e) {
        (void)app.exit(e);
        return exit_code::USAGE;
    }
    opt.summary = !noSummary;
    if (opt.dumpConfig) {
        auto cfg = buildConfig(opt);
        if (!cfg) {
            std::fprintf(stderr, "magcald: %s\n", cfg.error().message.c_str());
            return exit_code::CONFIG;
        }
        std::fputs(dumpConfig(*cfg).c_str(), stdout);
        return exit_code::OK;
    }
    try {
        return runMagcald(opt);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "<2>magcald: fatal: %s\n", e.what());
        return exit_code::RUNTIME;
    }
}
