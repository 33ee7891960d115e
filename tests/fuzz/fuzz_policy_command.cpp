/// @file fuzz_policy_command.cpp
/// @brief The daemon's command path (idl Command -> dds_convert fromIdl -> policy Command ->
/// PolicyRunner::onCommand -> Policy -> state store -> CommandResult -> dds_convert toIdl ack)
/// over sequences of
/// commands built from the input, on an in-memory state store, then a restart from that store.
///
/// Each command takes its fields from the input as Cyclone DDS delivers them: every number raw,
/// enumerators within their IDL range (Cyclone drops a sample whose enumerator is out of range
/// when it deserialises, so the daemon never sees one). Doubles come from a palette of the
/// values that matter (the bounds, their neighbours, zero, NaN, inf, huge, denormal) or raw.
/// Invariants: every ack answers its command (same id, a NUL-terminated message, a reason in
/// range), the active version never decreases and never exceeds the last version handed out,
/// a repeated id is acknowledged as DUPLICATE with the first outcome, and a restarted runner
/// hands out versions above every version acknowledged before.

#include <cmath>
#include <cstring>
#include <limits>
#include <map>

#include "app/dds_convert.hpp"
#include "app/policy_runner.hpp"
#include "app/state_store.hpp"
#include "harness.hpp"
#include "memory_file_system.hpp"

namespace {

using namespace magcal;
namespace d = magcal::daemon;
namespace pol = magcal::policy;

double number(fuzz::Input& in) {
    static constexpr double PALETTE[] = {0.0,
                                         1.0,
                                         -1.0,
                                         0.5,
                                         0.84,
                                         1.2,
                                         2.0,
                                         2.0000001,
                                         0.19,
                                         0.21,
                                         35766.7,
                                         -5601.3,
                                         19999.0,
                                         20001.0,
                                         200000.0,
                                         -250000.0,
                                         1e300,
                                         -1e300,
                                         5e-324,
                                         std::numeric_limits<double>::quiet_NaN(),
                                         std::numeric_limits<double>::infinity(),
                                         -std::numeric_limits<double>::infinity()};
    constexpr std::size_t N = sizeof PALETTE / sizeof PALETTE[0];
    const std::uint8_t b = in.byte();
    if (b < 2 * N) {
        return PALETTE[b % N];
    }
    std::uint64_t raw = in.u32();
    raw |= static_cast<std::uint64_t>(in.u32()) << 32U;
    double v = 0.0;
    std::memcpy(&v, &raw, sizeof v);
    return v;
}

void paramSet(fuzz::Input& in, magcal_ParamSet& s) {
    s.model = static_cast<magcal_ModelKind>(in.byte() % 4U);
    const bool identity = (in.byte() & 1U) != 0;
    for (int i = 0; i < 9; ++i) {
        s.matrix[i] = identity ? (i % 4 == 0 ? 1.0 : 0.0) : number(in);
    }
    for (double& o : s.offset_S_nT) {
        o = number(in);
    }
    const std::uint8_t hk = in.byte();
    for (unsigned k = 0; k < magcal_HK_MAX_TERMS; ++k) {
        s.hk_channel[k] = (hk >> k) & 1U ? static_cast<magcal_HkChannel>(1U + in.byte() % 10U)
                                         : magcal_HK_CHANNEL_NONE;
        for (unsigned i = 0; i < 3; ++i) {
            s.hk_coeff_S_nT_per_unit[3 * k + i] = (hk >> k) & 1U ? number(in) : 0.0;
        }
    }
}

magcal_Command command(fuzz::Input& in) {
    magcal_Command c{};
    const std::uint8_t id = in.byte();
    c.command_id = id < 200 ? id % 16U : in.u32();  // few ids, so repeats happen
    c.sensor_id = in.byte() % 4U == 0 ? 9U : 3U;    // mostly the configured sensor
    c.kind = static_cast<magcal_CommandKind>(in.byte() % 7U);
    c.issued_time_unix_ns = static_cast<std::int64_t>(in.u32()) * 1000;
    c.mode = static_cast<magcal_Mode>(in.byte() % 3U);
    c.revert_target = static_cast<magcal_RevertTarget>(in.byte() % 3U);
    c.target_version = in.byte() % 12U;
    paramSet(in, c.set_a);
    if (c.kind == magcal_COMMAND_COMPARE) {
        paramSet(in, c.set_b);
    }
    c.compare_orbits = in.byte() < 240 ? in.byte() % 20U : in.u32();
    const std::string_view issuer = in.text(in.byte() % sizeof c.issuer);
    std::memcpy(c.issuer, issuer.data(), issuer.size());
    return c;
}

geo::FrameTransformer frames() {
    geo::FrameConfig fc;
    fc.time.allowLeapTableExtrapolation = true;
    auto f = geo::FrameTransformer::create(fc);
    FUZZ_CHECK(f.has_value(), "no frame transformer");
    return *f;
}

d::PolicyRunner::Options options(pol::Mode mode) {
    d::PolicyRunner::Options o;
    o.policy.mode = mode;
    o.policy.requireObservability = false;
    o.policy.sensorId = 3;
    o.sensorId = 3;
    o.model = "sym";  // the stored sets' model text
    o.spec.kind = calib::ModelKind::SYM;
    // No sample reaches these windows here; a small one keeps the per-input construction
    // (the default 8192 observations, zeroed) from costing most of each execution.
    o.qualityWindowSamples = 16;
    return o;
}

d::StoreOptions storeOptions() {
    d::StoreOptions o;
    o.dir = "/state";
    o.backgroundWrites = false;
    return o;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    fuzz::Input in(data, size);
    const auto mode = static_cast<pol::Mode>(in.byte() % 3U);
    fuzz::MemoryFileSystem fs;
    std::FILE* devNull = std::fopen("/dev/null", "w");
    FUZZ_CHECK(devNull != nullptr, "cannot open /dev/null");
    d::Logger log(d::LogLevel::DEBUG, devNull);
    const calib::CalibrationParams factory{};
    const d::PolicyRunner::Sinks sinks{};
    std::uint64_t maxAcked = 0;
    {
        d::StateStore store(fs, storeOptions());
        (void)store.open();
        d::PolicyRunner runner(options(mode), factory, frames(), store, log, 1.8e9);
        runner.restore();
        std::map<std::uint64_t, magcal_CommandAck> first;
        std::uint64_t lastActive = runner.policy().active().version;
        std::int64_t now_ns = 1'800'000'000'000'000'000;
        for (int n = 0; n < 32 && in.remaining() > 0; ++n) {
            const magcal_Command c = command(in);
            now_ns += 1'000'000'000;
            const pol::CommandResult r = runner.onCommand(d::fromIdl(c), static_cast<double>(n));
            magcal_CommandAck ack{};
            d::toIdl(r, 3U, now_ns, ack);
            FUZZ_CHECK(r.commandId == c.command_id, "a result for another command");
            runner.drainEvents(sinks, now_ns, static_cast<double>(n));
            FUZZ_CHECK(ack.command_id == c.command_id, "an ack for another command");
            FUZZ_CHECK(std::memchr(ack.message, '\0', sizeof ack.message) != nullptr,
                       "an ack message without its NUL");
            FUZZ_CHECK(static_cast<unsigned>(ack.reason) <= 9U, "an ack reason out of range");
            if (c.command_id != 0) {
                if (const auto it = first.find(c.command_id); it != first.end()) {
                    FUZZ_CHECK(
                        ack.reason == magcal_ACK_DUPLICATE && ack.accepted == it->second.accepted,
                        "a repeated command id was executed again");
                } else {
                    first.emplace(c.command_id, ack);
                }
            }
            const pol::Policy& p = runner.policy();
            FUZZ_CHECK(p.active().version >= lastActive, "the active version went back");
            FUZZ_CHECK(p.active().version <= p.lastVersion(),
                       "an active version above the last one handed out");
            lastActive = p.active().version;
            if (ack.accepted) {
                maxAcked = std::max(maxAcked, ack.param_version);
            }
        }
        (void)store.flush(100.0);
    }
    // A restart from what was stored: versions continue above every acknowledged one.
    d::StateStore store(fs, storeOptions());
    (void)store.open();
    d::PolicyRunner runner(options(mode), factory, frames(), store, log, 1.8e9 + 100.0);
    runner.restore();
    FUZZ_CHECK(runner.policy().lastVersion() >= maxAcked,
               "after a restart the version counter is below an acknowledged version");
    std::fclose(devNull);
    return 0;
}
