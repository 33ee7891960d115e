// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file run_options.hpp
/// @brief magcald's command line (main.cpp parses it): run control that is not configuration,
/// and the flags that override configuration keys (`--sim`, `--speed`, `--state-dir`, ...).

#include <cstdint>
#include <optional>
#include <string>

#include "app/config.hpp"
#include "core/result.hpp"

namespace magcal::daemon {

/// Run control that is not configuration, and the overriding flags.
struct RunOptions {
    std::optional<std::string> configFile;
    std::optional<std::string> sim;
    std::optional<double> speed;
    std::optional<double> orbits;
    std::optional<double> duration_s;
    std::optional<std::string> stateDir;
    std::optional<std::string> ddsConfig;
    std::optional<std::string> logLevel;
    std::optional<std::int64_t> domain;  ///< --domain: DDS domain id (dds.domain)
    bool dumpConfig{false};
    bool summary{true};  ///< print the end-of-run summary
    /// --summary-json FILE: also write the simulation's end-of-run summary as JSON (atomic)
    std::optional<std::string> summaryJson;
};

/// Configuration from --config (or the defaults) with the command-line overrides applied, each
/// validated like the file; an error names the flag. Read again on SIGHUP.
Result<Config> buildConfig(const RunOptions& opt);

}  // namespace magcal::daemon
