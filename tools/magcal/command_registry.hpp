#pragma once
/// @file command_registry.hpp
/// @brief How `magcal` sub-commands plug in. Each `cmd_*.cpp` registers itself at static
/// initialisation, so adding a command touches no shared file:
///
/// ```cpp
/// namespace {
/// void setupField(CLI::App& sub, magcal::cli::ExitCode& exitCode) {
///     auto opts = std::make_shared<FieldOptions>();
///     sub.add_option("--time", opts->time, "...")->required();
///     sub.callback([opts, &exitCode] { exitCode = runField(*opts); });
/// }
/// const bool registered = magcal::cli::registerCommand(
///     {"field", "Reference field at a point or along a telemetry stream", &setupField});
/// }  // namespace
/// ```
///
/// Exit codes (interfaces.md): 0 success, 1 bad input (the message names the value, file and
/// line), 2 usage error. Human output to stdout, diagnostics to stderr.

#include <CLI/CLI.hpp>

namespace magcal::cli {

using ExitCode = int;
inline constexpr ExitCode EXIT_OK = 0;
inline constexpr ExitCode EXIT_BAD_INPUT = 1;
inline constexpr ExitCode EXIT_USAGE = 2;

struct CommandSpec {
    const char* name;                                  ///< sub-command word, e.g. "field"
    const char* description;                           ///< one line for `magcal --help`
    void (*setup)(CLI::App& sub, ExitCode& exitCode);  ///< add options and a callback
};

/// Register a sub-command; returns true so it can initialise a namespace-scope constant.
bool registerCommand(const CommandSpec& spec);

/// Every registered command, sorted by name.
const std::vector<CommandSpec>& registeredCommands();

}  // namespace magcal::cli
