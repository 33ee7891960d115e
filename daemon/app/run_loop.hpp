// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file run_loop.hpp
/// @brief magcald's one loop, for every sample source: one thread does the sample work and the
/// control work (daemon/app/README.md "Decisions"). Each turn either runs a control slot
/// (every CONTROL_PERIOD_S, and at once when a signal arrives) or waits in the source for the
/// next sample up to the next slot, then hands the sample to the pipeline and its result to
/// the controller and the observer (the simulation report). Ends on a stop signal, --duration,
/// the end of the source or a simulator fault; then Controller::finish().

#include <cstdint>
#include <optional>

#include "app/controller.hpp"
#include "app/exit_codes.hpp"
#include "app/sample_pipeline.hpp"
#include "app/sample_source.hpp"
#include "app/signals.hpp"

namespace magcal::daemon {

/// Sees every processed sample after the pipeline (noexcept, no allocation).
class SampleObserver {
public:
    virtual ~SampleObserver() = default;
    virtual void onSample(const SampleInput& in, const PipelineStep& step) noexcept = 0;
};

class RunLoop {
public:
    /// [s] between two control slots.
    static constexpr double CONTROL_PERIOD_S = 0.02;
    /// The process exit code of a run the simulator ended.
    static constexpr int EXIT_SIMULATOR_FAULT = exit_code::SIMULATOR_FAULT;

    RunLoop(SampleSource& source, SamplePipeline& pipeline, Controller& controller,
            SignalSet& signals, SampleObserver* observer) noexcept
        : m_source(source),
          m_pipeline(pipeline),
          m_controller(controller),
          m_signals(signals),
          m_observer(observer) {}

    /// Run from `start_mono_s` until stopped (see the file comment); returns the exit code
    /// (0, or EXIT_SIMULATOR_FAULT).
    int run(double start_mono_s, std::optional<double> duration_s);

private:
    SampleSource& m_source;
    SamplePipeline& m_pipeline;
    Controller& m_controller;
    SignalSet& m_signals;
    SampleObserver* m_observer;
};

}  // namespace magcal::daemon
