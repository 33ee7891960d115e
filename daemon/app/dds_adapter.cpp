// SPDX-License-Identifier: Apache-2.0
#include "app/dds_adapter.hpp"

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <optional>
#include <thread>

#include "app/dds_convert.hpp"
#include "app/policy_runner.hpp"
#include "app/realtime.hpp"
#include "dds/participant.hpp"
#include "dds/reader.hpp"
#include "dds/ros2.hpp"
#include "dds/topics.hpp"
#include "dds/writer.hpp"
#include "sim/simulator.hpp"

namespace magcal::daemon {

namespace {

std::int64_t wallclock_ns() noexcept {
    using namespace std::chrono;
    return duration_cast<nanoseconds>(system_clock::now().time_since_epoch()).count();
}

/// The Cyclone DDS threads that receive and deliver (recv; dq.builtins, dq.user) and handle
/// timed events (tev): their Domain/Threads/Thread[@Name]/Scheduling (Cyclone 0.10
/// ddsi_cfgelems.h; class realtime is SCHED_FIFO), appended to `config` (CYCLONEDDS_URI
/// syntax; empty: $CYCLONEDDS_URI, which dds::effectiveConfig would otherwise read, is kept
/// first).
std::string withFifoCycloneThreads(std::string config, int priority) {
    if (config.empty()) {
        if (const char* env = std::getenv("CYCLONEDDS_URI"); env != nullptr) {
            config = env;
        }
    }
    std::string xml = "<CycloneDDS><Domain id=\"any\"><Threads>";
    // Only the names Cyclone validates: "recvUC"/"recvMC" are refused as unknown threads.
    for (const char* name : {"recv", "tev", "dq.builtins", "dq.user"}) {
        xml += std::string("<Thread Name=\"") + name +
               "\"><Scheduling><Class>realtime</Class><Priority>" + std::to_string(priority) +
               "</Priority></Scheduling></Thread>";
    }
    xml += "</Threads></Domain></CycloneDDS>";
    return config.empty() ? xml : config + "," + xml;
}

template <typename E>
Result<void> make(std::optional<E>& into, Result<E> made) {
    if (!made) {
        return tl::unexpected<Error>(made.error());
    }
    into.emplace(std::move(*made));
    return {};
}

}  // namespace

/// Declared in creation order: members are destroyed in reverse, the participant last.
struct DdsAdapter::Entities {
    std::optional<dds::Participant> participant;
    std::optional<dds::Writer<magcal_MagRaw>> raw;
    std::optional<dds::Writer<magcal_MagCalibrated>> calibrated;
    std::optional<dds::Writer<magcal_CalibrationParams>> params;
    std::optional<dds::Writer<magcal_Status>> status;
    std::optional<dds::Writer<sensor_msgs_msg_dds__MagneticField_>> ros;
    std::optional<dds::Reader<magcal_OrbitState>> orbit;
    std::optional<dds::Reader<magcal_Housekeeping>> hk;
    std::optional<dds::Writer<magcal_OrbitState>> simOrbit;
    std::optional<dds::Writer<magcal_Housekeeping>> simHk;
    std::optional<dds::Reader<magcal_Command>> commands;
    std::optional<dds::Writer<magcal_CommandAck>> acks;
    std::optional<dds::Writer<magcal_CompareResult>> compare;
    std::optional<dds::Reader<magcal_SunVector>> sun;
    std::optional<dds::Writer<magcal_SunVector>> simSun;
    magcal_MagCalibrated cal{};  ///< the last calibrated sample (ROS 2 copy)
    sensor_msgs_msg_dds__MagneticField_ rosSample{};
};

DdsAdapter::DdsAdapter(const Options& options)
    : m_opt(options), m_e(std::make_unique<Entities>()) {}

DdsAdapter::~DdsAdapter() = default;

Result<std::unique_ptr<DdsAdapter>> DdsAdapter::create(const Options& options, Logger& log) {
    std::unique_ptr<DdsAdapter> self(new DdsAdapter(options));
    dds::ParticipantOptions po;
    po.domainId = options.domainId;
    po.config = options.config;
    int cycloneFifo = 0;
    if (options.cycloneFifoPriority > 0) {
        // Through Cyclone's configuration: its threads exist before the realtime step makes the
        // main thread FIFO, and do not inherit it.
        if (auto ok = fifoPermitted(options.cycloneFifoPriority); !ok) {
            log.warning("realtime.sched_fifo: Cyclone DDS threads stay as they are: " +
                        ok.error().message);
        } else {
            po.config = withFifoCycloneThreads(po.config, options.cycloneFifoPriority);
            cycloneFifo = options.cycloneFifoPriority;
        }
    }
    po.onWarning = [&log](std::string_view w) { log.warning(std::string(w)); };
    auto p = dds::Participant::create(po);
    if (!p) {
        return tl::unexpected<Error>(p.error());
    }
    if (cycloneFifo > 0) {
        // With multiple receive threads Cyclone names them recvMC/recvUC, names its
        // configuration refuses: they get SCHED_FIFO by thread id. Each thread names itself
        // once it runs, so right after create() one may still carry the process's name: look
        // again for up to RECV_NAME_WAIT (start-up only; a single-receive-thread configuration
        // has neither and waits it out).
        constexpr auto RECV_NAME_WAIT = std::chrono::milliseconds(500);
        constexpr auto RECV_NAME_POLL = std::chrono::milliseconds(10);
        std::string err;
        int n = 0;
        for (auto waited = std::chrono::milliseconds(0);; waited += RECV_NAME_POLL) {
            err.clear();
            n = fifoThreadsNamed({"recvMC", "recvUC"}, cycloneFifo, err);
            if (n >= 2 || !err.empty() || waited >= RECV_NAME_WAIT) {
                break;
            }
            std::this_thread::sleep_for(RECV_NAME_POLL);
        }
        log.info(
            "realtime.sched_fifo: Cyclone DDS threads recv, tev, dq.builtins, dq.user "
            "(configuration) and " +
            std::to_string(n) + " of recvMC/recvUC (by thread id) at SCHED_FIFO " +
            std::to_string(cycloneFifo) + (err.empty() ? "" : "; " + err));
    }
    Entities& e = *self->m_e;
    e.participant.emplace(std::move(*p));
    const dds::Participant& dp = *e.participant;
    Result<void> r = make(e.raw, dds::Writer<magcal_MagRaw>::create(dp));
    r = r ? make(e.calibrated, dds::Writer<magcal_MagCalibrated>::create(dp)) : r;
    r = r ? make(e.params, dds::Writer<magcal_CalibrationParams>::create(dp)) : r;
    r = r ? make(e.status, dds::Writer<magcal_Status>::create(dp)) : r;
    r = r ? make(e.ros, dds::Writer<sensor_msgs_msg_dds__MagneticField_>::create(dp)) : r;
    r = r ? make(e.orbit, dds::Reader<magcal_OrbitState>::create(dp)) : r;
    r = r ? make(e.hk, dds::Reader<magcal_Housekeeping>::create(dp)) : r;
    // The simulator side has its own writers of the ADCS inputs, so the daemon consumes them
    // through the real DDS input path. On hardware they come only from other processes.
    if (options.simulated) {
        r = r ? make(e.simOrbit, dds::Writer<magcal_OrbitState>::create(dp)) : r;
        r = r ? make(e.simHk, dds::Writer<magcal_Housekeeping>::create(dp)) : r;
    }
    r = r ? make(e.commands, dds::Reader<magcal_Command>::create(dp)) : r;
    r = r ? make(e.acks, dds::Writer<magcal_CommandAck>::create(dp)) : r;
    r = r ? make(e.compare, dds::Writer<magcal_CompareResult>::create(dp)) : r;
    r = r ? make(e.sun, dds::Reader<magcal_SunVector>::create(dp)) : r;
    if (options.simulated) {
        r = r ? make(e.simSun, dds::Writer<magcal_SunVector>::create(dp)) : r;
    }
    if (!r) {
        return tl::unexpected<Error>(r.error());
    }
    return self;
}

bool DdsAdapter::shmEnabled() const noexcept {
    return m_e->participant->shmEnabled();
}

void DdsAdapter::takeInputs(OrbitBuffer& orbit, HousekeepingHolder& hk,
                            PolicyRunner& runner) noexcept {
    // The counts are not needed: the buffers keep their own (OrbitCounters, LatestValue).
    m_e->orbit->take(
        [&](const magcal_OrbitState& o, const dds_sample_info_t&) {
            OrbitState s;
            if (fromIdl(o, s)) {
                (void)orbit.push(s);  // counted in OrbitBuffer::counters()
            }
        },
        64);
    m_e->hk->take(
        [&](const magcal_Housekeeping& h, const dds_sample_info_t&) {
            (void)hk.update(fromIdl(h));  // counted by the holder
        },
        64);
    m_e->sun->take([&](const magcal_SunVector& v,
                       const dds_sample_info_t&) { runner.onSunVector(fromIdl(v)); },
                   4);
}

void DdsAdapter::publishCalibrated(const PublishedSample& s) noexcept {
    toIdl(s, m_opt.sensorId, m_e->cal);
    if (m_opt.dataSimulated) {
        m_e->cal.quality_flags |= magcal_QUALITY_SIMULATED;
    }
    count(m_e->calibrated->write(m_e->cal).ok());
}

void DdsAdapter::publishRaw(const PublishedSample& s) noexcept {
    count(m_e->raw
              ->publish([&](magcal_MagRaw& m) {
                  m.sensor_id = m_opt.sensorId;
                  m.seq = s.seq;
                  m.sample_time_unix_ns = toNs(s.t_unix_s);
                  m.publish_time_unix_ns = wallclock_ns();
                  for (int i = 0; i < 3; ++i) {
                      m.field_S_nT[i] = s.raw_S_nT[static_cast<std::size_t>(i)];
                  }
                  m.gain_lsb_per_uT = m_opt.gain_lsb_per_uT;
                  m.cycle_count = m_opt.cycleCount;
                  m.flags = (s.saturated ? magcal_QUALITY_SATURATED : 0U) |
                            (m_opt.dataSimulated ? magcal_QUALITY_SIMULATED : 0U);
              })
              .ok());
}

void DdsAdapter::publishRos() noexcept {
    dds::toRosMagneticField(m_e->cal, "magnetometer", m_e->rosSample);
    count(m_e->ros->write(m_e->rosSample).ok());
}

void DdsAdapter::publishSimOrbit(std::uint64_t seq, double t_unix_s, OrbitFrame frame,
                                 const OrbitState& state) noexcept {
    count(m_e->simOrbit
              ->publish([&](magcal_OrbitState& o) {
                  o.seq = seq;
                  o.epoch_unix_ns = toNs(t_unix_s);
                  o.frame = toIdl(frame);
                  for (int i = 0; i < 3; ++i) {
                      o.pos_m[i] = state.pos_m[static_cast<std::size_t>(i)];
                      o.vel_m_s[i] = state.vel_m_s[static_cast<std::size_t>(i)];
                  }
                  o.pos_sigma_m = std::nan("");
                  o.source = magcal_ORBIT_SOURCE_SIMULATOR;
                  o.valid = true;
              })
              .ok());
}

void DdsAdapter::publishSimHousekeeping(const sim::SimSample& truth) noexcept {
    count(m_e->simHk
              ->publish([&](magcal_Housekeeping& h) {
                  h.seq = truth.index;
                  h.time_unix_ns = toNs(truth.t_unix_s);
                  h.payload_current_A = truth.payloadCurrent_A;
                  h.payload_on = truth.payloadCurrent_A != 0.0;
                  h.array_current_A = truth.arrayCurrent_A;
                  h.sensor_temperature_C = truth.temp_C;
                  h.board_temperature_C = truth.temp_C;
                  h.eclipse = truth.eclipse;
                  h.valid_mask = 0x3F;
              })
              .ok());
}

void DdsAdapter::publishSimSun(double t_unix_s, const Eigen::Vector3d& sun_B, bool valid) noexcept {
    count(m_e->simSun
              ->publish([&](magcal_SunVector& v) {
                  v.seq = ++m_simSunSeq;
                  v.time_unix_ns = toNs(t_unix_s);
                  v.sun_B[0] = sun_B.x();
                  v.sun_B[1] = sun_B.y();
                  v.sun_B[2] = sun_B.z();
                  v.sigma_rad = 0.0;  // the simulator's Sun is exact
                  v.valid = valid;
              })
              .ok());
}

void DdsAdapter::takeCommands(std::vector<policy::Command>& out,
                              std::vector<policy::Command>& busy) {
    // Converted inside the loan: handling a command may publish (acks, params), which must
    // not happen while the reader's loan is held, so the caller handles them after this returns.
    m_takenCommands.clear();
    int taken = 0;
    while (taken < COMMAND_TAKE_MAX) {
        const int n = m_e->commands->take(
            [&](const magcal_Command& c, const dds_sample_info_t& info) {
                m_takenCommands.push_back({info.publication_handle, fromIdl(c)});
            },
            64);
        if (n <= 0) {
            break;
        }
        taken += n;
    }
    // Round-robin over the writers, in arrival order within each writer: pass k takes every
    // writer's k-th command.
    for (std::size_t i = 0; i < m_takenCommands.size(); ++i) {
        for (std::size_t j = 0; j < i; ++j) {  // how many earlier commands of this writer
            m_takenCommands[i].rank +=
                m_takenCommands[j].writer == m_takenCommands[i].writer ? 1U : 0U;
        }
    }
    std::size_t executed = 0;
    for (std::size_t pass = 0; executed < COMMAND_EXEC_MAX; ++pass) {
        bool any = false;
        for (auto& t : m_takenCommands) {
            if (t.rank == pass && executed < COMMAND_EXEC_MAX) {
                any = true;
                t.chosen = true;
                ++executed;
            }
        }
        if (!any) {
            break;
        }
    }
    for (auto& t : m_takenCommands) {
        (t.chosen ? out : busy).push_back(std::move(t.command));
    }
}

void DdsAdapter::publishAck(const policy::CommandResult& r, std::int64_t time_unix_ns) {
    magcal_CommandAck ack;
    toIdl(r, m_opt.sensorId, time_unix_ns, ack);
    count(m_e->acks->write(ack).ok());
}

void DdsAdapter::publishCompare(const policy::CompareResult& r, std::int64_t time_unix_ns) {
    magcal_CompareResult cr;
    toIdl(r, m_opt.sensorId, toIdl(m_opt.model), time_unix_ns, cr);
    count(m_e->compare->write(cr).ok());
}

void DdsAdapter::publishParams(const policy::VersionedSet& v) {
    magcal_CalibrationParams m;
    toIdl(v, m_opt.sensorId, toIdl(m_opt.model), static_cast<magcal_ParamOrigin>(v.origin), m,
          m_opt.hkChannels);
    count(m_e->params->write(m).ok());
}

void DdsAdapter::publishStartupParams(const policy::VersionedSet& v, bool restored,
                                      double t0_unix_s) {
    magcal_CalibrationParams m;
    toIdl(v, m_opt.sensorId, toIdl(m_opt.model),
          restored ? magcal_ORIGIN_RESTORED : magcal_ORIGIN_FACTORY, m, m_opt.hkChannels);
    m.parent_version = 0;
    m.created_time_unix_ns = m.activated_time_unix_ns = toNs(t0_unix_s);
    if (!restored) {
        m.estimator = magcal_ESTIMATOR_NONE;  // a restored set keeps its persisted quality
    }
    count(m_e->params->write(m).ok());
}

void DdsAdapter::publishStatus(const StatusReport& r) {
    count(
        m_e->status->publish([&](magcal_Status& s) { toIdl(r, m_opt.sensorId, wallclock_ns(), s); })
            .ok());
}

}  // namespace magcal::daemon
