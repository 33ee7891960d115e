/// @file cmd_command.cpp
/// @brief `magcal command KIND [ARGS] [--sensor ID] [--timeout S] [--orbits N] [--json]`:
/// publish one magcal/command and wait for the magcal/command_ack with the same command_id.
/// Exit 0 only when the ack says accepted; 1 when rejected, on timeout or on a bad SET; 2 on a
/// usage error (unknown KIND, wrong arguments).
///
/// KIND (interfaces.md): set-mode auto|manual|frozen, load SET, activate [VERSION],
/// revert previous|ground|factory, reset, compare SET_A SET_B --orbits N, save.

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "command_registry.hpp"
#include "dds/names.hpp"
#include "dds/reader.hpp"
#include "dds/writer.hpp"
#include "dds_cli.hpp"

namespace {

using namespace magcal;
namespace mdds = magcal::dds;

struct CommandOptions {
    std::string kind;
    std::vector<std::string> args;
    std::uint32_t sensor{0};
    double timeout_s{10.0};
    std::uint32_t orbits{0};
    bool json{false};
    cli::dds::DdsCommonOptions common;
};

cli::ExitCode usage(const std::string& what) {
    std::fprintf(stderr, "magcal command: %s\n", what.c_str());
    return cli::EXIT_USAGE;
}

/// Fill `c` from KIND and ARGS; returns EXIT_OK or the exit code of the failure.
cli::ExitCode buildCommand(const CommandOptions& o, magcal_Command& c) {
    const auto kind = mdds::commandKindFromString(o.kind);
    if (!kind) {
        return usage("unknown KIND '" + o.kind +
                     "' (set-mode, load, activate, revert, reset, compare, save)");
    }
    c.kind = *kind;
    const auto nargs = o.args.size();
    auto needArgs = [&](std::size_t n, const char* form) -> bool {
        if (nargs != n) {
            (void)usage(std::string("'") + o.kind + "' takes " + form + ", got " +
                        std::to_string(nargs) + " argument(s)");
            return false;
        }
        return true;
    };
    auto parseSet = [&](const std::string& text, magcal_ParamSet& out, const char* which) -> bool {
        auto set = cli::dds::parseParamSet(text);
        if (!set) {
            std::fprintf(stderr, "magcal command: %s '%s': %s\n", which, text.c_str(),
                         set.error().message.c_str());
            return false;
        }
        out = *set;
        return true;
    };
    switch (c.kind) {
        case magcal_COMMAND_SET_MODE: {
            if (!needArgs(1, "auto|manual|frozen")) {
                return cli::EXIT_USAGE;
            }
            const auto mode = mdds::modeFromString(o.args[0]);
            if (!mode) {
                return usage("set-mode: unknown mode '" + o.args[0] + "' (auto|manual|frozen)");
            }
            c.mode = *mode;
            break;
        }
        case magcal_COMMAND_LOAD:
            if (!needArgs(1, "one SET")) {
                return cli::EXIT_USAGE;
            }
            if (!parseSet(o.args[0], c.set_a, "SET")) {
                return cli::EXIT_BAD_INPUT;
            }
            break;
        case magcal_COMMAND_ACTIVATE:
            if (nargs > 1) {
                return usage("'activate' takes an optional VERSION");
            }
            if (nargs == 1) {
                try {
                    std::size_t used = 0;
                    c.target_version = std::stoull(o.args[0], &used);
                    if (used != o.args[0].size()) {
                        throw std::invalid_argument("trailing characters");
                    }
                } catch (const std::exception&) {
                    return usage("activate: VERSION '" + o.args[0] + "' is not a number");
                }
            }
            break;
        case magcal_COMMAND_REVERT: {
            if (!needArgs(1, "previous|ground|factory")) {
                return cli::EXIT_USAGE;
            }
            const auto target = mdds::revertTargetFromString(o.args[0]);
            if (!target) {
                return usage("revert: unknown target '" + o.args[0] +
                             "' (previous|ground|factory)");
            }
            c.revert_target = *target;
            break;
        }
        case magcal_COMMAND_COMPARE:
            if (!needArgs(2, "SET_A SET_B")) {
                return cli::EXIT_USAGE;
            }
            if (o.orbits == 0) {
                return usage("compare needs --orbits N (N >= 1)");
            }
            if (!parseSet(o.args[0], c.set_a, "SET_A") || !parseSet(o.args[1], c.set_b, "SET_B")) {
                return cli::EXIT_BAD_INPUT;
            }
            c.compare_orbits = o.orbits;
            break;
        case magcal_COMMAND_RESET:
        case magcal_COMMAND_SAVE:
            if (!needArgs(0, "no arguments")) {
                return cli::EXIT_USAGE;
            }
            break;
    }
    if (o.orbits != 0 && c.kind != magcal_COMMAND_COMPARE) {
        return usage("--orbits is only for 'compare'");
    }
    return cli::EXIT_OK;
}

cli::ExitCode runCommand(const CommandOptions& o) {
    magcal_Command c{};
    if (const auto rc = buildCommand(o, c); rc != cli::EXIT_OK) {
        return rc;
    }
    const auto nowNs = std::chrono::duration_cast<std::chrono::nanoseconds>(
                           std::chrono::system_clock::now().time_since_epoch())
                           .count();
    c.sensor_id = o.sensor;
    c.issued_time_unix_ns = nowNs;
    // Unique per invocation: time in ns, with the pid folded into the top bits; never 0.
    c.command_id = (static_cast<unsigned long long>(nowNs) ^
                    (static_cast<unsigned long long>(::getpid()) << 44)) |
                   1ULL;
    char host[64] = {};
    (void)::gethostname(host, sizeof host - 1);
    mdds::copyText(c.issuer, std::string("magcal@") + host);

    auto pp = cli::dds::makeParticipant(o.common);
    if (!pp) {
        std::fprintf(stderr, "magcal command: %s\n", pp.error().message.c_str());
        return cli::EXIT_BAD_INPUT;
    }
    auto acks = mdds::Reader<magcal_CommandAck>::create(*pp);
    auto writer = mdds::Writer<magcal_Command>::create(*pp);
    if (!acks || !writer) {
        std::fprintf(stderr, "magcal command: %s\n",
                     (!acks ? acks.error() : writer.error()).message.c_str());
        return cli::EXIT_BAD_INPUT;
    }
    const auto start = std::chrono::steady_clock::now();
    const auto deadline = start + std::chrono::milliseconds(static_cast<long>(o.timeout_s * 1e3));
    auto remaining = [&] {
        return std::chrono::duration_cast<std::chrono::milliseconds>(
            deadline - std::chrono::steady_clock::now());
    };
    // Acks are volatile: match the daemon's ack writer before sending, or the ack may be lost.
    if (auto m = writer->waitForReaders(1, remaining()); !m) {
        std::fprintf(stderr, "magcal command: no daemon reads magcal/command on domain %u: %s\n",
                     o.common.domain, m.error().message.c_str());
        return cli::EXIT_BAD_INPUT;
    }
    if (auto m = acks->waitForWriters(1, remaining()); !m) {
        std::fprintf(stderr, "magcal command: no writer of magcal/command_ack: %s\n",
                     m.error().message.c_str());
        return cli::EXIT_BAD_INPUT;
    }
    if (const auto st = writer->write(c); !st.ok()) {
        std::fprintf(stderr, "magcal command: %s\n",
                     mdds::toError(st.rc, "dds_write(magcal/command)").message.c_str());
        return cli::EXIT_BAD_INPUT;
    }
    cli::dds::installStopHandlers();
    while (!cli::dds::stopRequested().load() && remaining().count() > 0) {
        (void)acks->waitForData(std::min(remaining(), std::chrono::milliseconds(100)));
        std::optional<magcal_CommandAck> mine;
        acks->take([&](const magcal_CommandAck& a, const dds_sample_info_t&) {
            if (a.command_id == c.command_id) {
                mine = a;
            }
        });
        if (mine) {
            const std::string line =
                o.json ? cli::dds::toJson(*mine).dump() : cli::dds::toText(*mine);
            std::printf("%s\n", line.c_str());
            return mine->accepted ? cli::EXIT_OK : cli::EXIT_BAD_INPUT;
        }
    }
    std::fprintf(stderr, "magcal command: no ack for command %llu (%s) within %g s\n",
                 static_cast<unsigned long long>(c.command_id), o.kind.c_str(), o.timeout_s);
    return cli::EXIT_BAD_INPUT;
}

void setupCommand(CLI::App& sub, cli::ExitCode& exitCode) {
    auto opts = std::make_shared<CommandOptions>();
    sub.add_option("KIND", opts->kind,
                   "set-mode | load | activate | revert | reset | compare | save")
        ->required();
    sub.add_option("ARGS", opts->args,
                   "set-mode auto|manual|frozen; load SET; activate [VERSION]; revert "
                   "previous|ground|factory; compare SET_A SET_B. SET = 'g=GX,GY,GZ;b=BX,BY,BZ' "
                   "or 'M=M11,...,M33;o=OX,OY,OZ' (nT)");
    sub.add_option("--sensor", opts->sensor, "sensor id (default 0)");
    sub.add_option("--timeout", opts->timeout_s,
                   "seconds to wait for the daemon and its ack (default 10)")
        ->check(CLI::PositiveNumber);
    sub.add_option("--orbits", opts->orbits, "compare: orbits per set")->check(CLI::PositiveNumber);
    sub.add_flag("--json", opts->json, "print the ack as JSON");
    cli::dds::addCommonOptions(sub, opts->common);
    sub.callback([opts, &exitCode] { exitCode = runCommand(*opts); });
}

const bool registered = magcal::cli::registerCommand(
    {"command", "Send a command to magcald and wait for its ack (exit 0 only if accepted)",
     &setupCommand});

}  // namespace
