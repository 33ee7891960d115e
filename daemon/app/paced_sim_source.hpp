// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file paced_sim_source.hpp
/// @brief The `emulator` driver as a SampleSource: SimSource's samples (simulator → RM3100
/// emulator → the real driver) paced to `sim.speed`, with the simulator side that an ADCS
/// would be in flight: as soon as a sample is computed, its adcs/orbit (in `sim.orbit_frame`),
/// adcs/housekeeping and adcs/sun_vector go out through the DDS adapter, before the pacing
/// wait, so the daemon side takes them through the real input path.
///
/// Pacing: sample t is due at paceStart + (t − t0)/speed. With `sim.epoch = "now"` the origin
/// is the wall clock, so at speed 1 a sample's time is the wall-clock instant of its emulated
/// DRDY edge (what the latency benchmark compares a subscriber's clock with). The wait sleeps
/// until the wake lead before the due time (`realtime.spin_us`, `realtime.spin_adaptive`,
/// wake_lead.hpp), then spins. A sample not yet due at the deadline stays pending (IDLE) and
/// is returned by a later call, without publishing its inputs again.

#include <memory>

#include "app/dds_adapter.hpp"
#include "app/log.hpp"
#include "app/sample_source.hpp"
#include "app/sim_source.hpp"
#include "app/wake_lead.hpp"
#include "geo/sun.hpp"
#include "geo/transformer.hpp"

namespace magcal::daemon {

struct PacingOptions {
    double speed{1.0};                        ///< sim.speed
    bool epochNow{false};                     ///< sim.epoch = "now": pace against the wall clock
    OrbitFrame orbitFrame{OrbitFrame::GCRS};  ///< sim.orbit_frame
    double orbitDropoutAfter_s{0.0};          ///< sim.orbit_dropout_after_s (0 = never)
    std::int64_t spin_ns{0};                  ///< realtime.spin_us
    bool spinAdaptive{false};                 ///< realtime.spin_adaptive
    Eigen::Matrix3d dcmBodySensor{Eigen::Matrix3d::Identity()};  ///< sensor.dcm_body_sensor
};

class PacedSimSource final : public SampleSource {
public:
    /// @param[in] frames, frameConfig the simulator side's own frame transformer (sim.orbit_frame)
    PacedSimSource(std::unique_ptr<SimSource> sim, const PacingOptions& options,
                   geo::FrameTransformer frames, const geo::FrameConfig& frameConfig,
                   DdsAdapter& dds, Logger& log) noexcept;

    void begin(double start_mono_s) noexcept override;
    SourceStatus next(SampleInput& in, double deadline_mono_s, int wakeFd) noexcept override;
    const rm3100::Rm3100& device() const noexcept override { return m_sim->device(); }
    rm3100::DeviceError lastError() const noexcept override { return m_sim->lastError(); }

    SimSource& sim() noexcept { return *m_sim; }
    const SimSource& sim() const noexcept { return *m_sim; }
    /// The truth of the sample last returned as SAMPLE.
    const sim::SimSample& truth() const noexcept { return m_truth; }
    const WakeLead& wakeLead() const noexcept { return m_lead; }
    /// [s] UTC time of the sample last read from the simulator (returned or still pending).
    double lastRead_unix_s() const noexcept { return m_in.t_unix_s; }

private:
    void publishInputs() noexcept;

    std::unique_ptr<SimSource> m_sim;
    PacingOptions m_opt;
    geo::FrameTransformer m_frames;
    geo::FrameConfig m_frameConfig;
    geo::SunEphemeris m_sun;
    DdsAdapter& m_dds;
    Logger& m_log;
    WakeLead m_lead;
    double m_t0_unix_s{0.0};
    double m_paceStart_s{0.0};
    SampleInput m_in{};        ///< the pending sample
    sim::SimSample m_truth{};  ///< its truth
    bool m_pending{false};
    std::uint64_t m_faultStreak{0};
};

}  // namespace magcal::daemon
