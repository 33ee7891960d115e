/// @file cmd_params.cpp
/// @brief `magcal params [--json] [--sensor ID] [--timeout S]`: the current parameter set of
/// each sensor, from magcal/params (transient local: the daemon's writer replays the newest set
/// per sensor to this late joiner).

#include <chrono>
#include <cstdio>
#include <map>
#include <memory>
#include <optional>

#include "command_registry.hpp"
#include "dds/reader.hpp"
#include "dds_cli.hpp"

namespace {

using namespace magcal;
namespace mdds = magcal::dds;

struct ParamsOptions {
    bool json{false};
    std::optional<std::uint32_t> sensor;
    double timeout_s{5.0};
    cli::dds::DdsCommonOptions common;
};

cli::ExitCode runParams(const ParamsOptions& o) {
    auto pp = cli::dds::makeParticipant(o.common);
    if (!pp) {
        std::fprintf(stderr, "magcal params: %s\n", pp.error().message.c_str());
        return cli::EXIT_BAD_INPUT;
    }
    auto reader = mdds::Reader<magcal_CalibrationParams>::create(*pp);
    if (!reader) {
        std::fprintf(stderr, "magcal params: %s\n", reader.error().message.c_str());
        return cli::EXIT_BAD_INPUT;
    }
    const auto timeout = std::chrono::milliseconds(static_cast<long>(o.timeout_s * 1000.0));
    if (auto m = reader->waitForWriters(1, timeout); !m) {
        std::fprintf(stderr, "magcal params: no publisher of magcal/params on domain %u (%s)\n",
                     o.common.domain, m.error().message.c_str());
        return cli::EXIT_BAD_INPUT;
    }
    // The historical data arrives right after the match; collect for a short settling time
    // (or until the requested sensor is in).
    std::map<std::uint32_t, magcal_CalibrationParams> newest;
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    auto settle = std::chrono::steady_clock::now() + std::chrono::milliseconds(500);
    while (std::chrono::steady_clock::now() < deadline) {
        (void)reader->waitForData(std::chrono::milliseconds(50));
        reader->take([&](const magcal_CalibrationParams& p, const dds_sample_info_t&) {
            auto it = newest.find(p.sensor_id);
            if (it == newest.end() || it->second.version <= p.version) {
                newest[p.sensor_id] = p;
            }
        });
        const bool haveWanted = o.sensor ? newest.count(*o.sensor) > 0 : !newest.empty();
        if (haveWanted && std::chrono::steady_clock::now() >= settle) {
            break;
        }
    }
    nlohmann::json out = nlohmann::json::array();
    int shown = 0;
    for (const auto& [id, p] : newest) {
        if (o.sensor && *o.sensor != id) {
            continue;
        }
        ++shown;
        if (o.json) {
            out.push_back(cli::dds::toJson(p));
        } else {
            std::printf("%s\n", cli::dds::toText(p).c_str());
        }
    }
    if (shown == 0) {
        std::fprintf(stderr, "magcal params: no parameter set%s within %g s\n",
                     o.sensor ? (" for sensor " + std::to_string(*o.sensor)).c_str() : "",
                     o.timeout_s);
        return cli::EXIT_BAD_INPUT;
    }
    if (o.json) {
        std::printf("%s\n", (o.sensor ? out[0] : out).dump(2).c_str());
    }
    return cli::EXIT_OK;
}

void setupParams(CLI::App& sub, cli::ExitCode& exitCode) {
    auto opts = std::make_shared<ParamsOptions>();
    sub.add_flag("--json", opts->json,
                 "JSON: an array of sets (one per sensor), or one object with --sensor");
    sub.add_option("--sensor", opts->sensor, "only this sensor id");
    sub.add_option("--timeout", opts->timeout_s, "seconds to wait for the daemon (default 5)")
        ->check(CLI::PositiveNumber);
    cli::dds::addCommonOptions(sub, opts->common);
    sub.callback([opts, &exitCode] { exitCode = runParams(*opts); });
}

const bool registered = magcal::cli::registerCommand(
    {"params", "Show the daemon's active calibration parameter set(s) (magcal/params)",
     &setupParams});

}  // namespace
