// SPDX-License-Identifier: Apache-2.0
#include "app/command_service.hpp"

#include <cmath>
#include <utility>
#include <vector>

namespace magcal::daemon {

Result<CommandService> CommandService::create(const dds::Participant& participant, bool simulated) {
    CommandService s;
    auto commands = dds::Reader<magcal_Command>::create(participant);
    if (!commands) {
        return tl::unexpected<Error>(commands.error());
    }
    s.m_commands.emplace(std::move(*commands));
    auto acks = dds::Writer<magcal_CommandAck>::create(participant);
    if (!acks) {
        return tl::unexpected<Error>(acks.error());
    }
    s.m_acks.emplace(std::move(*acks));
    auto compare = dds::Writer<magcal_CompareResult>::create(participant);
    if (!compare) {
        return tl::unexpected<Error>(compare.error());
    }
    s.m_compare.emplace(std::move(*compare));
    auto sun = dds::Reader<magcal_SunVector>::create(participant);
    if (!sun) {
        return tl::unexpected<Error>(sun.error());
    }
    s.m_sun.emplace(std::move(*sun));
    if (simulated) {
        auto simSun = dds::Writer<magcal_SunVector>::create(participant);
        if (!simSun) {
            return tl::unexpected<Error>(simSun.error());
        }
        s.m_simSun.emplace(std::move(*simSun));
    }
    return s;
}

void CommandService::onSimSample(const sim::SimSample& truth, const Eigen::Matrix3d& dcmBodySensor,
                                 SunEphemeris& ephemeris) noexcept {
    if (!m_simSun) {
        return;
    }
    const Eigen::Vector3d sun_gcrs = ephemeris.sunGcrs(truth.t_unix_s, truth.orbit.pos_gcrs_m);
    const Eigen::Vector3d sun_B = dcmBodySensor * (truth.dcm_S_gcrs * sun_gcrs);
    (void)m_simSun->publish([&](magcal_SunVector& v) {
        v.seq = ++m_simSeq;
        v.time_unix_ns = static_cast<std::int64_t>(std::llround(truth.t_unix_s * 1e9));
        v.sun_B[0] = sun_B.x();
        v.sun_B[1] = sun_B.y();
        v.sun_B[2] = sun_B.z();
        v.sigma_rad = 0.0;  // the simulator's Sun is exact
        v.valid = !truth.eclipse;
    });
}

void CommandService::takeSun(PolicyRunner& runner) noexcept {
    (void)m_sun->take(
        [&](const magcal_SunVector& v, const dds_sample_info_t&) { runner.onSunVector(v); }, 4);
}

int CommandService::service(PolicyRunner& runner, const PolicyRunner::Sinks& sinks,
                            std::int64_t wall_unix_ns, double mono_s) {
    // Copy out first: handling a command may publish (acks, params), which must not happen
    // while the reader's loan is held.
    std::vector<magcal_Command> pending;
    (void)m_commands->take(
        [&](const magcal_Command& c, const dds_sample_info_t&) { pending.push_back(c); }, 64);
    runner.statusTick();  // the observability gate's input, throttled by samples
    std::vector<magcal_CommandAck> acks;
    acks.reserve(pending.size());
    for (const auto& c : pending) {
        acks.push_back(runner.onCommand(c, wall_unix_ns, mono_s));
    }
    PolicyRunner::Sinks s = sinks;
    if (!s.publishCompare) {
        s.publishCompare = [this](const magcal_CompareResult& r) { (void)m_compare->write(r); };
    }
    // Events first (persist, publish params), then the acks: an operator who reads magcal/params
    // after the ack of "activate" sees the new set.
    runner.drainEvents(s, wall_unix_ns, mono_s);
    for (const auto& a : acks) {
        (void)m_acks->write(a);
    }
    return static_cast<int>(pending.size());
}

}  // namespace magcal::daemon
