// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file dds_adapter.hpp
/// @brief magcald's DDS boundary: owns the participant and every reader and writer the daemon
/// uses, and does every conversion between the daemon's types (records.hpp) and the IDL
/// (dds_convert.hpp). Nothing else in daemon/app sees `idl/magcal.h` or a dds::Writer.
///
/// | direction | topics | caller |
/// |---|---|---|
/// | in, per sample | adcs/orbit, adcs/housekeeping, adcs/sun_vector | SamplePipeline |
/// | out, per sample | magcal/calibrated, magcal/raw, rt/magcal/magnetic_field | SamplePipeline |
/// | out, simulation | adcs/orbit, adcs/housekeeping, adcs/sun_vector (simulator side) |
/// PacedSimSource | | in/out, control | magcal/command → magcal/command_ack, magcal/compare_result,
/// magcal/params, magcal/status | Controller |
///
/// Every write is checked: a failed one is counted (writeFailures(), on magcal/status as
/// samples_lost) and never retried. Per-sample calls are noexcept and allocation-free
/// (preallocated samples, SHM loans); control calls may allocate.
///
/// Authentication: the participant is created from `dds.config_file`; with DDS Security the
/// governance/permissions decide who may write `magcal/command`
/// (tests/integration/dds/dds_security_test.cpp).

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "app/log.hpp"
#include "app/orbit_buffer.hpp"
#include "app/records.hpp"
#include "core/result.hpp"
#include "policy/policy.hpp"

namespace magcal::sim {
struct SimSample;
}

namespace magcal::daemon {

class PolicyRunner;

class DdsAdapter {
public:
    struct Options {
        std::uint32_t domainId{0};  ///< dds.domain
        std::string config;         ///< dds.config_file ("" = $CYCLONEDDS_URI)
        /// > 0: Cyclone's own threads (receive, timed events, delivery) run SCHED_FIFO at this
        /// priority (realtime.sched_fifo: one below the sample loop), if the process may.
        int cycloneFifoPriority{0};
        bool simulated{false};  ///< also the simulator side's writers of the ADCS inputs
        /// The samples come from the simulator or the emulated chip (sensor.driver is not
        /// rm3100): every magcal/raw and magcal/calibrated sample carries QUALITY_SIMULATED, so
        /// no subscriber can take them for flight data.
        bool dataSimulated{false};
        std::uint32_t sensorId{0};
        calib::ModelKind model{calib::ModelKind::SYM};
        std::vector<std::uint32_t> hkChannels;  ///< idl HkChannel of each hk term
        double gain_lsb_per_uT{0.0};            ///< the driver's gain, on magcal/raw
        std::uint16_t cycleCount{0};            ///< the driver's cycle count, on magcal/raw
    };

    /// Create the participant (logging what the FIFO request achieved) and every entity.
    /// @return the adapter, or the first failure (participant or entity, naming it)
    static Result<std::unique_ptr<DdsAdapter>> create(const Options& options, Logger& log);
    ~DdsAdapter();
    DdsAdapter(const DdsAdapter&) = delete;
    DdsAdapter& operator=(const DdsAdapter&) = delete;

    /// The participant delivers over shared memory (iceoryx).
    bool shmEnabled() const noexcept;
    /// DDS writes that failed since start-up (every topic).
    std::uint64_t writeFailures() const noexcept { return m_writeFailures; }

    // --- per sample (noexcept, no allocation)
    /// Drain adcs/orbit → `orbit`, adcs/housekeeping → `hk`, adcs/sun_vector → the runner.
    void takeInputs(OrbitBuffer& orbit, HousekeepingHolder& hk, PolicyRunner& runner) noexcept;
    void publishCalibrated(const PublishedSample& s) noexcept;
    void publishRaw(const PublishedSample& s) noexcept;
    /// The last magcal/calibrated sample as sensor_msgs/MagneticField.
    void publishRos() noexcept;

    // --- simulator side (noexcept, no allocation)
    /// adcs/orbit of a simulated sample: `state` in `frame`, stamped t_unix_s.
    void publishSimOrbit(std::uint64_t seq, double t_unix_s, OrbitFrame frame,
                         const OrbitState& state) noexcept;
    void publishSimHousekeeping(const sim::SimSample& truth) noexcept;
    /// adcs/sun_vector: `sun_B` body frame, exact (sigma 0).
    void publishSimSun(double t_unix_s, const Eigen::Vector3d& sun_B, bool valid) noexcept;

    // --- control path
    /// Commands taken per control slot, and executed per slot (the rest are refused BUSY).
    static constexpr int COMMAND_TAKE_MAX = 256;
    static constexpr std::size_t COMMAND_EXEC_MAX = 16;
    /// Take the pending magcal/command samples (at most COMMAND_TAKE_MAX per call) and append
    /// at most COMMAND_EXEC_MAX of them to `out`, chosen round-robin over the writers that sent
    /// them (a flooding writer cannot crowd out an operator's one command); the rest go to
    /// `busy`, to be refused with ACK_BUSY (not executed, not remembered: a retry of the same
    /// id is executed). The reader's queue itself is bounded (daemon/dds topics.cpp), so a
    /// flood is throttled at the writer instead of growing this process.
    void takeCommands(std::vector<policy::Command>& out, std::vector<policy::Command>& busy);
    void publishAck(const policy::CommandResult& r, std::int64_t time_unix_ns);
    void publishCompare(const policy::CompareResult& r, std::int64_t time_unix_ns);
    /// magcal/params: an activated (or rolled-back, reverted) set, with its own origin.
    void publishParams(const policy::VersionedSet& v);
    /// magcal/params at start-up: the set in use, without a parent, stamped t0.
    void publishStartupParams(const policy::VersionedSet& v, bool restored, double t0_unix_s);
    void publishStatus(const StatusReport& r);

private:
    struct Entities;
    explicit DdsAdapter(const Options& options);
    void count(bool ok) noexcept { m_writeFailures += ok ? 0U : 1U; }

    Options m_opt;
    std::unique_ptr<Entities> m_e;
    std::uint64_t m_writeFailures{0};
    std::uint64_t m_simSunSeq{0};
    struct TakenCommand {
        std::uint64_t writer{0};  ///< the DDS publication handle it came from
        policy::Command command;
        std::size_t rank{0};  ///< earlier commands of the same writer in this take
        bool chosen{false};
    };
    std::vector<TakenCommand> m_takenCommands;  ///< reused by takeCommands
};

}  // namespace magcal::daemon
