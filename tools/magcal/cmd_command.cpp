/// @file cmd_command.cpp
/// @brief `magcal command KIND [ARGS] [--sensor ID] [--timeout S] [--json] [--domain ID]`:
/// publish one magcal/command and wait for the magcal/command_ack with the same command_id;
/// `compare` then waits for the magcal/compare_result of that command and prints the paper's
/// Table 4. Each KIND is a nested sub-command with its own `--help`.
///
/// Delivery is at least once: while no ack has come, the same command (same command_id) is
/// written again every RESEND_PERIOD_S. The daemon executes an id once and answers a repeat
/// with the first execution's result (reason DUPLICATE, `accepted` of the first), so a resend
/// never runs a command twice. It covers a sample lost between discovery and the first write,
/// e.g. under DDS Security, where the daemon's reader can match before the crypto tokens that
/// let it decrypt this writer's data have arrived.
///
/// Exit codes (interfaces.md): 0 only when the ack says accepted (and, for compare, the result
/// is complete); 1 when rejected, aborted, on timeout, without a daemon, or on a bad SET (the
/// message names the value); 2 on a usage error (unknown KIND or mode, missing argument).

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "command_registry.hpp"
#include "dds/names.hpp"
#include "dds/reader.hpp"
#include "dds/writer.hpp"
#include "dds_cli.hpp"
#include "param_set_file.hpp"

namespace {

using namespace magcal;
namespace mdds = magcal::dds;
using Clock = std::chrono::steady_clock;
using nlohmann::json;

/// Default wait for the daemon and its ack.
constexpr double ACK_TIMEOUT_S = 10.0;
/// [s] between two writes of the same command while no ack has come (see the file comment);
/// a daemon acks within one control period (20 ms) of taking a command.
constexpr double RESEND_PERIOD_S = 2.0;
/// compare's default wait per orbit: a LEO orbit is at most ~100 min; the test runs 2N orbits
/// after waiting up to one orbit for the first ascending node.
constexpr double COMPARE_ORBIT_BOUND_S = 6000.0;

struct CommandOptions {
    magcal_CommandKind kind{magcal_COMMAND_SAVE};
    std::string kindName;
    std::vector<std::string> args;
    std::uint32_t sensor{0};
    std::optional<double> timeout_s;
    std::uint32_t orbits{0};
    std::optional<std::uint64_t> version;
    bool json{false};
    cli::dds::DdsCommonOptions common;
};

void say(const std::string& what) {
    std::fprintf(stderr, "magcal command: %s\n", what.c_str());
}

double timeoutOf(const CommandOptions& o) {
    if (o.timeout_s) {
        return *o.timeout_s;
    }
    if (o.kind == magcal_COMMAND_COMPARE) {
        return ACK_TIMEOUT_S + (2.0 * o.orbits + 1.0) * COMPARE_ORBIT_BOUND_S;
    }
    return ACK_TIMEOUT_S;
}

/// A SET argument: a SET string (has '='), a word naming a set the daemon publishes, or a file.
enum class SetSource { STRING, WORD, FILE };
SetSource sourceOf(const std::string& text) {
    if (text == "active" || text == "candidate" || text == "factory") {
        return SetSource::WORD;
    }
    return text.find('=') != std::string::npos ? SetSource::STRING : SetSource::FILE;
}

/// Resolve SET arguments that need no daemon (strings, files); words are resolved later.
cli::ExitCode parseLocalSet(const CommandOptions& o, const std::string& text, magcal_ParamSet& out,
                            const char* which) {
    Result<magcal_ParamSet> set;
    switch (sourceOf(text)) {
        case SetSource::WORD:
            return cli::EXIT_OK;
        case SetSource::STRING:
            set = cli::dds::parseParamSet(text);
            break;
        case SetSource::FILE:
            set = cli::loadParamSetFile(text, o.sensor);
            break;
    }
    if (!set) {
        say(std::string(which) + " '" + text + "': " + set.error().message);
        return cli::EXIT_BAD_INPUT;
    }
    out = *set;
    return cli::EXIT_OK;
}

/// Fill `c` from the kind and its arguments; returns EXIT_OK or the exit code of the failure.
cli::ExitCode buildCommand(const CommandOptions& o, magcal_Command& c) {
    c.kind = o.kind;
    switch (o.kind) {
        case magcal_COMMAND_SET_MODE: {
            const auto mode = mdds::modeFromString(o.args.at(0));
            if (!mode) {
                say("set-mode: unknown mode '" + o.args[0] + "' (auto|manual|frozen)");
                return cli::EXIT_USAGE;
            }
            c.mode = *mode;
            break;
        }
        case magcal_COMMAND_LOAD:
            return parseLocalSet(o, o.args.at(0), c.set_a, "SET");
        case magcal_COMMAND_ACTIVATE:
            if (!o.args.empty() && o.version) {
                say("activate: give the version once (VERSION or --version)");
                return cli::EXIT_USAGE;
            }
            if (o.version) {
                c.target_version = *o.version;
            } else if (!o.args.empty()) {
                try {
                    std::size_t used = 0;
                    c.target_version = std::stoull(o.args[0], &used);
                    if (used != o.args[0].size() || o.args[0][0] == '-') {
                        throw std::invalid_argument("trailing characters");
                    }
                } catch (const std::exception&) {
                    say("activate: VERSION '" + o.args[0] + "' is not a number");
                    return cli::EXIT_BAD_INPUT;
                }
            }
            break;
        case magcal_COMMAND_REVERT: {
            const auto target = mdds::revertTargetFromString(o.args.at(0));
            if (!target) {
                say("revert: unknown target '" + o.args[0] + "' (previous|ground|factory)");
                return cli::EXIT_USAGE;
            }
            c.revert_target = *target;
            break;
        }
        case magcal_COMMAND_COMPARE:
            if (auto rc = parseLocalSet(o, o.args.at(0), c.set_a, "SET_A"); rc != cli::EXIT_OK) {
                return rc;
            }
            if (auto rc = parseLocalSet(o, o.args.at(1), c.set_b, "SET_B"); rc != cli::EXIT_OK) {
                return rc;
            }
            c.compare_orbits = o.orbits;
            break;
        case magcal_COMMAND_RESET:
        case magcal_COMMAND_SAVE:
            break;
    }
    return cli::EXIT_OK;
}

/// What the daemon publishes about its sets: the newest magcal/status and magcal/params of the
/// sensor (both transient local, so a late joiner gets them).
struct DaemonSets {
    std::optional<magcal_Status> status;
    std::optional<magcal_CalibrationParams> params;
};

Result<DaemonSets> fetchDaemonSets(const mdds::Participant& pp, std::uint32_t sensor,
                                   Clock::time_point deadline) {
    auto params = mdds::Reader<magcal_CalibrationParams>::create(pp);
    auto status = mdds::Reader<magcal_Status>::create(pp);
    if (!params || !status) {
        return tl::unexpected(!params ? params.error() : status.error());
    }
    DaemonSets out;
    auto left = [&] {
        return std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now());
    };
    if (auto m = params->waitForWriters(1, left()); !m) {
        return fail(ErrorCode::TIMEOUT, "no publisher of magcal/params: " + m.error().message);
    }
    // Historical samples arrive just after the match; give both topics a short settling time.
    const auto settle = std::min(deadline, Clock::now() + std::chrono::milliseconds(700));
    while (Clock::now() < settle || (!out.params && Clock::now() < deadline)) {
        (void)params->waitForData(std::chrono::milliseconds(50));
        params->take([&](const magcal_CalibrationParams& p, const dds_sample_info_t&) {
            if (p.sensor_id == sensor && (!out.params || out.params->version <= p.version)) {
                out.params = p;
            }
        });
        status->take([&](const magcal_Status& s, const dds_sample_info_t&) {
            if (s.sensor_id == sensor &&
                (!out.status || out.status->time_unix_ns <= s.time_unix_ns)) {
                out.status = s;
            }
        });
    }
    if (!out.params) {
        return fail(ErrorCode::NOT_FOUND,
                    "magcal/params has no set for sensor " + std::to_string(sensor));
    }
    return out;
}

/// `active`, `candidate` or `factory` → the set the daemon publishes under that role.
Result<magcal_ParamSet> resolveWord(const DaemonSets& d, const std::string& word) {
    const auto& p = *d.params;
    const std::string have = "magcal/params carries v" + std::to_string(p.version) + " (" +
                             std::string(mdds::toString(p.origin)) + ")";
    if (word == "factory") {
        if (p.origin == magcal_ORIGIN_FACTORY) {
            return p.param_set;
        }
        return fail(ErrorCode::NOT_FOUND, "the factory set is not published (" + have +
                                              "); 'revert factory' restores it");
    }
    if (!d.status) {
        return fail(ErrorCode::NOT_FOUND, "no magcal/status to tell which set is " + word);
    }
    const auto want =
        word == "active" ? d.status->active_param_version : d.status->candidate_param_version;
    if (want == 0) {
        return fail(ErrorCode::NOT_FOUND, "the daemon has no " + word + " set");
    }
    // magcal/params carries the active set and is written on every activation, while
    // magcal/status is periodic: a newer params version is the active set status has not
    // reported yet.
    const bool ok = word == "active" ? p.version >= want : p.version == want;
    if (!ok) {
        return fail(ErrorCode::NOT_FOUND,
                    "the " + word + " set is v" + std::to_string(want) + " but " + have);
    }
    return p.param_set;
}

/// Fill the word-named SET arguments of `c` from the daemon's publications.
cli::ExitCode resolveWords(const CommandOptions& o, const mdds::Participant& pp,
                           Clock::time_point deadline, magcal_Command& c) {
    std::vector<std::pair<std::size_t, magcal_ParamSet*>> words;
    if (o.kind == magcal_COMMAND_LOAD && sourceOf(o.args[0]) == SetSource::WORD) {
        words.push_back({0, &c.set_a});
    }
    if (o.kind == magcal_COMMAND_COMPARE) {
        for (std::size_t i = 0; i < 2; ++i) {
            if (sourceOf(o.args[i]) == SetSource::WORD) {
                words.push_back({i, i == 0 ? &c.set_a : &c.set_b});
            }
        }
    }
    if (words.empty()) {
        return cli::EXIT_OK;
    }
    auto sets = fetchDaemonSets(pp, o.sensor, deadline);
    if (!sets) {
        say("cannot resolve '" + o.args[words[0].first] + "': " + sets.error().message);
        return cli::EXIT_BAD_INPUT;
    }
    for (const auto& [i, dst] : words) {
        auto set = resolveWord(*sets, o.args[i]);
        if (!set) {
            say("SET '" + o.args[i] + "': " + set.error().message);
            return cli::EXIT_BAD_INPUT;
        }
        *dst = *set;
    }
    return cli::EXIT_OK;
}

/// `v` with `decimals` digits after the point; "–" when not finite (no figure).
std::string num(double v, int decimals = 1) {
    if (!std::isfinite(v)) {
        return "–";
    }
    char buf[48];
    std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
    return buf;
}

json numOrNull(double v) {
    return std::isfinite(v) ? json(v) : json(nullptr);
}

/// The paper's Table 4 (and the Fig. 11 statistics) as JSON; the Markdown table prints it.
json table4(const CommandOptions& o, const magcal_CompareResult& r) {
    json sets = json::array();
    const magcal_CompareLeg* legs[2] = {&r.a, &r.b};
    for (int i = 0; i < 2; ++i) {
        const auto& l = *legs[i];
        const bool sun = l.sun_samples > 0 && std::isfinite(l.sun_mag_angle_error_mean_deg);
        sets.push_back({{"leg", i == 0 ? "A" : "B"},
                        {"set", o.args[static_cast<std::size_t>(i)]},
                        {"param_version", l.param_version},
                        {"orbits", l.orbits},
                        {"samples", l.magnitude_error.n},
                        {"mean_abs_magnitude_error_nT", numOrNull(l.magnitude_error.mean_abs_nT)},
                        {"rms_magnitude_error_nT", numOrNull(l.magnitude_error.rms_nT)},
                        {"max_abs_magnitude_error_nT", numOrNull(l.magnitude_error.max_abs_nT)},
                        {"sun_samples", l.sun_samples},
                        {"sun_mag_angle_error_mean_deg",
                         sun ? json(l.sun_mag_angle_error_mean_deg) : json(nullptr)},
                        {"sun_mag_angle_error_rms_deg",
                         sun ? json(l.sun_mag_angle_error_rms_deg) : json(nullptr)},
                        {"start_time_unix_ns", l.start_time_unix_ns},
                        {"end_time_unix_ns", l.end_time_unix_ns}});
    }
    const double ea = r.a.magnitude_error.mean_abs_nT;
    const double eb = r.b.magnitude_error.mean_abs_nT;
    json better = nullptr;
    if (std::isfinite(ea) && std::isfinite(eb) && r.a.magnitude_error.n > 0 &&
        r.b.magnitude_error.n > 0) {
        better = ea <= eb ? "A" : "B";
    }
    return {{"command_id", r.command_id},
            {"sensor_id", r.sensor_id},
            {"completed", r.completed},
            {"message", std::string(mdds::textOf(r.message))},
            {"sets", sets},
            {"angle_change_deg",
             {{"samples", r.angle_samples},
              {"mean", numOrNull(r.angle_change_mean_deg)},
              {"rms", numOrNull(r.angle_change_rms_deg)},
              {"max", numOrNull(r.angle_change_max_deg)}}},
            {"better", better}};
}

void printTable4(const json& t) {
    std::printf(
        "| leg | set | version | orbits | samples | mean \\|magnitude error\\| [nT] | rms "
        "[nT] | max [nT] | sun samples | sun–mag angle error mean [deg] | rms [deg] |\n");
    std::printf("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    auto d = [](const json& v, int decimals = 1) {
        return v.is_number() ? num(v.get<double>(), decimals) : std::string("–");
    };
    for (const auto& s : t["sets"]) {
        std::printf("| %s | %s | %llu | %u | %u | %s | %s | %s | %u | %s | %s |\n",
                    s["leg"].get<std::string>().c_str(), s["set"].get<std::string>().c_str(),
                    s["param_version"].get<unsigned long long>(), s["orbits"].get<unsigned>(),
                    s["samples"].get<unsigned>(), d(s["mean_abs_magnitude_error_nT"]).c_str(),
                    d(s["rms_magnitude_error_nT"]).c_str(),
                    d(s["max_abs_magnitude_error_nT"]).c_str(), s["sun_samples"].get<unsigned>(),
                    d(s["sun_mag_angle_error_mean_deg"], 3).c_str(),
                    d(s["sun_mag_angle_error_rms_deg"], 3).c_str());
    }
    const auto& a = t["angle_change_deg"];
    std::printf(
        "\nAngle change between the two sets' vectors (Fig. 11), %u samples: mean %s deg, "
        "rms %s deg, max %s deg\n",
        a["samples"].get<unsigned>(), d(a["mean"], 3).c_str(), d(a["rms"], 3).c_str(),
        d(a["max"], 3).c_str());
    if (t["better"].is_string()) {
        std::printf("Lower mean |magnitude error|: set %s\n",
                    t["better"].get<std::string>().c_str());
    }
    if (!t["completed"].get<bool>()) {
        std::printf("Comparison ABORTED: %s\n", t["message"].get<std::string>().c_str());
    }
}

/// After an accepted compare: wait for its result, with progress from magcal/status on stderr.
cli::ExitCode waitForCompare(const CommandOptions& o, const magcal_Command& c,
                             const magcal_CommandAck& ack,
                             mdds::Reader<magcal_CompareResult>& results,
                             mdds::Reader<magcal_Status>& status, Clock::time_point deadline) {
    auto left = [&] {
        return std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now());
    };
    // A daemon that cannot publish results (an older build) is not waited for: the ack is all
    // it will say. Discovery of its writer normally completed together with the ack writer's.
    if (auto m = results.waitForWriters(1, std::min(left(), std::chrono::milliseconds(2000))); !m) {
        say("the daemon publishes no magcal/compare_result; not waiting for the comparison");
        std::printf("%s\n",
                    (o.json ? cli::dds::toJson(ack).dump() : cli::dds::toText(ack)).c_str());
        return cli::EXIT_OK;
    }
    std::string lastProgress;
    while (!cli::dds::stopRequested().load() && left().count() > 0) {
        (void)results.waitForData(std::min(left(), std::chrono::milliseconds(200)));
        std::optional<magcal_CompareResult> mine;
        results.take([&](const magcal_CompareResult& r, const dds_sample_info_t& info) {
            if (info.valid_data && r.command_id == c.command_id) {
                mine = r;
            }
        });
        status.take([&](const magcal_Status& s, const dds_sample_info_t&) {
            // A status from before the comparison was armed (idle, 0 orbits) is no progress.
            if (s.sensor_id != o.sensor || s.compare_orbits_total == 0) {
                return;
            }
            const std::string p = "compare: " + std::string(mdds::toString(s.compare_state)) +
                                  ", orbit " + std::to_string(s.compare_orbits_done) + "/" +
                                  std::to_string(s.compare_orbits_total);
            if (p != lastProgress) {
                std::fprintf(stderr, "%s\n", p.c_str());
                lastProgress = p;
            }
        });
        if (mine) {
            const json t = table4(o, *mine);
            if (o.json) {
                std::printf("%s\n", json{{"ack", cli::dds::toJson(ack)},
                                         {"compare", t},
                                         {"result", cli::dds::toJson(*mine)}}
                                        .dump(2)
                                        .c_str());
            } else {
                std::printf("%s\n\n", cli::dds::toText(ack).c_str());
                printTable4(t);
            }
            return mine->completed ? cli::EXIT_OK : cli::EXIT_BAD_INPUT;
        }
    }
    say("no magcal/compare_result for command " + std::to_string(c.command_id) + " within " +
        num(timeoutOf(o), 0) + " s" + (cli::dds::stopRequested().load() ? " (interrupted)" : "") +
        "; the daemon goes on comparing, `magcal echo magcal/compare_result` shows the result");
    return cli::EXIT_BAD_INPUT;
}

cli::ExitCode runCommand(const CommandOptions& o) {
    magcal_Command c{};
    if (const auto rc = buildCommand(o, c); rc != cli::EXIT_OK) {
        return rc;
    }
    const auto start = Clock::now();
    const auto deadline =
        start + std::chrono::milliseconds(static_cast<long long>(timeoutOf(o) * 1e3));
    // The ack wait is bounded by ACK_TIMEOUT_S (or --timeout) even for a long compare.
    const auto ackDeadline =
        std::min(deadline, start + std::chrono::milliseconds(static_cast<long long>(
                                       (o.timeout_s ? *o.timeout_s : ACK_TIMEOUT_S) * 1e3)));
    auto remaining = [&](Clock::time_point until) {
        return std::chrono::duration_cast<std::chrono::milliseconds>(until - Clock::now());
    };

    auto pp = cli::dds::makeParticipant(o.common);
    if (!pp) {
        say(pp.error().message);
        return cli::EXIT_BAD_INPUT;
    }
    if (const auto rc = resolveWords(o, *pp, ackDeadline, c); rc != cli::EXIT_OK) {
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

    auto acks = mdds::Reader<magcal_CommandAck>::create(*pp);
    auto writer = mdds::Writer<magcal_Command>::create(*pp);
    if (!acks || !writer) {
        say((!acks ? acks.error() : writer.error()).message);
        return cli::EXIT_BAD_INPUT;
    }
    // compare: subscribe to the result and the status before sending, so discovery overlaps.
    std::optional<mdds::Reader<magcal_CompareResult>> results;
    std::optional<mdds::Reader<magcal_Status>> status;
    if (o.kind == magcal_COMMAND_COMPARE) {
        auto r = mdds::Reader<magcal_CompareResult>::create(*pp);
        auto s = mdds::Reader<magcal_Status>::create(*pp);
        if (!r || !s) {
            say((!r ? r.error() : s.error()).message);
            return cli::EXIT_BAD_INPUT;
        }
        results.emplace(std::move(*r));
        status.emplace(std::move(*s));
    }
    // Acks are volatile: match the daemon's ack writer before sending, or the ack may be lost.
    if (auto m = writer->waitForReaders(1, remaining(ackDeadline)); !m) {
        say("no daemon reads magcal/command on domain " + std::to_string(o.common.domain) + ": " +
            m.error().message);
        return cli::EXIT_BAD_INPUT;
    }
    if (auto m = acks->waitForWriters(1, remaining(ackDeadline)); !m) {
        say("no writer of magcal/command_ack: " + m.error().message);
        return cli::EXIT_BAD_INPUT;
    }
    if (const auto st = writer->write(c); !st.ok()) {
        say(mdds::toError(st.rc, "dds_write(magcal/command)").message);
        return cli::EXIT_BAD_INPUT;
    }
    cli::dds::installStopHandlers();
    const auto resendPeriod =
        std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(RESEND_PERIOD_S));
    auto nextResend = Clock::now() + resendPeriod;
    unsigned resends = 0;
    while (!cli::dds::stopRequested().load() && remaining(ackDeadline).count() > 0) {
        if (Clock::now() >= nextResend) {
            nextResend = Clock::now() + resendPeriod;
            ++resends;
            std::fprintf(stderr,
                         "magcal: no ack yet for command %llu after %.1f s: writing it again "
                         "(same id: the daemon executes it once)\n",
                         static_cast<unsigned long long>(c.command_id), RESEND_PERIOD_S * resends);
            if (const auto st = writer->write(c); !st.ok()) {
                say(mdds::toError(st.rc, "dds_write(magcal/command)").message);
                return cli::EXIT_BAD_INPUT;
            }
        }
        (void)acks->waitForData(std::min(
            {remaining(ackDeadline),
             std::chrono::duration_cast<std::chrono::milliseconds>(nextResend - Clock::now()),
             std::chrono::milliseconds(100)}));
        std::optional<magcal_CommandAck> mine;
        acks->take([&](const magcal_CommandAck& a, const dds_sample_info_t&) {
            if (a.command_id == c.command_id) {
                mine = a;
            }
        });
        if (!mine) {
            continue;
        }
        if (resends > 0 && mine->reason == magcal_ACK_DUPLICATE) {
            std::fprintf(stderr,
                         "magcal: command %llu reached the daemon more than once; this ack "
                         "reports its one execution\n",
                         static_cast<unsigned long long>(c.command_id));
        }
        if (o.kind == magcal_COMMAND_COMPARE && mine->accepted) {
            return waitForCompare(o, c, *mine, *results, *status, deadline);
        }
        std::printf("%s\n",
                    (o.json ? cli::dds::toJson(*mine).dump() : cli::dds::toText(*mine)).c_str());
        return mine->accepted ? cli::EXIT_OK : cli::EXIT_BAD_INPUT;
    }
    say("no ack for command " + std::to_string(c.command_id) + " (" + o.kindName + ") within " +
        num(std::chrono::duration<double>(ackDeadline - start).count(), 1) + " s");
    return cli::EXIT_BAD_INPUT;
}

constexpr const char* SET_HELP =
    "SET is one of: a SET string, 'g=GX,GY,GZ;b=BX,BY,BZ' (paper form, B_C = g∘(B_M + b), b in "
    "nT) or 'M=M11,...,M33;o=OX,OY,OZ' (B_C = M·(B_M − o), o in nT); a JSON file written by "
    "'magcal replay --json' (FILE#NAME picks the set NAME of its \"sets\"), or printed by "
    "'magcal params --json' (one object, or an array: FILE#SENSOR_ID or --sensor picks), or a "
    "bare {\"model\",\"matrix\",\"offset_S_nT\",\"hk\"} object; a text file holding a SET "
    "string; or the word 'active' (the daemon's active set), 'candidate' (its pending "
    "candidate) or 'factory' (its factory set), resolved from magcal/status and magcal/params "
    "when the daemon publishes that set.";

void setupCommand(CLI::App& sub, cli::ExitCode& exitCode) {
    sub.require_subcommand(1);
    sub.footer(
        "Each KIND has its own --help. Exit 0 only when the ack says accepted (compare: and the "
        "result is complete); 1 rejected, aborted, timeout, no daemon or a bad SET; 2 usage "
        "error.");
    auto withOpts = [&](const char* name, magcal_CommandKind kind, const char* what) {
        auto opts = std::make_shared<CommandOptions>();
        opts->kind = kind;
        opts->kindName = name;
        CLI::App* k = sub.add_subcommand(name, what);
        k->add_option("--sensor", opts->sensor, "sensor id the command is for (default 0)");
        k->add_option("--timeout", opts->timeout_s,
                      kind == magcal_COMMAND_COMPARE
                          ? "seconds [s] to wait for the daemon, its ack and the result (default "
                            "10 s + (2N+1)·6000 s: 2N orbits of at most 100 min after the first "
                            "ascending node)"
                          : "seconds [s] to wait for the daemon and its ack (default 10)")
            ->check(CLI::PositiveNumber);
        k->add_flag("--json", opts->json,
                    kind == magcal_COMMAND_COMPARE
                        ? "print one JSON object {\"ack\", \"compare\" (the Table 4 figures), "
                          "\"result\" (the raw magcal/compare_result)}"
                        : "print the ack as one JSON line");
        cli::dds::addCommonOptions(*k, opts->common);
        k->callback([opts, &exitCode] { exitCode = runCommand(*opts); });
        return std::make_pair(k, opts);
    };

    {
        auto [k, o] = withOpts("set-mode", magcal_COMMAND_SET_MODE,
                               "Set the online policy mode: auto (activate a learned set when "
                               "its held-out validation error improves), manual (publish "
                               "learned sets as candidates for 'activate'), frozen (no "
                               "learning; the active set is fixed)");
        o->args.resize(1);
        k->add_option("MODE", o->args[0], "auto | manual | frozen")->required();
    }
    {
        auto [k, o] = withOpts("load", magcal_COMMAND_LOAD,
                               "Upload a ground parameter set. The daemon checks it against its "
                               "bounds (gains, off-diagonal, offsets [nT], housekeeping "
                               "coefficients [nT per unit]) and stores it as the ground set and "
                               "the newest candidate (not yet active: 'activate' applies it)");
        o->args.resize(1);
        k->add_option("SET", o->args[0], "the set to upload")->required();
        k->footer(SET_HELP);
    }
    {
        auto [k, o] = withOpts("activate", magcal_COMMAND_ACTIVATE,
                               "Make a candidate the active set (a new version). The change from "
                               "the active set must be within max_gain_change and "
                               "max_offset_change_nT; the new set is then watched and rolled "
                               "back automatically if validation gets worse. Refused while "
                               "frozen or comparing");
        k->add_option("VERSION", o->args, "candidate version (default: the newest candidate)")
            ->expected(0, 1);
        k->add_option("--version", o->version,
                      "candidate version, as VERSION (0 = the newest candidate)");
    }
    {
        auto [k, o] = withOpts("revert", magcal_COMMAND_REVERT,
                               "Make an earlier set active again, as a new version: previous "
                               "(the set active before the current one), ground (the last "
                               "uploaded set) or factory (the factory set)");
        o->args.resize(1);
        k->add_option("TARGET", o->args[0], "previous | ground | factory")->required();
    }
    (void)withOpts("reset", magcal_COMMAND_RESET,
                   "Restart the online estimators from the active set (which is kept)");
    {
        auto [k, o] =
            withOpts("compare", magcal_COMMAND_COMPARE,
                     "On-orbit A/B test (the paper's Table 4): from the next ascending node the "
                     "output is calibrated with SET_A for N orbits, then with SET_B for N orbits "
                     "(orbits counted from adcs/orbit; the estimators keep learning; the active "
                     "set is unchanged). Waits for magcal/compare_result (progress on stderr) "
                     "and prints per set the mean |magnitude error| against the field model "
                     "[nT], the sun–mag angle error [deg] when adcs/sun_vector is present, the "
                     "orbits, and the angle between the two sets' vectors (Fig. 11) [deg]");
        o->args.resize(2);
        k->add_option("SET_A", o->args[0], "the set run first")->required();
        k->add_option("SET_B", o->args[1], "the set run second")->required();
        k->add_option("--orbits", o->orbits, "orbits per set, N >= 1")
            ->required()
            ->check(CLI::PositiveNumber);
        k->footer(SET_HELP);
    }
    (void)withOpts("save", magcal_COMMAND_SAVE,
                   "Persist the active set and the estimator state to the state store now");
}

const bool registered = magcal::cli::registerCommand(
    {"command",
     "Send a command to magcald and wait for its ack (exit 0 only if accepted); KIND --help "
     "for each",
     &setupCommand});

}  // namespace
