// SPDX-License-Identifier: Apache-2.0
#include "app/run_report.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include <nlohmann/json.hpp>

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

SimReport::Figures SimReport::figures() const {
    Figures f;
    f.haveRls = m_loop.shadowRls().estimate(f.rlsSet);
    f.haveEkf = m_loop.shadowEkf().enabled();
    const calib::CalibrationParams& ekfSet = m_loop.shadowEkf().params();
    const calib::CalibrationParams& activeSet = m_pipeline.policy().policy().active().params;
    // With events the truth moves: score and print the truth of the last sample.
    f.truthEnd =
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
        f.init.add(calib::apply(m_initial, o).norm() - e.ref);
        f.learned.add(calib::apply(m_loop.learned(), o).norm() - e.ref);
        f.truth.add(calib::apply(f.truthEnd, o).norm() - e.ref);
        f.rls.add(calib::apply(f.rlsSet, o).norm() - e.ref);
        f.ekf.add(calib::apply(ekfSet, o).norm() - e.ref);
        f.active.add(calib::apply(activeSet, o).norm() - e.ref);
        f.floor.add(e.trueMag - e.ref);
    }
    // σ of the two streaming sets at their final point, on the same trained samples.
    const PolicyRunner& runner = m_pipeline.policyRunner();
    const policy::Estimator sgdKind =
        m_loop.config().sgd.preconditioned ? policy::Estimator::SGD_PRE : policy::Estimator::SGD;
    f.learnedQuality = runner.qualityOf(m_loop.learned(), sgdKind, m_loop.sgd().steps());
    if (f.haveRls) {
        f.rlsQuality =
            runner.qualityOf(f.rlsSet, policy::Estimator::RLS, m_loop.shadowRls().samples());
    }
    f.simulated_s = m_source.lastRead_unix_s() - m_t0_unix_s;
    return f;
}

namespace {

/// The summary's name of parameter `name` (paramNames order): hk terms "c<k>_x" by channel.
std::string displayName(const std::string& name, std::span<const std::uint32_t> hkIds) {
    if (name.size() >= 4 && name[0] == 'c') {
        const auto k = static_cast<std::size_t>(std::atoi(name.substr(1).c_str()));
        const std::string_view ch = hkChannelName(k < hkIds.size() ? hkIds[k] : 0U);
        return std::string(ch) + name.substr(name.find('_'));
    }
    return name;
}

bool isMatrixEntry(const std::string& name) {
    return !name.empty() && name[0] == 'M';
}

std::string formatValue(const std::string& name, double v) {
    char buf[48];
    std::snprintf(buf, sizeof buf, isMatrixEntry(name) ? "%.7f" : "%.2f", v);
    return buf;
}

std::string formatSigma(const std::string& name, const policy::SetQuality& q, std::size_t i) {
    if (!q.known || static_cast<Eigen::Index>(i) >= q.sigma.size()) {
        return "-";
    }
    if (i < 64 && ((q.undetermined >> i) & 1U) != 0) {
        return "undetermined";
    }
    char buf[48];
    std::snprintf(buf, sizeof buf, isMatrixEntry(name) ? "%.2e" : "%.2f",
                  q.sigma(static_cast<Eigen::Index>(i)));
    return buf;
}

nlohmann::json tallyJson(const ResidualTally& t) {
    return {{"n", static_cast<std::uint64_t>(t.n)},
            {"mean_abs_nT", t.mean()},
            {"rms_nT", t.rms()},
            {"max_abs_nT", t.maxAbs}};
}

nlohmann::json statsJson(const calib::ResidualStats& s) {
    return {
        {"n", s.n}, {"mean_abs_nT", s.mean_abs_nT}, {"rms_nT", s.rms_nT}, {"max_abs_nT", s.max_nT}};
}

/// One set as JSON: every parameter (names' order) with its value and, when known, its 1σ
/// (null when undetermined), plus the quality figures.
nlohmann::json setJson(const calib::CalibrationParams& p, calib::ModelSpec spec,
                       const policy::SetQuality* q, std::span<const std::uint32_t> hkIds) {
    nlohmann::json params = nlohmann::json::array();
    const std::vector<std::string> names = calib::paramNames(spec);
    const calib::ParamVec v = calib::pack(p, spec);
    for (std::size_t i = 0; i < names.size(); ++i) {
        nlohmann::json e = {{"name", displayName(names[i], hkIds)},
                            {"value", v(static_cast<Eigen::Index>(i))}};
        if (q != nullptr && q->known && static_cast<Eigen::Index>(i) < q->sigma.size()) {
            const bool und = i < 64 && ((q->undetermined >> i) & 1U) != 0;
            e["sigma"] = und ? nlohmann::json(nullptr)
                             : nlohmann::json(q->sigma(static_cast<Eigen::Index>(i)));
            e["undetermined"] = und;
        }
        params.push_back(std::move(e));
    }
    nlohmann::json j = {{"set", calib::formatSet(p)}, {"parameters", std::move(params)}};
    if (q != nullptr) {
        j["estimator"] = policy::toString(q->estimator);
        j["sigma_known"] = q->known;
        j["steps"] = q->steps;
        j["train"] = statsJson(q->train);
        if (q->known) {
            j["condition_number"] = q->conditionNumber;
            j["sigma_inflation"] = q->sigmaInflation;
        }
    }
    return j;
}

}  // namespace

void SimReport::print(double wall_s, std::uint64_t sensorFaults) const {
    const auto& c = m_loop.counters();
    const Figures f = figures();
    std::printf(
        "\nmagcald summary: scenario %s, %.2f orbits, %llu samples (%llu accepted), "
        "%.1f s wall (%.0fx)\n",
        m_source.sim().scenario().name.c_str(), f.simulated_s / m_period_s,
        static_cast<unsigned long long>(c.samples), static_cast<unsigned long long>(c.accepted),
        wall_s, f.simulated_s / std::max(wall_s, 1e-9));
    printRejects(c, sensorFaults);
    std::printf(
        "\n| |B_C| - |B_ref|, %s (%zu accepted samples) | mean abs [nT] | rms [nT] "
        "| max abs [nT] |\n|---|---|---|---|\n",
        m_evalOrbit > m_eval.size() ? "last 65536 samples" : "last orbit", m_count);
    const auto row = [](const char* name, const ResidualTally& s) {
        std::printf("| %-28s | %8.1f | %8.1f | %8.1f |\n", name, s.mean(), s.rms(), s.maxAbs);
    };
    row("initial (active) set", f.init);
    row("learned set (online sgd)", f.learned);
    if (f.haveRls) {
        row("shadow rls set", f.rls);
    }
    if (f.haveEkf) {
        row("shadow ekf set", f.ekf);
    }
    row("active set at the end", f.active);
    row("truth set", f.truth);
    row("floor (|B_true| - |B_ref|)", f.floor);
    // The sets as a table with 1σ (inverse Fisher × reduced χ² × τ over the trained samples
    // kept, calib::TrainingWindow): one row per parameter.
    const calib::ModelSpec spec = m_loop.config().model;
    const std::vector<std::string> names = calib::paramNames(spec);
    const calib::ParamVec vl = calib::pack(m_loop.learned(), spec);
    const calib::ParamVec vr = calib::pack(f.rlsSet, spec);
    const calib::ParamVec vt = calib::pack(f.truthEnd, spec);
    const policy::VersionedSet& active = m_pipeline.policy().policy().active();
    const calib::ParamVec va = calib::pack(active.params, spec);
    std::printf(
        "\n| parameter | learned (%s) | 1σ |%s active (v%llu) | 1σ | truth |\n"
        "|---|---|---|%s---|---|---|\n",
        policy::toString(f.learnedQuality.estimator), f.haveRls ? " rls | 1σ |" : "",
        static_cast<unsigned long long>(active.version), f.haveRls ? "---|---|" : "");
    for (std::size_t i = 0; i < names.size(); ++i) {
        const auto ii = static_cast<Eigen::Index>(i);
        const std::string unit = isMatrixEntry(names[i]) ? "" : " [nT]";
        std::printf("| %s%s | %s | %s |", displayName(names[i], m_hkIds).c_str(), unit.c_str(),
                    formatValue(names[i], vl(ii)).c_str(),
                    formatSigma(names[i], f.learnedQuality, i).c_str());
        if (f.haveRls) {
            std::printf(" %s | %s |", formatValue(names[i], vr(ii)).c_str(),
                        formatSigma(names[i], f.rlsQuality, i).c_str());
        }
        std::printf(" %s | %s | %s |\n", formatValue(names[i], va(ii)).c_str(),
                    formatSigma(names[i], active.quality, i).c_str(),
                    formatValue(names[i], vt(ii)).c_str());
    }
    const calib::TrainingWindow& w = m_pipeline.policyRunner().trainedWindow();
    std::printf(
        "1σ: inverse Fisher x reduced chi2 x tau over the last %zu trained samples "
        "(tau: %.3g learned%s)\n",
        w.size(), f.learnedQuality.sigmaInflation * f.learnedQuality.sigmaInflation,
        f.haveRls ? ", rls below" : "");
    if (f.haveRls) {
        std::printf("rls tau %.3g\n", f.rlsQuality.sigmaInflation * f.rlsQuality.sigmaInflation);
    }
    if (f.haveEkf) {
        std::printf("ekf:     %s\n", summarySet(m_loop.shadowEkf().params(), m_hkIds).c_str());
        // The filter's own 1 sigma (sqrt of P's diagonal), in paramNames order.
        const calib::EkfEstimator& ekf = m_loop.shadowEkf().filter();
        const std::vector<std::string> ekfNames = calib::paramNames(ekf.spec());
        std::string sig;
        for (std::size_t i = 0; i < ekfNames.size(); ++i) {
            const auto k = static_cast<Eigen::Index>(i);
            char buf[64];
            std::snprintf(buf, sizeof buf, "%s%s=%.6g", i == 0 ? "" : ",", ekfNames[i].c_str(),
                          std::sqrt(std::max(0.0, ekf.covariance()(k, k))));
            sig += buf;
        }
        std::printf("ekf 1-sigma: %s (%llu samples)\n", sig.c_str(),
                    static_cast<unsigned long long>(m_loop.shadowEkf().samples()));
    }
    // The same sets exactly (17 digits): their M=..;o=.. part is the SET text that
    // `magcal replay --compare NAME=SET` and `--uncalibrate` take, for a replay of the run.
    std::printf("exact sets (M=..;o=.. is SET text for magcal replay --compare NAME=SET):\n");
    std::printf("  active v%llu: %s\n", static_cast<unsigned long long>(active.version),
                summarySet(active.params, m_hkIds).c_str());
    std::printf("  truth: %s\n", summarySet(m_truth, m_hkIds).c_str());
    if (m_event_unix_s > 0.0) {
        std::printf("  truth at the end: %s\n", summarySet(f.truthEnd, m_hkIds).c_str());
    }
    // Change detection: the detection delay and the re-convergence time after the scenario's
    // first event, and the detections without a change (before it, or in a run without one).
    const double simulatedOrbits = f.simulated_s / m_period_s;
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

std::string SimReport::json(double wall_s, std::uint64_t sensorFaults) const {
    const auto& c = m_loop.counters();
    const Figures f = figures();
    nlohmann::json j;
    j["scenario"] = m_source.sim().scenario().name;
    j["orbits"] = f.simulated_s / m_period_s;
    j["orbit_period_s"] = m_period_s;
    j["simulated_s"] = f.simulated_s;
    j["wall_s"] = wall_s;
    j["samples"] = {{"total", c.samples}, {"accepted", c.accepted}};
    nlohmann::json rejects = nlohmann::json::object();
    for (std::size_t i = 1; i < calib::REJECT_REASON_COUNT; ++i) {
        rejects[calib::toString(static_cast<calib::RejectReason>(i))] = c.rejects[i];
    }
    j["rejects"] = rejects;
    j["sensor_faults"] = sensorFaults;
    j["last_orbit"] = {
        {"window", m_evalOrbit > m_eval.size() ? "last 65536 samples" : "last orbit"},
        {"samples", m_count},
        {"initial", tallyJson(f.init)},
        {"learned", tallyJson(f.learned)},
        {"rls", f.haveRls ? tallyJson(f.rls) : nlohmann::json(nullptr)},
        {"ekf", f.haveEkf ? tallyJson(f.ekf) : nlohmann::json(nullptr)},
        {"active_at_end", tallyJson(f.active)},
        {"truth", tallyJson(f.truth)},
        {"floor", tallyJson(f.floor)}};
    const calib::ModelSpec spec = m_loop.config().model;
    const policy::VersionedSet& active = m_pipeline.policy().policy().active();
    j["model"] = {{"kind", calib::toString(spec.kind)}, {"hk_terms", spec.hkCount}};
    j["parameters"] = {
        {"learned", setJson(m_loop.learned(), spec, &f.learnedQuality, m_hkIds)},
        {"rls",
         f.haveRls ? setJson(f.rlsSet, spec, &f.rlsQuality, m_hkIds) : nlohmann::json(nullptr)},
        {"ekf", f.haveEkf ? setJson(m_loop.shadowEkf().params(), spec, nullptr, m_hkIds)
                          : nlohmann::json(nullptr)},
        {"active_at_end", setJson(active.params, spec, &active.quality, m_hkIds)},
        {"truth", setJson(m_truth, spec, nullptr, m_hkIds)},
        {"truth_at_end", setJson(f.truthEnd, spec, nullptr, m_hkIds)}};
    j["parameters"]["active_at_end"]["version"] = active.version;
    // Change detection (the scenario's first event is the change): null where it does not apply.
    const auto orNull = [](bool have, double v) {
        return have ? nlohmann::json(v) : nlohmann::json(nullptr);
    };
    j["change_detection"] = {
        {"detections", m_detections},
        {"without_a_change", m_falseDetections},
        {"change_orbit", orNull(m_event_unix_s > 0.0, (m_event_unix_s - m_t0_unix_s) / m_period_s)},
        {"detection_delay_s",
         orNull(m_event_unix_s > 0.0 && m_detect_unix_s > 0.0, m_detect_unix_s - m_event_unix_s)},
        {"reconvergence_time_s", orNull(m_event_unix_s > 0.0 && m_relearned_unix_s > 0.0,
                                        m_relearned_unix_s - m_event_unix_s)}};
    const PolicyRunner& runner = m_pipeline.policyRunner();
    nlohmann::json events = nlohmann::json::array();
    for (const auto& e : runner.eventLog()) {
        events.push_back({{"kind", e.kind},
                          {"t_unix_s", e.t_unix_s},
                          {"orbit", (e.t_unix_s - m_t0_unix_s) / m_period_s},
                          {"version", e.version},
                          {"message", e.message}});
    }
    j["events"] = std::move(events);
    j["events_dropped"] = runner.eventsDropped();
    j["active_version"] = runner.policy().active().version;
    return j.dump(2) + "\n";
}

Result<void> SimReport::writeJson(const std::string& path, double wall_s,
                                  std::uint64_t sensorFaults) const {
    const std::string text = json(wall_s, sensorFaults);
    const std::string tmp = path + ".tmp";
    const auto failWith = [&](const char* step) {
        return fail(ErrorCode::IO_ERROR, "--summary-json " + path + ": " + step + " " + tmp + ": " +
                                             std::strerror(errno));
    };
    const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd < 0) {
        return failWith("cannot create");
    }
    std::size_t done = 0;
    while (done < text.size()) {
        const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
        if (n < 0 && errno == EINTR) {
            continue;
        }
        if (n <= 0) {
            const auto r = failWith("cannot write");
            (void)::close(fd);
            (void)::unlink(tmp.c_str());
            return r;
        }
        done += static_cast<std::size_t>(n);
    }
    if (::fsync(fd) != 0) {
        const auto r = failWith("cannot fsync");
        (void)::close(fd);
        (void)::unlink(tmp.c_str());
        return r;
    }
    if (::close(fd) != 0) {
        const auto r = failWith("cannot close");
        (void)::unlink(tmp.c_str());
        return r;
    }
    if (::rename(tmp.c_str(), path.c_str()) != 0) {
        const auto r = failWith("cannot rename into place");
        (void)::unlink(tmp.c_str());
        return r;
    }
    return {};
}

}  // namespace magcal::daemon
