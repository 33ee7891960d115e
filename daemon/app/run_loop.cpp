// SPDX-License-Identifier: Apache-2.0
#include "app/run_loop.hpp"

#include <algorithm>

#include "app/clock_map.hpp"

namespace magcal::daemon {

int RunLoop::run(double start_mono_s, std::optional<double> duration_s) {
    m_source.begin(start_mono_s);
    const double end_s = duration_s ? start_mono_s + *duration_s : 0.0;
    // The first control slot (and status) comes after one period of samples, so the first
    // magcal/status already reports a rate.
    double nextControl_s = start_mono_s + CONTROL_PERIOD_S;
    SampleInput in;
    int exitCode = 0;
    bool ended = false;
    while (!ended && !m_signals.stopRequested()) {
        const double now = monotonic_s();
        if (duration_s && now >= end_s) {
            break;
        }
        if (now >= nextControl_s) {
            nextControl_s = now + CONTROL_PERIOD_S;
            m_controller.service(now);
            continue;
        }
        const double deadline = duration_s ? std::min(nextControl_s, end_s) : nextControl_s;
        const SourceStatus st = m_source.next(in, deadline, m_signals.fd());
        switch (st) {
            case SourceStatus::SAMPLE: {
                const PipelineStep& step = m_pipeline.process(in, monotonic_s());
                m_controller.onSample(step);
                if (m_observer != nullptr) {
                    m_observer->onSample(in, step);
                }
                break;
            }
            case SourceStatus::SENSOR_FAULT:
                m_controller.onSensorFault(m_source.lastError());
                break;
            case SourceStatus::WAKE:
                nextControl_s = 0.0;  // a signal: handle it now
                break;
            case SourceStatus::IDLE:
                break;
            case SourceStatus::END:
            case SourceStatus::SIM_FAULT:
                // One last control slot (commands, events, status) for what the last samples did.
                exitCode = st == SourceStatus::SIM_FAULT ? EXIT_SIMULATOR_FAULT : 0;
                m_controller.service(monotonic_s());
                ended = true;
                break;
        }
    }
    m_controller.finish();
    return exitCode;
}

}  // namespace magcal::daemon
