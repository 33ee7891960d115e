// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file run_report.hpp
/// @brief What magcald prints on stdout at the end of a run (not with --no-summary), and the
/// simulation's progress line on stderr once per orbit.
///
/// The simulation report (SimReport) is the paper's Table 2 against the simulated truth: the
/// accepted samples of the last orbit (a preallocated ring; HK_STALE samples excluded, as the
/// policy excludes them), each scored |B_C| − |B_ref| with the initial (active) set, the
/// learned set, the shadow RLS set (when `rls` runs), the truth set and the floor
/// |B_true| − |B_ref|, then the sets themselves with their hk terms labelled by channel and
/// unit. The ring holds at most EVAL_CAP samples (2.6 MB): a 1 kHz scenario's orbit would be
/// 5.7 M samples, 228 MB of RSS; the table then covers the last EVAL_CAP accepted samples.

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "app/clock_map.hpp"
#include "app/paced_sim_source.hpp"
#include "app/run_loop.hpp"
#include "app/sample_loop.hpp"
#include "app/sample_pipeline.hpp"
#include "calib/types.hpp"
#include "core/result.hpp"
#include "rm3100/rm3100.hpp"

namespace magcal::daemon {

/// "rejects by reason: REFERENCE_MISMATCH=12 ...; sensor faults N" (both summaries).
void printRejects(const SampleCounters& c, std::uint64_t sensorFaults);

/// The hardware path's one-line summary: samples, wall time, the driver's fault counters and
/// the UTC mapping's bracket, then the rejects.
void printHardwareSummary(std::string_view driver, const SampleCounters& c, double wall_s,
                          std::uint64_t sensorFaults, const rm3100::Rm3100Health& h,
                          const MonotonicToUtc& clock);

/// A set for the summary: calib::formatSet, then each hk term labelled with its channel and
/// unit (nT per the channel's unit: nT/A, nT/(A m2), nT/degC; nT/unit for aux channels), e.g.
/// `...; payload_current_A=-848.75,1234.21,556.87 nT/A`.
std::string summarySet(const calib::CalibrationParams& p, std::span<const std::uint32_t> hkIds);

/// The simulator's truth in the configured model: its matrix and offset, and for each
/// configured hk channel (idl HkChannel ids) the simulator's coefficient (0 for a channel it
/// does not drive), so the truth row is scored with the same model as the learned set.
calib::CalibrationParams truthSet(const sim::TruthParams& truth,
                                  std::span<const std::uint32_t> hkIds);

class SimReport final : public SampleObserver {
public:
    static constexpr std::size_t EVAL_CAP = 65536;

    /// @param[in] initialSet the set in use when the run started (the "initial" row)
    SimReport(const PacedSimSource& source, const SampleLoop& loop, SamplePipeline& pipeline,
              const calib::CalibrationParams& initialSet, std::vector<std::uint32_t> hkIds);

    /// Ring the sample if the policy counts it as accepted; the progress line at each orbit.
    void onSample(const SampleInput& in, const PipelineStep& step) noexcept override;

    /// The summary, Table 2 and the parameter table with 1σ (stdout).
    void print(double wall_s, std::uint64_t sensorFaults) const;

    /// The same summary as JSON (`--summary-json`): scenario, orbits, samples (total,
    /// accepted), rejects by reason, the last orbit's mean |error|, RMS and max for the
    /// initial, learned, shadow-RLS and truth sets and the floor, the learned, RLS and truth
    /// parameters (with 1σ where known), and the policy events with time and orbit number.
    std::string json(double wall_s, std::uint64_t sensorFaults) const;
    /// json() written to `path` atomically (PATH.tmp, fsync, rename): a reader sees the old
    /// file or the whole new one. The error names the file and the failing step.
    Result<void> writeJson(const std::string& path, double wall_s,
                           std::uint64_t sensorFaults) const;

private:
    /// What print() and json() report.
    struct Figures {
        ResidualTally init, learned, rls, ekf, active, truth, floor;
        bool haveRls{false};
        bool haveEkf{false};
        calib::CalibrationParams truthEnd{};  ///< the truth at the last sample (events move it)
        calib::CalibrationParams rlsSet{};
        policy::SetQuality learnedQuality{}, rlsQuality{};
        double simulated_s{0.0};
    };
    Figures figures() const;

    /// What Table 2 evaluates of one accepted sample.
    struct EvalSample {
        std::array<double, 3> raw{};
        std::array<double, calib::MAX_HK> hk{};  ///< the sample's regressors (SampleInput::hk)
        std::uint8_t hkCount{0};
        double ref{0.0};
        double trueMag{0.0};  ///< |B_true| in the sensor frame, noise-free [nT]
    };

    const PacedSimSource& m_source;
    const SampleLoop& m_loop;
    SamplePipeline& m_pipeline;
    calib::CalibrationParams m_initial;
    std::vector<std::uint32_t> m_hkIds;
    calib::CalibrationParams m_truth;
    double m_t0_unix_s{0.0};
    double m_period_s{0.0};
    std::size_t m_evalOrbit{0};  ///< samples in one orbit
    std::vector<EvalSample> m_eval;
    std::size_t m_head{0};
    std::size_t m_count{0};
    double m_nextProgressOrbit{1.0};
    // Change detection against the scenario's first event (its step time): the first
    // detection at or after it, and the first activation after that detection.
    double m_event_unix_s{0.0};  ///< 0 = the scenario has no event
    std::uint64_t m_detections{0};
    std::uint64_t m_falseDetections{0};  ///< before the first event (all of them without one)
    double m_detect_unix_s{0.0};
    std::uint64_t m_versionAtDetect{0};
    double m_relearned_unix_s{0.0};
    std::uint64_t m_relearnedVersion{0};
};

}  // namespace magcal::daemon
