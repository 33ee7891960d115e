// SPDX-License-Identifier: Apache-2.0
#include "app/paced_sim_source.hpp"

#include <poll.h>
#include <time.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "app/clock_map.hpp"

namespace magcal::daemon {

namespace {

/// A dead sensor is retried at ~100 Hz instead of in a busy loop after this many failed reads
/// in a row; no WATCHDOG=1 is sent until samples flow again.
constexpr std::uint64_t FAULTS_BEFORE_BACKOFF = 10;
constexpr double FAULT_BACKOFF_S = 0.01;
/// With 1 ns timer slack even short waits end on time; below this the sample is simply due.
constexpr double MIN_WAIT_S = 2e-6;

/// Sleep up to `timeout_s` or until `fd` is readable (true). The signal mask is left alone:
/// the signals stay blocked and are read from the signalfd by the controller.
bool waitReadable(int fd, double timeout_s) noexcept {
    if (!(timeout_s > 0.0)) {
        return false;
    }
    pollfd p{fd, POLLIN, 0};
    const auto whole = static_cast<long>(timeout_s);
    timespec ts{whole, static_cast<long>((timeout_s - static_cast<double>(whole)) * 1e9)};
    const int n = ::ppoll(&p, fd >= 0 ? 1 : 0, &ts, nullptr);
    return n > 0 && (p.revents & POLLIN) != 0;
}

}  // namespace

PacedSimSource::PacedSimSource(std::unique_ptr<SimSource> sim, const PacingOptions& options,
                               geo::FrameTransformer frames, const geo::FrameConfig& frameConfig,
                               DdsAdapter& dds, Logger& log) noexcept
    : m_sim(std::move(sim)),
      m_opt(options),
      m_frames(frames),
      m_frameConfig(frameConfig),
      m_sun(frames),
      m_dds(dds),
      m_log(log),
      m_lead(options.spin_ns, options.spinAdaptive),
      m_t0_unix_s(m_sim->scenario().epoch_unix_s) {}

void PacedSimSource::begin(double start_mono_s) noexcept {
    m_paceStart_s = m_opt.epochNow ? monotonic_s() - (wallclock_s() - m_t0_unix_s) : start_mono_s;
}

void PacedSimSource::publishInputs() noexcept {
    const sim::SimSample& t = m_truth;
    if (m_opt.orbitDropoutAfter_s <= 0 || t.t_unix_s - m_t0_unix_s < m_opt.orbitDropoutAfter_s) {
        OrbitState os;  // published even if the conversion fails: a bad ADCS input, on purpose
        (void)simOrbitInFrame(m_frames, m_frameConfig, m_opt.orbitFrame, t.t_unix_s,
                              t.orbit.pos_gcrs_m, t.orbit.vel_gcrs_m_s, os);
        m_dds.publishSimOrbit(t.index, t.t_unix_s, m_opt.orbitFrame, os);
    }
    m_dds.publishSimHousekeeping(t);
    // sun_B = dcmBodySensor · dcm_S_gcrs · (unit Sun direction from the spacecraft), valid
    // outside the eclipse.
    const Eigen::Vector3d sun_gcrs = m_sun.sunGcrs(t.t_unix_s, t.orbit.pos_gcrs_m);
    const Eigen::Vector3d sun_B = m_opt.dcmBodySensor * (t.dcm_S_gcrs * sun_gcrs);
    m_dds.publishSimSun(t.t_unix_s, sun_B, !t.eclipse);
}

SourceStatus PacedSimSource::next(SampleInput& in, double deadline_mono_s, int wakeFd) noexcept {
    if (!m_pending) {
        if (m_faultStreak > FAULTS_BEFORE_BACKOFF &&
            waitReadable(wakeFd, std::min(FAULT_BACKOFF_S, deadline_mono_s - monotonic_s()))) {
            return SourceStatus::WAKE;
        }
        switch (m_sim->next(m_in, m_truth)) {
            case SimSource::Next::END:
                return SourceStatus::END;
            case SimSource::Next::SENSOR_FAULT:
                ++m_faultStreak;
                return SourceStatus::SENSOR_FAULT;  // SimSource retries the same sample
            case SimSource::Next::SIM_FAULT:
                m_log.error("simulator fault at sample " + std::to_string(m_truth.index));
                return SourceStatus::SIM_FAULT;
            case SimSource::Next::SAMPLE:
                break;
        }
        m_faultStreak = 0;
        m_pending = true;
        publishInputs();  // once per sample, off the DRDY → published path
    }
    const double due = m_paceStart_s + (m_in.t_unix_s - m_t0_unix_s) / m_opt.speed;
    const double now = monotonic_s();
    if (due - now > MIN_WAIT_S) {
        const double lead_s = static_cast<double>(m_lead.lead_ns()) * 1e-9;
        const double sleepEnd = due - lead_s;
        if (now < sleepEnd) {
            const double until = std::min(sleepEnd, deadline_mono_s);
            if (waitReadable(wakeFd, until - now)) {
                return SourceStatus::WAKE;
            }
            if (until == sleepEnd) {  // a timed wake-up ran to its end: measure its lateness
                m_lead.onTimedWake(
                    static_cast<std::int64_t>(std::llround((monotonic_s() - sleepEnd) * 1e9)));
            }
        }
        if (due - monotonic_s() > lead_s) {
            return SourceStatus::IDLE;  // woken early, or the deadline: still pending
        }
        while (monotonic_s() < due) {
        }
    }
    m_pending = false;
    in = m_in;
    return SourceStatus::SAMPLE;
}

}  // namespace magcal::daemon
