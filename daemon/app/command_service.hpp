// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file command_service.hpp
/// @brief The DDS side of the policy (issue 8) in magcald: reader of `magcal/command`, writers of
/// `magcal/command_ack` and `magcal/compare_result`, reader of `adcs/sun_vector`, and (in
/// simulation) the simulator side's `adcs/sun_vector` writer. It hands everything to the
/// PolicyRunner; app.cpp calls `create` once, `onSimSample`/`takeSun` per sample and
/// `service` from the control path.
///
/// Authentication: magcald's participant is created from `dds.config_file`; with DDS Security
/// the governance/permissions decide who may write `magcal/command`, so an unauthorised
/// participant's command never reaches `service` (tests/integration/dds/dds_security_test.cpp).

#include <cstdint>
#include <optional>

#include "app/policy_runner.hpp"
#include "dds/participant.hpp"
#include "dds/reader.hpp"
#include "dds/writer.hpp"
#include "sim/simulator.hpp"

namespace magcal::daemon {

class CommandService {
public:
    /// Create the entities. `simulated`: also the simulator side's sun-vector writer.
    static Result<CommandService> create(const dds::Participant& participant, bool simulated);

    /// Simulator side (hot path, no allocation): publish adcs/sun_vector for this sample:
    /// sun_B = dcmBodySensor · dcm_S_gcrs · (unit Sun direction from the spacecraft), valid
    /// outside the eclipse.
    void onSimSample(const sim::SimSample& truth, const Eigen::Matrix3d& dcmBodySensor,
                     SunEphemeris& ephemeris) noexcept;
    /// Daemon side (hot path, no allocation): hand the newest adcs/sun_vector to the runner.
    void takeSun(PolicyRunner& runner) noexcept;

    /// Control path: answer every pending command (ack each), then execute the policy's
    /// events. Returns the number of commands handled.
    int service(PolicyRunner& runner, const PolicyRunner::Sinks& sinks, std::int64_t wall_unix_ns,
                double mono_s);

    const dds::Writer<magcal_CompareResult>& compareWriter() const noexcept { return *m_compare; }

private:
    CommandService() = default;
    std::optional<dds::Reader<magcal_Command>> m_commands;
    std::optional<dds::Writer<magcal_CommandAck>> m_acks;
    std::optional<dds::Writer<magcal_CompareResult>> m_compare;
    std::optional<dds::Reader<magcal_SunVector>> m_sun;
    std::optional<dds::Writer<magcal_SunVector>> m_simSun;
    std::uint64_t m_simSeq{0};
};

}  // namespace magcal::daemon
