// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file sample_pipeline.hpp
/// @brief The daemon-side work of one sample, shared by every sensor path (emulator +
/// simulator, and the DRDY-driven hardware loop): take the ADCS inputs from their DDS readers
/// (`adcs/orbit` → OrbitBuffer, `adcs/housekeeping` → HousekeepingHolder, `adcs/sun_vector` →
/// policy) → `SampleLoop::process` → policy → publish `magcal/calibrated` (first: it is what the
/// latency target is about), then `magcal/raw`, `rt/magcal/magnetic_field` at its rate → the
/// estimator updates (SGD, shadow RLS: after the outputs) → `WATCHDOG=1` after a sample →
/// residual statistics. One copy, so both paths publish the same
/// thing. Real-time: noexcept, no allocation (the DDS writes use preallocated samples).

#include <cmath>
#include <cstdint>

#include "app/config.hpp"
#include "app/health.hpp"
#include "app/orbit_buffer.hpp"
#include "app/policy_runner.hpp"
#include "app/sample_loop.hpp"
#include "dds/reader.hpp"
#include "dds/topics.hpp"
#include "dds/writer.hpp"

namespace magcal::daemon {

class CommandService;

/// Residual statistics of |B_C| − |B_ref| (Table 2 columns; the status residual).
struct ResidualTally {
    double n{0}, sumAbs{0}, sumSq{0}, maxAbs{0};
    void add(double r) noexcept {
        n += 1;
        sumAbs += std::abs(r);
        sumSq += r * r;
        maxAbs = std::max(maxAbs, std::abs(r));
    }
    double mean() const noexcept { return n > 0 ? sumAbs / n : 0.0; }
    double rms() const noexcept { return n > 0 ? std::sqrt(sumSq / n) : 0.0; }
};

/// What the pipeline needs; every reference must outlive it (the composition root owns them).
struct PipelineParts {
    const Config& cfg;  ///< read per sample: dds.publish_raw, dds.ros2_rate_hz (reloadable)
    dds::Reader<magcal_OrbitState>& orbitReader;
    dds::Reader<magcal_Housekeeping>& hkReader;
    OrbitBuffer& orbit;
    HousekeepingHolder& hk;
    SampleLoop& loop;
    PolicyRunner& policy;
    CommandService& commands;
    dds::Writer<magcal_MagRaw>& rawWriter;
    dds::Writer<magcal_MagCalibrated>& calWriter;
    dds::Writer<sensor_msgs_msg_dds__MagneticField_>& rosWriter;
    Notifier& notifier;
    WatchdogPolicy& watchdog;
    std::uint32_t sensorId{0};
    double gain_lsb_per_uT{0.0};  ///< the driver's gain, on magcal/raw
    std::uint16_t cycleCount{0};  ///< the driver's cycle count, on magcal/raw
};

/// magcal/calibrated quality_flags of one sample: the policy's (QUALITY_COMPARE_B) and the
/// loop's flags (SampleOutput::flags: REJECTED, NO_REFERENCE, HK_STALE = +hk terms applied on
/// held housekeeping) and the driver's saturation. Allocation-free.
std::uint32_t calibratedQualityFlags(std::uint32_t policyQuality, std::uint8_t outFlags,
                                     bool saturated) noexcept;

/// One sample's result, for the caller's own bookkeeping (summary, progress line).
struct PipelineStep {
    SampleOutput out{};
    double residual_nT{0.0};  ///< |B_C| − |B_ref| with the set in use
    std::uint64_t seq{0};     ///< the published sequence number
};

class SamplePipeline {
public:
    explicit SamplePipeline(const PipelineParts& parts) noexcept;

    /// Drain the orbit and housekeeping readers into their buffers (also done by process()).
    void consumeInputs() noexcept;

    /// Take the ADCS inputs (orbit, housekeeping, sun vector) now, so that the next process()
    /// does not: the simulation path calls it after its simulator side has published a sample's
    /// inputs and before the pacing wait, which takes ~7 µs of DDS takes off the DRDY →
    /// published path. Same result as taking them in process() when nothing else publishes
    /// inputs in between (in simulation nothing does).
    void prefetchInputs() noexcept;

    /// The whole daemon side of one sample (see the file comment). `in.learn` and
    /// `in.payloadCurrent_A` are set here. `mono_s` [s, CLOCK_MONOTONIC] is "now" for the ROS 2
    /// rate and the watchdog. noexcept, no allocation.
    const PipelineStep& process(SampleInput& in, double mono_s) noexcept;

    /// Residuals of accepted samples since the last takeRecent() (status, progress line).
    const ResidualTally& recent() const noexcept { return m_recent; }
    const ResidualTally& recentLearned() const noexcept { return m_recentLearned; }
    void resetRecent() noexcept {
        m_recent = {};
        m_recentLearned = {};
    }
    OrbitStatus lastOrbitStatus() const noexcept { return m_lastOrbit; }
    std::uint64_t seq() const noexcept { return m_step.seq; }
    /// The set the policy compares with when `rls` is the first estimator.
    bool rlsFeedsPolicy() const noexcept { return m_rlsFeedsPolicy; }

private:
    PipelineParts m_p;
    bool m_rlsFeedsPolicy{false};
    calib::CalibrationParams m_rlsForPolicy;
    PipelineStep m_step{};
    ResidualTally m_recent;
    ResidualTally m_recentLearned;
    OrbitStatus m_lastOrbit{OrbitStatus::MISSING};
    double m_nextRos_s{0.0};
    bool m_inputsTaken{false};  ///< prefetchInputs() ran since the last process()
    magcal_MagCalibrated m_cal{};
    sensor_msgs_msg_dds__MagneticField_ m_ros{};
};

}  // namespace magcal::daemon
