/// @file cmd_echo.cpp
/// @brief `magcal echo TOPIC [--count N] [--json] [--domain ID] [--timeout S]`: print the
/// samples of one magcal topic, one per line (JSON Lines with --json).

#include <chrono>
#include <cstdio>
#include <memory>
#include <string>

#include "command_registry.hpp"
#include "dds/reader.hpp"
#include "dds/topics.hpp"
#include "dds_cli.hpp"

namespace {

using namespace magcal;
namespace mdds = magcal::dds;

struct EchoOptions {
    std::string topic;
    long count{0};  // 0 = until interrupted
    bool json{false};
    double timeout_s{0};  // 0 = no limit
    cli::dds::DdsCommonOptions common;
};

template <typename T>
cli::ExitCode echoTopic(const mdds::Participant& pp, const EchoOptions& o) {
    auto reader = mdds::Reader<T>::create(pp);
    if (!reader) {
        std::fprintf(stderr, "magcal echo: %s\n", reader.error().message.c_str());
        return cli::EXIT_BAD_INPUT;
    }
    const auto start = std::chrono::steady_clock::now();
    long printed = 0;
    while (!cli::dds::stopRequested().load() && (o.count == 0 || printed < o.count)) {
        if (o.timeout_s > 0 &&
            std::chrono::steady_clock::now() - start > std::chrono::duration<double>(o.timeout_s)) {
            std::fprintf(stderr, "magcal echo: %ld of %ld sample(s) of %s within --timeout %g s\n",
                         printed, o.count, o.topic.c_str(), o.timeout_s);
            return o.count == 0 ? cli::EXIT_OK : cli::EXIT_BAD_INPUT;
        }
        auto ready = reader->waitForData(std::chrono::milliseconds(100));
        if (!ready) {
            std::fprintf(stderr, "magcal echo: %s\n", ready.error().message.c_str());
            return cli::EXIT_BAD_INPUT;
        }
        reader->take(
            [&](const T& s, const dds_sample_info_t&) {
                if (o.count != 0 && printed >= o.count) {
                    return;
                }
                const std::string line = o.json ? cli::dds::toJson(s).dump() : cli::dds::toText(s);
                std::printf("%s\n", line.c_str());
                ++printed;
            },
            16);
        std::fflush(stdout);
    }
    return cli::EXIT_OK;
}

cli::ExitCode runEcho(const EchoOptions& o) {
    const mdds::TopicSpec* spec = mdds::findTopic(o.topic);
    if (spec == nullptr) {
        std::string known;
        std::size_t n = 0;
        const mdds::TopicSpec* all = mdds::allTopics(n);
        for (std::size_t i = 0; i < n; ++i) {
            known += (i ? ", " : "") + std::string(all[i].name);
        }
        std::fprintf(stderr, "magcal echo: unknown topic '%s' (known: %s)\n", o.topic.c_str(),
                     known.c_str());
        return cli::EXIT_BAD_INPUT;
    }
    auto pp = cli::dds::makeParticipant(o.common);
    if (!pp) {
        std::fprintf(stderr, "magcal echo: %s\n", pp.error().message.c_str());
        return cli::EXIT_BAD_INPUT;
    }
    cli::dds::installStopHandlers();
    switch (spec->kind) {
        case mdds::TopicKind::RAW:
            return echoTopic<magcal_MagRaw>(*pp, o);
        case mdds::TopicKind::CALIBRATED:
            return echoTopic<magcal_MagCalibrated>(*pp, o);
        case mdds::TopicKind::PARAMS:
            return echoTopic<magcal_CalibrationParams>(*pp, o);
        case mdds::TopicKind::STATUS:
            return echoTopic<magcal_Status>(*pp, o);
        case mdds::TopicKind::COMMAND:
            return echoTopic<magcal_Command>(*pp, o);
        case mdds::TopicKind::COMMAND_ACK:
            return echoTopic<magcal_CommandAck>(*pp, o);
        case mdds::TopicKind::ORBIT:
            return echoTopic<magcal_OrbitState>(*pp, o);
        case mdds::TopicKind::HOUSEKEEPING:
            return echoTopic<magcal_Housekeeping>(*pp, o);
        case mdds::TopicKind::SUN_VECTOR:
            return echoTopic<magcal_SunVector>(*pp, o);
        case mdds::TopicKind::ROS_MAGNETIC_FIELD:
            return echoTopic<sensor_msgs_msg_dds__MagneticField_>(*pp, o);
        case mdds::TopicKind::COMPARE_RESULT:
            return echoTopic<magcal_CompareResult>(*pp, o);
    }
    return cli::EXIT_BAD_INPUT;
}

void setupEcho(CLI::App& sub, cli::ExitCode& exitCode) {
    auto opts = std::make_shared<EchoOptions>();
    sub.add_option("TOPIC", opts->topic,
                   "topic name, e.g. magcal/calibrated, magcal/status, adcs/orbit, "
                   "rt/magcal/magnetic_field")
        ->required();
    sub.add_option("--count", opts->count, "stop after N samples (default: until Ctrl-C)")
        ->check(CLI::NonNegativeNumber);
    sub.add_flag("--json", opts->json, "one JSON object per line");
    sub.add_option("--timeout", opts->timeout_s,
                   "give up after S seconds; with --count, fewer samples is an error (exit 1)")
        ->check(CLI::NonNegativeNumber);
    cli::dds::addCommonOptions(sub, opts->common);
    sub.callback([opts, &exitCode] { exitCode = runEcho(*opts); });
}

const bool registered = magcal::cli::registerCommand(
    {"echo", "Print the samples of a magcal DDS topic (text or JSON Lines)", &setupEcho});

}  // namespace
