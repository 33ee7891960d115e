// SPDX-License-Identifier: Apache-2.0
#include "app/sample_pipeline.hpp"

#include <algorithm>
#include <chrono>

#include "app/command_service.hpp"
#include "dds/ros2.hpp"

namespace magcal::daemon {

namespace {

std::int64_t toNs(double t_s) noexcept {
    return static_cast<std::int64_t>(std::llround(t_s * 1e9));
}

std::int64_t wallclock_ns() noexcept {
    using namespace std::chrono;
    return duration_cast<nanoseconds>(system_clock::now().time_since_epoch()).count();
}

double norm3(const std::array<double, 3>& v) noexcept {
    return std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
}

}  // namespace

std::uint32_t calibratedQualityFlags(std::uint32_t policyQuality, std::uint8_t outFlags,
                                     bool saturated) noexcept {
    return policyQuality | (outFlags & out_flag::REJECTED ? magcal_QUALITY_REJECTED : 0) |
           (outFlags & out_flag::POSITION_INVALID ? magcal_QUALITY_NO_REFERENCE : 0) |
           (outFlags & out_flag::HK_STALE ? magcal_QUALITY_HK_STALE : 0) |
           (saturated ? magcal_QUALITY_SATURATED : 0);
}

SamplePipeline::SamplePipeline(const PipelineParts& parts) noexcept
    : m_p(parts),
      m_rlsFeedsPolicy(!parts.cfg.calibration.estimators.empty() &&
                       parts.cfg.calibration.estimators.front() == "rls"),
      m_rlsForPolicy(parts.loop.active()) {}

void SamplePipeline::consumeInputs() noexcept {
    (void)m_p.orbitReader.take(
        [&](const magcal_OrbitState& o, const dds_sample_info_t&) {
            if (!o.valid) {
                return;
            }
            OrbitState s;
            s.t_unix_s = static_cast<double>(o.epoch_unix_ns) * 1e-9;
            s.frame = o.frame == magcal_FRAME_ITRS   ? OrbitFrame::ITRS
                      : o.frame == magcal_FRAME_TEME ? OrbitFrame::TEME
                                                     : OrbitFrame::GCRS;
            for (int i = 0; i < 3; ++i) {
                s.pos_m[static_cast<std::size_t>(i)] = o.pos_m[i];
                s.vel_m_s[static_cast<std::size_t>(i)] = o.vel_m_s[i];
            }
            (void)m_p.orbit.push(s);
        },
        64);
    (void)m_p.hkReader.take(
        [&](const magcal_Housekeeping& h, const dds_sample_info_t&) {
            HousekeepingSample hs;
            hs.t_unix_s = static_cast<double>(h.time_unix_ns) * 1e-9;
            hs.payloadCurrent_A = h.payload_current_A;
            hs.arrayCurrent_A = h.array_current_A;
            hs.sensorTemperature_C = h.sensor_temperature_C;
            hs.boardTemperature_C = h.board_temperature_C;
            for (std::size_t i = 0; i < 3; ++i) {
                hs.mtqDipole_B_Am2[i] = h.mtq_dipole_B_Am2[i];
            }
            for (std::size_t i = 0; i < hs.aux.size(); ++i) {
                hs.aux[i] = h.aux[i];
            }
            hs.payloadOn = h.payload_on;
            hs.eclipse = h.eclipse;
            hs.validMask = h.valid_mask;
            (void)m_p.hk.update(hs);
        },
        64);
}

void SamplePipeline::prefetchInputs() noexcept {
    consumeInputs();
    m_p.commands.takeSun(m_p.policy);
    m_inputsTaken = true;
}

const PipelineStep& SamplePipeline::process(SampleInput& in, double mono_s) noexcept {
    if (!m_inputsTaken) {
        prefetchInputs();
    }
    m_inputsTaken = false;
    HousekeepingSample hs;
    in.payloadCurrent_A =
        m_p.hk.get(in.t_unix_s, hs) == LatestStatus::FRESH ? hs.payloadCurrent_A : 0.0;
    {  // +hk regressors (fixed-size; not fresh → calibrated, not learned)
        const HkRegressors reg = m_p.hk.regressors(in.t_unix_s, m_p.loop.config().hkChannels);
        std::copy(reg.value.begin(), reg.value.begin() + reg.count, in.hk.begin());
        in.hkCount = reg.count;
        in.hkFresh = reg.fresh;
    }
    in.learn = m_p.policy.learnNext();
    SampleOutput& out = m_step.out;
    // Screen and calibrate only; the estimator updates (SGD step, shadow RLS) wait until the
    // sample is published (SampleLoop::learn below). The policy does not see the difference: it
    // reads the learned set only on a held-out sample, on which nothing is learned.
    out = m_p.loop.evaluate(in);
    if (m_rlsFeedsPolicy && !in.learn) {
        (void)m_p.loop.shadowRls().estimate(m_rlsForPolicy);  // unchanged while too few
    }
    const PolicyRunner::Step pstep =
        m_p.policy.onSample(in, out, m_rlsFeedsPolicy ? m_rlsForPolicy : m_p.loop.learned());
    m_lastOrbit = out.orbit;
    const std::uint64_t seq = ++m_step.seq;
    const double residual = norm3(out.calibrated_S_nT) - out.refMagnitude_nT;
    m_step.residual_nT = residual;
    const std::int64_t tNs = toNs(in.t_unix_s);

    // magcal/calibrated first: the DRDY → calibrated latency is the target; raw follows.
    magcal_MagCalibrated& cal = m_cal;
    cal.sensor_id = m_p.sensorId;
    cal.seq = seq;
    cal.sample_time_unix_ns = tNs;
    for (int i = 0; i < 3; ++i) {
        cal.field_S_nT[i] = out.calibrated_S_nT[static_cast<std::size_t>(i)];
    }
    cal.ref_magnitude_nT = out.refMagnitude_nT;
    cal.ref_sigma_nT = out.refSigma_nT;
    cal.residual_nT = out.refMagnitude_nT > 0 ? residual : std::nan("");
    cal.param_version = pstep.paramVersion;
    cal.quality_flags = calibratedQualityFlags(pstep.qualityFlags, out.flags, in.saturated);
    cal.reject_reason = static_cast<magcal_RejectReason>(out.reason);
    (void)m_p.calWriter.write(cal);
    if (m_p.cfg.dds.publishRaw) {
        (void)m_p.rawWriter.publish([&](magcal_MagRaw& m) {
            m.sensor_id = m_p.sensorId;
            m.seq = seq;
            m.sample_time_unix_ns = tNs;
            m.publish_time_unix_ns = wallclock_ns();
            for (int i = 0; i < 3; ++i) {
                m.field_S_nT[i] = in.field_S_nT[static_cast<std::size_t>(i)];
            }
            m.gain_lsb_per_uT = m_p.gain_lsb_per_uT;
            m.cycle_count = m_p.cycleCount;
            m.flags = in.saturated ? magcal_QUALITY_SATURATED : 0;
        });
    }
    if (m_p.cfg.dds.ros2Rate_hz > 0 && mono_s >= m_nextRos_s) {
        m_nextRos_s = mono_s + 1.0 / m_p.cfg.dds.ros2Rate_hz;
        dds::toRosMagneticField(cal, "magnetometer", m_ros);
        (void)m_p.rosWriter.write(m_ros);
    }
    // Bookkeeping after the outputs: the estimator updates of this sample, then the watchdog
    // and the residual tallies (learned_S_nT was computed with the set before the update, as
    // SampleLoop::process has it).
    m_p.loop.learn(out);
    if (m_p.watchdog.onSample(mono_s)) {
        (void)m_p.notifier.watchdog();
    }
    if (out.reason == calib::RejectReason::ACCEPTED) {
        m_recent.add(residual);
        m_recentLearned.add(norm3(out.learned_S_nT) - out.refMagnitude_nT);
    }
    return m_step;
}

}  // namespace magcal::daemon
