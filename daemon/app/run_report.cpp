// SPDX-License-Identifier: Apache-2.0
#include "app/run_report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "calib/ekf.hpp"
#include "calib/params.hpp"
#include "policy/policy.hpp"

namespace magcal::daemon {

void printRejects(const SampleCounters& c, std::uint64_t sensorFaults) {
    std::printf("rejects by reason:");
    bool anyReject = false;
    for (std::size_t i = 1; i < calib::REJECT_REASON_COUNT; ++i) {
        if (c.rejects[i] > 0) {
            std::printf(" %s=%llu", calib::toString(static_cast<calib::RejectReason>(i)),
                        static_cast<unsigned long long>(c.rejects[i]));
            anyReject = true;
        }
    }
    std::printf("%s; sensor faults %llu\n", anyReject ? "" : " none",
                static_cast<unsigned long long>(sensorFaults));
}

void printHardwareSummary(std::string_view driver, const SampleCounters& c, double wall_s,
                          std::uint64_t sensorFaults, const rm3100::Rm3100Health& h,
                          const MonotonicToUtc& clock) {
    std::printf(
        "\nmagcald summary: %.*s, %llu samples (%llu accepted), %.1f s wall; sensor faults "
        "%llu, drdy timeouts %llu, status-poll samples %llu, re-inits %llu; UTC mapping "
        "bracket %lld ns over %llu refreshes\n",
        static_cast<int>(driver.size()), driver.data(), static_cast<unsigned long long>(c.samples),
        static_cast<unsigned long long>(c.accepted), wall_s,
        static_cast<unsigned long long>(sensorFaults),
        static_cast<unsigned long long>(h.drdyTimeouts),
        static_cast<unsigned long long>(h.statusPollSamples),
        static_cast<unsigned long long>(h.reinits), static_cast<long long>(clock.pair().bracket_ns),
        static_cast<unsigned long long>(clock.updates()));
    printRejects(c, sensorFaults);
    std::fflush(stdout);
}

std::string summarySet(const calib::CalibrationParams& p, std::span<const std::uint32_t> hkIds) {
    std::string t = calib::formatSet(p);
    for (int k = 0; k < p.hkCount; ++k) {
        const auto ku = static_cast<std::size_t>(k);
        const std::string_view name = hkChannelName(ku < hkIds.size() ? hkIds[ku] : 0U);
        const std::string_view suffix = name.substr(name.rfind('_') + 1);
        const char* unit = suffix == "A"     ? "nT/A"
                           : suffix == "Am2" ? "nT/(A m2)"
                           : suffix == "C"   ? "nT/degC"
                                             : "nT/unit";
        char buf[160];
        std::snprintf(buf, sizeof buf, "; %.*s=%.2f,%.2f,%.2f %s", static_cast<int>(name.size()),
                      name.data(), p.hk_nT_per_unit(0, k), p.hk_nT_per_unit(1, k),
                      p.hk_nT_per_unit(2, k), unit);
        t += buf;
    }
    return t;
}

calib::CalibrationParams truthSet(const sim::TruthParams& truth,
                                  std::span<const std::uint32_t> hkIds) {
    calib::CalibrationParams p;
    p.matrix = truth.matrix;
    p.offset_nT = truth.offset_nT;
    p.hkCount = static_cast<std::uint8_t>(hkIds.size());
    for (std::size_t k = 0; k < hkIds.size(); ++k) {
        const Eigen::Vector3d c = hkIds[k] == HK_PAYLOAD_CURRENT_A      ? truth.payload_nT_per_A
                                  : hkIds[k] == HK_ARRAY_CURRENT_A      ? truth.array_nT_per_A
                                  : hkIds[k] == HK_SENSOR_TEMPERATURE_C ? truth.temp_nT_per_C
                                                                        : Eigen::Vector3d::Zero();
        p.hk_nT_per_unit.col(static_cast<int>(k)) = c;
    }
    return p;
}

SimReport::SimReport(const PacedSimSource& source, const SampleLoop& loop, SamplePipeline& pipeline,
                     const calib::CalibrationParams& initialSet, std::vector<std::uint32_t> hkIds)
    : m_source(source),
      m_loop(loop),
      m_pipeline(pipeline),
      m_initial(initialSet),
      m_hkIds(std::move(hkIds)),
      m_truth(truthSet(source.sim().simulator().truth(), m_hkIds)),
      m_t0_unix_s(source.sim().scenario().epoch_unix_s),
      m_period_s(source.sim().orbitPeriod_s()),
      m_evalOrbit(static_cast<std::size_t>(
                      std::ceil(m_period_s / source.sim().scenario().sampleInterval_s)) +
                  1),
      m_eval(std::min<std::size_t>(m_evalOrbit, EVAL_CAP)) {
    if (!source.sim().scenario().events.empty()) {
        m_event_unix_s = m_t0_unix_s + source.sim().scenario().events.front().start_s;
    }
}

void SimReport::onSample(const SampleInput& in, const PipelineStep& step) noexcept {
    const SampleOutput& out = step.out;
    // What the policy treats as accepted: a HK_STALE sample's regressors are held values.
    if (out.reason == calib::RejectReason::ACCEPTED && !(out.flags & out_flag::HK_STALE)) {
        EvalSample& e = m_eval[m_head];
        e.raw = in.field_S_nT;
        e.hk = in.hk;
        e.hkCount = in.hkCount;
        e.ref = out.refMagnitude_nT;
        e.trueMag = m_source.truth().fieldTrue_S_nT.norm();
        m_head = (m_head + 1) % m_eval.size();
        m_count = std::min(m_count + 1, m_eval.size());
    }
    const policy::Policy& pol = m_pipeline.policy().policy();
    if (pol.changeDetections() > m_detections) {
        m_detections = pol.changeDetections();
        const double t = pol.lastChange_unix_s();
        if (m_event_unix_s == 0.0 || t < m_event_unix_s) {
            ++m_falseDetections;
        } else if (m_detect_unix_s == 0.0) {
            m_detect_unix_s = t;
            m_versionAtDetect = pol.active().version;
        }
    }
    if (m_detect_unix_s > 0.0 && m_relearned_unix_s == 0.0 &&
        pol.active().version != m_versionAtDetect) {
        m_relearned_unix_s = in.t_unix_s;
        m_relearnedVersion = pol.active().version;
    }
    const double orbitsDone = (in.t_unix_s - m_t0_unix_s) / m_period_s;
    if (orbitsDone >= m_nextProgressOrbit) {
        m_nextProgressOrbit += 1.0;
        const auto& c = m_loop.counters();
        std::fprintf(stderr,
                     "<6>magcald: orbit %.0f: %llu samples, %llu accepted, residual rms %.1f nT "
                     "active set, %.1f nT learned set, sgd steps %llu\n",
                     orbitsDone, static_cast<unsigned long long>(c.samples),
                     static_cast<unsigned long long>(c.accepted), m_pipeline.recent().rms(),
                     m_pipeline.recentLearned().rms(), static_cast<unsigned long long>(c.sgdSteps));
        m_pipeline.resetRecent();
    }
}

void SimReport::print(double wall_s, std::uint64_t sensorFaults) const {
    const auto& c = m_loop.counters();
    ResidualTally sInit, sLearned, sTruth, sFloor, sRls, sEkf, sActive;
    calib::CalibrationParams rlsSet;
    const bool haveRls = m_loop.shadowRls().estimate(rlsSet);
    const bool haveEkf = m_loop.shadowEkf().enabled();
    const calib::CalibrationParams& ekfSet = m_loop.shadowEkf().params();
    const calib::CalibrationParams& activeSet = m_pipeline.policy().policy().active().params;
    // With events the truth moves: score and print the truth of the last sample.
    const calib::CalibrationParams truthEnd =
        m_event_unix_s > 0.0
            ? truthSet(m_source.sim().simulator().truthAt(m_source.lastRead_unix_s()), m_hkIds)
            : m_truth;
    for (std::size_t i = 0; i < m_count; ++i) {
        const EvalSample& e = m_eval[i];
        // Every set with its hk terms on the sample's regressors (none: the raw field).
        calib::Observation o;
        o.field_S_nT = e.raw;
        o.hk = e.hk;
        o.hkCount = e.hkCount;
        sInit.add(calib::apply(m_initial, o).norm() - e.ref);
        sLearned.add(calib::apply(m_loop.learned(), o).norm() - e.ref);
        sTruth.add(calib::apply(truthEnd, o).norm() - e.ref);
        sRls.add(calib::apply(rlsSet, o).norm() - e.ref);
        sEkf.add(calib::apply(ekfSet, o).norm() - e.ref);
        sActive.add(calib::apply(activeSet, o).norm() - e.ref);
        sFloor.add(e.trueMag - e.ref);
    }
    const double simulated_s = m_source.lastRead_unix_s() - m_t0_unix_s;
    std::printf(
        "\nmagcald summary: scenario %s, %.2f orbits, %llu samples (%llu accepted), "
        "%.1f s wall (%.0fx)\n",
        m_source.sim().scenario().name.c_str(), simulated_s / m_period_s,
        static_cast<unsigned long long>(c.samples), static_cast<unsigned long long>(c.accepted),
        wall_s, simulated_s / std::max(wall_s, 1e-9));
    printRejects(c, sensorFaults);
    std::printf(
        "\n| |B_C| - |B_ref|, %s (%zu accepted samples) | mean abs [nT] | rms [nT] "
        "| max abs [nT] |\n|---|---|---|---|\n",
        m_evalOrbit > m_eval.size() ? "last 65536 samples" : "last orbit", m_count);
    const auto row = [](const char* name, const ResidualTally& s) {
        std::printf("| %-28s | %8.1f | %8.1f | %8.1f |\n", name, s.mean(), s.rms(), s.maxAbs);
    };
    row("initial (active) set", sInit);
    row("learned set (online sgd)", sLearned);
    if (haveRls) {
        row("shadow rls set", sRls);
    }
    if (haveEkf) {
        row("shadow ekf set", sEkf);
    }
    row("active set at the end", sActive);
    row("truth set", sTruth);
    row("floor (|B_true| - |B_ref|)", sFloor);
    std::printf("learned: %s\n", summarySet(m_loop.learned(), m_hkIds).c_str());
    if (haveRls) {
        std::printf("rls:     %s\n", summarySet(rlsSet, m_hkIds).c_str());
    }
    if (haveEkf) {
        std::printf("ekf:     %s\n", summarySet(ekfSet, m_hkIds).c_str());
        // The filter's own 1 sigma (sqrt of P's diagonal), in paramNames order.
        const calib::EkfEstimator& f = m_loop.shadowEkf().filter();
        const std::vector<std::string> names = calib::paramNames(f.spec());
        std::string sig;
        for (std::size_t i = 0; i < names.size(); ++i) {
            const auto k = static_cast<Eigen::Index>(i);
            char buf[64];
            std::snprintf(buf, sizeof buf, "%s%s=%.6g", i == 0 ? "" : ",", names[i].c_str(),
                          std::sqrt(std::max(0.0, f.covariance()(k, k))));
            sig += buf;
        }
        std::printf("ekf 1-sigma: %s (%llu samples)\n", sig.c_str(),
                    static_cast<unsigned long long>(m_loop.shadowEkf().samples()));
    }
    std::printf("active:  v%llu %s\n",
                static_cast<unsigned long long>(m_pipeline.policy().policy().active().version),
                summarySet(activeSet, m_hkIds).c_str());
    std::printf("truth:   %s\n", summarySet(m_truth, m_hkIds).c_str());
    if (m_event_unix_s > 0.0) {
        std::printf("truth at the end: %s\n", summarySet(truthEnd, m_hkIds).c_str());
    }
    // Change detection: the detection delay and the re-convergence time after the scenario's
    // first event, and the detections without a change (before it, or in a run without one).
    const double simulatedOrbits = simulated_s / m_period_s;
    std::printf("change detection: %llu detection(s) in %.2f orbits, %llu without a change",
                static_cast<unsigned long long>(m_detections), simulatedOrbits,
                static_cast<unsigned long long>(m_falseDetections));
    if (m_event_unix_s > 0.0) {
        const double stepOrbit = (m_event_unix_s - m_t0_unix_s) / m_period_s;
        std::printf("; change at orbit %.3f", stepOrbit);
        if (m_detect_unix_s > 0.0) {
            const double d = m_detect_unix_s - m_event_unix_s;
            std::printf("; detection delay %.0f s (%.4f orbit)", d, d / m_period_s);
        } else {
            std::printf("; not detected");
        }
        if (m_relearned_unix_s > 0.0) {
            const double r = m_relearned_unix_s - m_event_unix_s;
            std::printf("; re-convergence time %.0f s (%.3f orbit, v%llu active)", r,
                        r / m_period_s, static_cast<unsigned long long>(m_relearnedVersion));
        } else if (m_detect_unix_s > 0.0) {
            std::printf("; no re-learned set activated");
        }
    }
    std::printf("\n");
    std::fflush(stdout);
}

}  // namespace magcal::daemon
