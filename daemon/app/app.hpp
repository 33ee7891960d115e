#pragma once
/// @file app.hpp
/// @brief magcald's composition root: the only place that names concrete classes. Set-up order
/// and data flow are in daemon/app/README.md.

#include <optional>
#include <string>

#include "app/config.hpp"
#include "core/result.hpp"

namespace magcal::daemon {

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
    std::optional<std::int64_t> domain;  ///< --domain: DDS domain id (dds.domain)
    bool dumpConfig{false};
    bool summary{true};  ///< print the Table 2-style summary at the end of a simulation
};

/// Configuration from --config (or the defaults) with the command-line overrides applied.
Result<Config> buildConfig(const RunOptions& opt);

/// The daemon: set up, run until stopped (signal, --duration, --orbits, end of scenario), tear
/// down. Returns the process exit code.
int runMagcald(const RunOptions& opt);

}  // namespace magcal::daemon
