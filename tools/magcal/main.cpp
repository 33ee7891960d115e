/// @file main.cpp
/// @brief `magcal`: the ground engineers' command-line tool. Sub-commands register themselves
/// (command_registry.hpp); this file only parses and maps errors to exit codes.

#include <algorithm>
#include <cstdio>
#include <exception>
#include <string>
#include <vector>

#include "command_registry.hpp"
#include "magcal_version.hpp"

namespace magcal::cli {

namespace {
std::vector<CommandSpec>& registry() {
    static std::vector<CommandSpec> commands;
    return commands;
}
}  // namespace

bool registerCommand(const CommandSpec& spec) {
    registry().push_back(spec);
    return true;
}

const std::vector<CommandSpec>& registeredCommands() {
    auto& commands = registry();
    std::sort(commands.begin(), commands.end(), [](const CommandSpec& a, const CommandSpec& b) {
        return std::string(a.name) < b.name;
    });
    return commands;
}

}  // namespace magcal::cli

int main(int argc, char** argv) {
    using namespace magcal::cli;
    CLI::App app{
        "magcal: on-orbit magnetometer calibration, ground tools.\n"
        "Replays telemetry through the reference workflow, simulates spacecraft with known truth,\n"
        "evaluates the reference field and talks to a running magcald over DDS.",
        "magcal"};
    app.require_subcommand(1);
    app.set_version_flag("--version", "magcal " MAGCAL_VERSION_STRING);
    ExitCode exitCode = EXIT_OK;
    for (const auto& spec : registeredCommands()) {
        CLI::App* sub = app.add_subcommand(spec.name, spec.description);
        spec.setup(*sub, exitCode);
    }
    try {
        app.parse(argc, argv);
    } catch (const CLI::CallForHelp& e) {
        return app.exit(e);
    } catch (const CLI::CallForAllHelp& e) {
        return app.exit(e);
    } catch (const CLI::CallForVersion& e) {
        return app.exit(e);
    } catch (const CLI::ParseError& e) {
        (void)app.exit(e);
        return EXIT_USAGE;
    } catch (const std::exception& e) {
        // Commands return errors as values; reaching here is a bug, reported rather than hidden.
        std::fprintf(stderr, "magcal: internal error: %s\n", e.what());
        return EXIT_BAD_INPUT;
    }
    return exitCode;
}
