// SPDX-License-Identifier: Apache-2.0
#include "app/policy_runner.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "app/shadow_estimators.hpp"
#include "calib/params.hpp"

namespace magcal::daemon {

namespace {

/// Trained samples between two observability reports.
constexpr std::uint64_t OBSERVABILITY_EVERY_SAMPLES = 200;
/// Accepted samples whose time span gives the detector's sample interval.
constexpr std::uint32_t DETECTOR_INTERVAL_SAMPLES = 64;
constexpr double EARTH_MU_M3_S2 = 3.986004418e14;

}  // namespace

policy::PolicyConfig toPolicyConfig(const Config& cfg) {
    policy::PolicyConfig p;
    p.mode = cfg.policy.modeKind;
    p.bounds.gainMin = cfg.policy.gainMin;
    p.bounds.gainMax = cfg.policy.gainMax;
    p.bounds.offDiagMax = cfg.policy.offDiagMax;
    p.bounds.offsetMax_nT = cfg.policy.offsetMax_nT;
    p.bounds.hkCoeffMax_nT = cfg.policy.hkCoeffMax_nT;
    p.bounds.maxGainChange = cfg.policy.maxGainChange;
    p.bounds.maxOffsetChange_nT = cfg.policy.maxOffsetChange_nT;
    p.firstSet.gainMin = cfg.policy.firstSetGainMin;
    p.firstSet.gainMax = cfg.policy.firstSetGainMax;
    p.firstSet.offsetMax_nT = cfg.policy.firstSetOffsetMax_nT;
    p.holdoutEvery = static_cast<std::uint32_t>(cfg.calibration.holdoutEvery);
    p.minValidationSamples = static_cast<std::uint32_t>(cfg.policy.minValidationSamples);
    p.minImprovement = cfg.policy.minImprovement;
    p.rollbackMargin = cfg.policy.rollbackMargin;
    p.rollbackWindow = static_cast<std::uint32_t>(cfg.policy.rollbackWindow);
    p.maxConditionNumber = cfg.policy.maxConditionNumber;
    p.requireObservability = cfg.policy.requireObservability;
    p.maxCompareOrbits = static_cast<std::uint32_t>(cfg.policy.maxCompareOrbits);
    p.compareOrbitTimeout_s = cfg.policy.compareOrbitTimeout_s;
    p.sensorId = static_cast<std::uint32_t>(cfg.dds.sensorId);
    p.commandHistoryLen = static_cast<std::size_t>(cfg.state.commandHistoryLen);
    p.historyLen = static_cast<std::size_t>(cfg.state.historyLen);
    // idl ModelKind numbering (MODEL_BIAS = 1 ...), for the checks of a ground set's model.
    p.modelKind = static_cast<std::uint32_t>(cfg.calibration.modelKind) + 1U;
    p.hkChannels = cfg.calibration.hkChannelIds;
    p.changeSettle_s = cfg.policy.changeSettle_s;
    for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) {
            p.dcmBodySensor(r, c) = cfg.sensor.dcmBodySensor[static_cast<std::size_t>(3 * r + c)];
        }
    }
    return p;
}

PolicyRunner::Options PolicyRunner::optionsFrom(const Config& cfg) {
    Options o;
    o.policy = toPolicyConfig(cfg);
    o.sensorId = static_cast<std::uint32_t>(cfg.dds.sensorId);
    o.hkChannels = cfg.calibration.hkChannelIds;
    o.spec.kind = cfg.calibration.modelKind;
    o.spec.hkCount = static_cast<std::uint8_t>(o.hkChannels.size());
    o.model = cfg.calibration.model + (o.spec.hkCount > 0 ? "+hk" : "");
    o.sensorSigma_nT = cfg.field.sigmaSensor_nT;
    o.learnedEstimator =
        learnedEstimator(cfg.calibration.runs.rlsFirst, cfg.calibration.runs.sgdPre);
    o.coldStartWindow_s = cfg.calibration.coldStartWindow_s;
    o.coldStartMaxSamples = static_cast<std::size_t>(cfg.calibration.coldStartMaxSamples);
    o.changeFalseAlarmInterval_orbits = cfg.policy.changeFalseAlarmInterval_orbits;
    o.changeArmSamples = static_cast<std::uint64_t>(cfg.policy.changeArmSamples);
    o.changeArmOrbits = cfg.policy.changeArmOrbits;
    return o;
}

// --- PolicyRunner

PolicyRunner::PolicyRunner(const Options& options, const calib::CalibrationParams& factory,
                           geo::FrameTransformer frames, StateStore& store, Logger& log,
                           double now_unix_s)
    : m_opt(options),
      m_policy(options.policy, factory, now_unix_s),
      m_store(store),
      m_log(log),
      m_sun(frames),
      m_rls(options.spec, factory.matrix),
      m_lastT(now_unix_s),
      m_hkMoments(std::min<std::size_t>(options.hkChannels.size(), 4)),
      m_trained(options.qualityWindowSamples) {
    if (options.coldStartWindow_s > 0.0) {
        // Allocated here, at start-up; restore() releases it when a prior set exists.
        m_window.emplace(std::max<std::size_t>(options.coldStartMaxSamples, 1), options.spec);
        m_coldStart = ColdStart::COLLECTING;
    }
}

namespace {

/// The set maps the raw field to itself: the published vector is the raw field.
bool isIdentity(const calib::CalibrationParams& p) noexcept {
    if (!p.matrix.isIdentity(0.0) || !p.offset_nT.isZero(0.0)) {
        return false;
    }
    for (int k = 0; k < std::min<int>(p.hkCount, static_cast<int>(calib::MAX_HK)); ++k) {
        if (!p.hk_nT_per_unit.col(k).isZero(0.0)) {
            return false;
        }
    }
    return true;
}

/// What the cold-start window takes: every check before the paper's 25 % rule passed (the
/// REFERENCE_MISMATCH and ROBUST_OUTLIER verdicts are against the factory set, which is what
/// the bootstrap replaces), with fresh housekeeping and in time order.
bool passedPhysicalChecks(const SampleOutput& out) noexcept {
    const calib::RejectReason r = out.reason;
    return out.refMagnitude_nT > 0.0 && std::isfinite(out.refMagnitude_nT) &&
           (out.flags & (out_flag::HK_STALE | out_flag::TIME_BACKWARDS)) == 0 &&
           (r == calib::RejectReason::ACCEPTED || r == calib::RejectReason::REFERENCE_MISMATCH ||
            r == calib::RejectReason::ROBUST_OUTLIER);
}

}  // namespace

void PolicyRunner::restore() {
    policy::RestoredState rs;
    std::string hkNote;
    const auto load = [&](const StoredParameterSet& s) {
        return withConfiguredHk(s, m_opt.hkChannels, &hkNote);
    };
    rs.active = m_store.active() ? load(*m_store.active()) : m_policy.active();
    for (const auto& h : m_store.history()) {
        rs.history.push_back(load(h));
    }
    if (m_store.candidate()) {
        rs.hasCandidate = true;
        rs.candidate = load(*m_store.candidate());
    }
    if (m_store.ground()) {
        rs.hasGround = true;
        rs.ground = load(*m_store.ground());
    }
    rs.maxVersionSeen = m_store.learned() ? m_store.learned()->version : 0;
    rs.maxVersionSeen = std::max(rs.maxVersionSeen, m_store.refusedMaxVersion());
    for (const auto& c : m_store.commands()) {
        rs.commands.push_back(fromRecord(c));
        rs.maxVersionSeen = std::max(rs.maxVersionSeen, c.paramVersion);
    }
    if (const auto mode = m_store.policyMode(); mode && *mode <= 2) {
        rs.hasMode = true;
        rs.mode = static_cast<policy::Mode>(*mode);
    }
    m_policy.restore(rs);
    if (!hkNote.empty()) {
        m_log.warning("calibration.hk_channels differ from the persisted sets':" + hkNote);
    }
    m_rls = calib::RlsEstimator(m_opt.spec, m_policy.active().params.matrix);
    if (m_coldStart == ColdStart::COLLECTING &&
        (m_store.active() || m_store.ground() ||
         m_policy.active().origin != policy::Origin::FACTORY || m_policy.ground() != nullptr ||
         m_policy.candidate() != nullptr)) {
        m_coldStart = ColdStart::OFF;  // a prior set exists: nothing to bootstrap
        m_window.reset();
    }
    std::string text = std::string("policy: mode ") + policy::toString(m_policy.mode()) +
                       (rs.hasMode ? " (persisted)" : " (configured)") + ", active v" +
                       std::to_string(m_policy.active().version);
    if (const auto* c = m_policy.candidate()) {
        text += ", candidate v" + std::to_string(c->version);
    }
    if (const auto* g = m_policy.ground()) {
        text += ", ground v" + std::to_string(g->version);
    }
    text += ", " + std::to_string(m_policy.history().size()) + " previous set(s), " +
            std::to_string(rs.commands.size()) + " command id(s) remembered";
    m_log.info(text);
    if (m_coldStart == ColdStart::COLLECTING) {
        char line[200];
        std::snprintf(line, sizeof line,
                      "cold start: no persisted and no ground set; collecting %.0f s of samples "
                      "(at most %zu) for a first set",
                      m_opt.coldStartWindow_s, m_window->capacity());
        m_log.info(line);
    }
}

PolicyRunner::Step PolicyRunner::onSample(const SampleInput& in, SampleOutput& out,
                                          const calib::CalibrationParams& learned) noexcept {
    policy::SampleInput pin;
    pin.obs.field_S_nT = in.field_S_nT;
    pin.obs.refMagnitude_nT = out.refMagnitude_nT;
    pin.obs.refSigma_nT = out.refSigma_nT;
    pin.obs.sensorSigma_nT = m_opt.sensorSigma_nT;
    pin.obs.t_unix_s = in.t_unix_s;
    pin.obs.hk = in.hk;
    pin.obs.hkCount = in.hkCount;
    // Stale housekeeping (+hk): the residual of a set with hk terms is not trustworthy.
    m_hkStale = (out.flags & out_flag::HK_STALE) != 0;
    pin.accepted = out.reason == calib::RejectReason::ACCEPTED && !m_hkStale;
    pin.learned = &learned;
    const OrbitState& os = out.orbitState;  // as the sample loop interpolated it
    Eigen::Vector3d pos_gcrs = Eigen::Vector3d::Zero();
    if (usable(out.orbit)) {
        pin.orbit.valid = true;
        pin.orbit.pos_m = os.pos_m;
        if (os.frame == OrbitFrame::GCRS) {
            pos_gcrs = Eigen::Vector3d(os.pos_m[0], os.pos_m[1], os.pos_m[2]);
        }
    }
    const policy::CompareState cs = m_policy.compareResult().state;
    const bool comparing =
        cs == policy::CompareState::RUNNING_A || cs == policy::CompareState::RUNNING_B;
    if (comparing && pin.accepted && m_sunValid &&
        std::abs(in.t_unix_s - m_sunT) <= m_opt.sunMaxAge_s) {
        Eigen::Vector3d sun_itrs;
        if (m_sun.sunItrs(in.t_unix_s, pos_gcrs, sun_itrs)) {
            pin.sun.valid = true;
            pin.sun.sun_B = m_sun_B;
            pin.sun.refSunMagAngle_rad = policy::referenceSunMagAngle(
                {sun_itrs.x(), sun_itrs.y(), sun_itrs.z()}, out.refField_itrs_nT);
        }
    }
    const policy::SampleOutcome o = m_policy.onSample(pin);
    const Eigen::Vector3d c = calib::apply(*o.inUse, pin.obs);  // with its hk terms
    out.calibrated_S_nT = {c.x(), c.y(), c.z()};
    // No set calibrates the output while the active set in use is the identity, whatever its
    // origin: say so (QUALITY_UNCALIBRATED) rather than publish the raw field as calibrated.
    // Versions change with every activation, so the check runs once per activated set.
    const policy::VersionedSet& active = m_policy.active();
    if (!m_identityKnown || active.version != m_identityVersion) {
        m_identityKnown = true;
        m_identityVersion = active.version;
        m_activeIsIdentity = isIdentity(active.params);
    }
    if (o.which == policy::InUse::ACTIVE && m_activeIsIdentity) {
        out.flags |= out_flag::UNCALIBRATED;
    }
    if (m_coldStart == ColdStart::COLLECTING && !m_windowReady && passedPhysicalChecks(out) &&
        std::isfinite(in.t_unix_s) && in.t_unix_s >= m_nextWindow_s) {
        // Thinned to the capacity over the window's length; allocation-free.
        if (m_window->add(pin.obs)) {
            if (m_window->size() == 1) {
                m_windowStart_s = in.t_unix_s;
            }
            m_nextWindow_s =
                in.t_unix_s + m_opt.coldStartWindow_s / static_cast<double>(m_window->capacity());
        }
        m_windowReady =
            m_window->full() || in.t_unix_s - m_windowStart_s >= m_opt.coldStartWindow_s;
    }
    bool detected = false;
    if (pin.accepted && o.which == policy::InUse::ACTIVE) {
        detected = feedDetector(pin.obs, c, out);
    }
    if (o.train) {
        (void)m_rls.update(pin.obs);
        m_sumRef_nT += pin.obs.refMagnitude_nT;
        ++m_nRef;
        m_hkMoments.add(pin.obs);      // fixed 4×4: no allocation
        (void)m_trained.add(pin.obs);  // fixed ring: no allocation
    }
    if (std::isfinite(in.t_unix_s)) {
        m_lastT = std::max(m_lastT, in.t_unix_s);
    }
    Step st;
    st.paramVersion = o.inUseVersion;
    st.compareB = o.which == policy::InUse::COMPARE_B;
    st.heldOut = o.heldOut;
    st.events = o.events > 0 || detected;
    st.changeDetected = detected;
    st.relearn = detected && m_policy.relearning();
    return st;
}

bool PolicyRunner::feedDetector(const calib::Observation& obs,
                                const Eigen::Vector3d& calibrated_S_nT,
                                const SampleOutput& out) noexcept {
    if (!(m_opt.changeFalseAlarmInterval_orbits > 0.0)) {
        return false;
    }
    const double t = obs.t_unix_s;
    if (m_orbitPeriod_s <= 0.0 && usable(out.orbit)) {
        // Near-circular orbit: the period from the radius (the false-alarm rate is per orbit;
        // a few per cent of eccentricity change it by as much, which is within its meaning).
        const auto& p = out.orbitState.pos_m;
        const double r = std::sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]);
        if (std::isfinite(r) && r > 6.0e6) {
            m_orbitPeriod_s = 2.0 * M_PI * std::sqrt(r * r * r / EARTH_MU_M3_S2);
        }
    }
    if (!m_detectorReady) {
        if (m_dtCount == 0) {
            m_dtStart_s = t;
        }
        ++m_dtCount;
        if (m_dtCount >= DETECTOR_INTERVAL_SAMPLES && m_orbitPeriod_s > 0.0 && t > m_dtStart_s) {
            calib::ChangeDetectorConfig dc;
            dc.sampleInterval_s = (t - m_dtStart_s) / static_cast<double>(m_dtCount - 1);
            dc.falseAlarmInterval_s = m_opt.changeFalseAlarmInterval_orbits * m_orbitPeriod_s;
            m_detector = calib::ChangeDetector(dc);  // noexcept, no allocation
            m_detectorReady = true;
        }
        return false;
    }
    // The detector judges the active set against its own baseline: its statistics restart
    // with every new active set, and it arms only after an arm window without an alarm that
    // spans changeArmSamples samples and changeArmOrbits orbits. A set that does not explain the
    // data (the cold start's pre-flight set, or a set still being learned, whose residuals
    // follow the field strength and latitude along the orbit) alarms within an orbit and so never
    // arms it: a detection is a departure from residuals that were in control over the orbit's
    // whole geometry. A learned set activated on an armed set that saw no detection (a
    // refinement: it passed the held-out validation against it) keeps the detector armed, or a
    // daemon whose sets improve every orbit would never watch for a change. After a detection
    // it waits for a new active set.
    const policy::VersionedSet& active = m_policy.active();
    if (active.version != m_detectorVersion) {
        const bool refinement = m_armed && !m_detectorHeld &&
                                active.origin == policy::Origin::LEARNED &&
                                std::isfinite(active.validationRms_nT) && !m_policy.relearning();
        m_detectorVersion = active.version;
        m_detectorHeld = false;
        m_detector.reset();
        if (!refinement) {
            m_armed = false;
            m_inControl = 0;
        }
    }
    if (m_detectorHeld) {
        return false;  // this set was reported as changed: once per active set
    }
    // σ_r as every estimator weighs the sample: σ_ref² + σ_s²·|Mᵀŷ|² (ŷ = B_C/|B_C|).
    const double mag = calibrated_S_nT.norm();
    if (!(mag > 0.0)) {
        return false;
    }
    const Eigen::Vector3d mty = active.params.matrix.transpose() * calibrated_S_nT / mag;
    const double sigma = std::sqrt(obs.refSigma_nT * obs.refSigma_nT +
                                   obs.sensorSigma_nT * obs.sensorSigma_nT * mty.squaredNorm());
    if (!(sigma > 0.0)) {
        return false;  // no noise model for this sample: it cannot be judged
    }
    const calib::ChangeEvent ev = m_detector.update(mag - obs.refMagnitude_nT, sigma, t);
    const bool armed = m_armed;
    if (!m_armed) {
        if (m_inControl == 0) {
            m_armStart_s = t;
        }
        ++m_inControl;
        m_armed = m_inControl >= m_opt.changeArmSamples &&
                  t - m_armStart_s >= m_opt.changeArmOrbits * m_orbitPeriod_s;
    }
    if (!ev) {
        return false;
    }
    if (!armed) {
        m_armed = false;
        m_inControl = 0;  // the detector restarted itself; the arm window starts again
        return false;
    }
    m_policy.onChangeDetected(ev);
    m_detectorHeld = true;
    return true;
}

void PolicyRunner::onSunVector(const SunVectorInput& s) noexcept {
    const double n =
        std::sqrt(s.sun_B[0] * s.sun_B[0] + s.sun_B[1] * s.sun_B[1] + s.sun_B[2] * s.sun_B[2]);
    m_sunValid = s.valid && std::isfinite(n) && n > 0.5 && n < 1.5;
    m_sunT = s.t_unix_s;
    if (m_sunValid) {
        m_sun_B = {s.sun_B[0] / n, s.sun_B[1] / n, s.sun_B[2] / n};
    }
}

policy::CommandResult PolicyRunner::onCommand(const policy::Command& pc, double mono_s) {
    policy::CommandResult r = m_policy.handle(pc, m_lastT);
    if (!r.duplicate) {
        CommandRecord rec = toRecord(r);
        if (auto ok = m_store.recordCommand(std::move(rec), mono_s); !ok) {
            m_log.warning("command " + std::to_string(r.commandId) +
                          " not persisted yet: " + ok.error().message);
        }
    }
    const std::string line = "command " + std::to_string(pc.commandId) + " " +
                             policy::toString(pc.kind) + " from '" + pc.issuer +
                             "': " + (r.accepted ? "accepted" : "rejected") + " (" +
                             policy::toString(r.reason) + ") " + r.message;
    (r.accepted ? m_log.notice(line) : m_log.warning(line));
    return r;
}

void PolicyRunner::persistPolicyState(double mono_s) {
    StateStore::PolicySnapshot snap;
    const auto stored = [&](const policy::VersionedSet& v, const char* why) {
        return toStored(v, m_opt.sensorId, m_opt.model, why, m_opt.hkChannels);
    };
    snap.active = stored(m_policy.active(), "active");
    for (const auto& h : m_policy.historyCopy()) {
        snap.history.push_back(stored(h, "previously active"));
    }
    if (const auto* c = m_policy.candidate()) {
        snap.candidate = stored(*c, "candidate");
    }
    if (const auto* g = m_policy.ground()) {
        snap.ground = stored(*g, "ground upload");
    }
    snap.mode = static_cast<std::uint8_t>(m_policy.mode());
    if (auto ok = m_store.replacePolicyState(std::move(snap), mono_s); !ok) {
        m_log.warning("policy state not persisted yet: " + ok.error().message);
    }
}

void PolicyRunner::drainEvents(const Sinks& sinks, std::int64_t wall_unix_ns, double mono_s) {
    policy::Event e;
    bool persist = false;
    while (m_policy.popEvent(e)) {
        const std::string msg =
            std::string(policy::toString(e.kind)) + ": " + std::string(policy::view(e.message));
        if (e.kind == policy::EventKind::ACTIVATED || e.kind == policy::EventKind::ROLLED_BACK ||
            e.kind == policy::EventKind::CANDIDATE || e.kind == policy::EventKind::COLD_START ||
            e.kind == policy::EventKind::RESET_ESTIMATOR) {
            recordEvent(policy::toString(e.kind), e.t_unix_s,
                        e.kind == policy::EventKind::RESET_ESTIMATOR ? 0 : e.set.version,
                        std::string(policy::view(e.message)));
        }
        switch (e.kind) {
            case policy::EventKind::ACTIVATED:
            case policy::EventKind::ROLLED_BACK:
                persist = true;
                // A learned set's σ and statistics at its final point, before it is published
                // (a rolled-back set carries the quality it had when it was active).
                if (e.set.origin == policy::Origin::LEARNED && !e.set.quality.known) {
                    e.set.quality = learnedQuality(e.set);
                    (void)m_policy.attachQuality(e.set.version, e.set.quality);
                }
                if (sinks.publishActive) {
                    sinks.publishActive(e.set);
                }
                (e.kind == policy::EventKind::ROLLED_BACK ? m_log.warning(msg) : m_log.notice(msg));
                m_log.info("active v" + std::to_string(e.set.version) + " (parent v" +
                           std::to_string(e.set.parentVersion) +
                           "): " + calib::formatSet(e.set.params));
                if (e.kind == policy::EventKind::ACTIVATED && m_resetOnFirstActivation &&
                    e.set.params.matrix == m_firstSet.matrix &&
                    e.set.params.offset_nT == m_firstSet.offset_nT) {
                    // The estimators learned only from the few samples the factory set
                    // accepted: they restart from the first set, as after `reset`.
                    m_resetOnFirstActivation = false;
                    resetEstimatorsTo(m_firstSet, sinks);
                    m_log.info("cold start: the estimators restart from the first set");
                }
                break;
            case policy::EventKind::CANDIDATE:
                if (e.set.origin == policy::Origin::LEARNED && !e.set.quality.known) {
                    (void)m_policy.attachQuality(e.set.version, learnedQuality(e.set));
                }
                persist = true;
                m_log.notice(msg);
                break;
            case policy::EventKind::CANDIDATE_CLEARED:
            case policy::EventKind::MODE_CHANGED:
                persist = true;
                m_log.notice(msg);
                break;
            case policy::EventKind::ACTIVATION_BLOCKED:
                m_log.info(msg);
                break;
            case policy::EventKind::RESET_ESTIMATOR:
                resetEstimatorsTo(m_policy.active().params, sinks);
                m_log.notice(msg);
                break;
            case policy::EventKind::COLD_START:
                m_log.notice(msg);
                m_log.info("first set: " + calib::formatSet(e.set.params));
                break;
            case policy::EventKind::SAVE:
                persist = true;
                if (sinks.saveEstimators) {
                    sinks.saveEstimators();
                }
                m_log.notice(msg);
                break;
            case policy::EventKind::COMPARE_STARTED:
            case policy::EventKind::COMPARE_PHASE_B:
                m_log.notice(msg);
                break;
            case policy::EventKind::CHANGE_DETECTED:
                // The re-learning itself already ran on the sample path (Step::relearn).
                m_log.warning(msg);
                break;
            case policy::EventKind::COMPARE_DONE:
            case policy::EventKind::COMPARE_ABORTED:
                if (sinks.publishCompare) {
                    sinks.publishCompare(m_policy.compareResult(), wall_unix_ns);
                }
                logCompare(m_policy.compareResult());
                break;
        }
    }
    if (m_policy.droppedEvents() > m_droppedLogged) {
        m_log.warning("policy: " + std::to_string(m_policy.droppedEvents() - m_droppedLogged) +
                      " event(s) dropped (queue full)");
        m_droppedLogged = m_policy.droppedEvents();
    }
    if (persist) {
        persistPolicyState(mono_s);
    }
}

void PolicyRunner::resetEstimatorsTo(const calib::CalibrationParams& set, const Sinks& sinks) {
    m_rls = calib::RlsEstimator(m_opt.spec, set.matrix);
    m_sumRef_nT = 0.0;
    m_nRef = 0;
    m_nRefAtObs = 0;
    m_hkMoments.reset();
    m_trained.clear();
    m_obs = {};
    m_policy.setLearnedObservability(m_obs);
    if (sinks.resetEstimators) {
        sinks.resetEstimators(set);
    }
}

void PolicyRunner::runColdStart() {
    if (m_coldStart != ColdStart::COLLECTING || !m_window) {
        return;
    }
    m_windowReady = false;
    ++m_coldStartAttempts;
    const std::size_t n = m_window->size();
    const double span_s = n > 0 ? m_window->rows().back().t_unix_s - m_windowStart_s : 0.0;
    const calib::CalibrationParams factory = m_policy.factory().params;
    auto res = m_window->run(&factory);
    // The next window, if one is needed, starts empty from the next sample.
    m_window->clear();
    m_nextWindow_s = -1e300;
    if (!res) {
        m_log.warning("cold start: window " + std::to_string(m_coldStartAttempts) + " (" +
                      std::to_string(n) + " samples over " + std::to_string(std::lround(span_s)) +
                      " s) gave no first set: " + res.error().message +
                      "; collecting a new window");
        return;
    }
    char why[96];
    if (res->path == calib::StartPath::START_SET) {
        std::snprintf(why, sizeof why,
                      "not needed: the factory set explains %zu of %zu samples (25 %% rule)",
                      res->rows - res->rejectedByStartSet, res->rows);
        m_log.info(std::string("cold start: ") + why);
        m_coldStart = ColdStart::DONE;
        m_window.reset();
        return;
    }
    for (const std::string& w : res->warnings) {
        m_log.info("cold start: " + w);
    }
    const calib::Observability gate = policy::gateObservability(
        res->fit.observability, m_opt.policy.maxConditionNumber, policy::WEAK_SIGMA_NT);
    const policy::ObservabilitySummary obs = policy::summarise(gate);
    std::snprintf(why, sizeof why,
                  "bootstrap on %zu samples (%zu beyond 25 %% under factory): rms %.1f nT",
                  res->keptFinal, res->rejectedByStartSet, res->fit.train.rms_nT);
    const double t = m_lastT;
    m_coldStartFit = res->fit;
    if (m_policy.offerFirstSet(res->fit.params, obs, res->fit.train.rms_nT, t, why)) {
        m_coldStart = ColdStart::DONE;
        m_firstSet = res->fit.params;
        m_firstSetQuality = setQuality(res->fit, policy::Estimator::NLLS, m_windowStart_s,
                                       m_windowStart_s + span_s);
        m_resetOnFirstActivation = true;
        m_window.reset();
    } else {
        m_log.info("cold start: window " + std::to_string(m_coldStartAttempts) +
                   ": the first set was not used (see the policy event); collecting a new window");
    }
}

void PolicyRunner::logCompare(const policy::CompareResult& r) const {
    const bool completed = !r.aborted && r.state == policy::CompareState::DONE;
    char line[256];
    std::snprintf(line, sizeof line,
                  "compare %s: A %.1f nT / %.2f deg, B %.1f nT / %.2f deg (own legs), "
                  "angle change mean %.2f max %.2f deg, winner %c",
                  completed ? "done" : "aborted", r.a.magnitude.mean_abs_nT, r.a.sunMag.mean_deg,
                  r.b.magnitude.mean_abs_nT, r.b.sunMag.mean_deg, r.angularChange.mean_deg,
                  r.angularChange.max_deg, r.winner);
    (completed ? m_log.notice(line) : m_log.warning(line));
}

void PolicyRunner::judgeChallenger() {
    const calib::CalibrationParams* c = m_policy.challenger();
    if (c == nullptr) {
        m_challengerJudged = false;
        return;
    }
    const bool same = m_challengerJudged && c->matrix == m_judged.matrix &&
                      c->offset_nT == m_judged.offset_nT &&
                      c->hk_nT_per_unit == m_judged.hk_nT_per_unit;
    if (same) {
        return;
    }
    m_judged = *c;
    m_challengerJudged = true;
    (void)m_policy.setChallengerQuality(*c, qualityOf(*c, m_opt.learnedEstimator, m_learnedSteps));
}

void PolicyRunner::statusTick() {
    judgeChallenger();
    if (m_windowReady) {
        runColdStart();  // off the hot path: the fits allocate and take milliseconds
    }
    // Throttled by trained samples, not by wall time: in an accelerated simulation a 1 Hz status
    // tick would be several orbits apart. A few hundred µs per report (9×9 eigen-decomposition).
    if (m_nRef < 50 || m_nRef < m_nRefAtObs + OBSERVABILITY_EVERY_SAMPLES) {
        return;
    }
    m_nRefAtObs = m_nRef;
    calib::Observability o =
        policy::gateObservability(m_rls.observabilityNow(m_sumRef_nT / static_cast<double>(m_nRef)),
                                  m_opt.policy.maxConditionNumber, policy::WEAK_SIGMA_NT);
    m_hkMoments.addWeak(o.weakParameters);
    m_obs = policy::summarise(o);
    m_policy.setLearnedObservability(m_obs);
    if (m_obs.weakCount > 0 && !m_weakLogged) {
        char line[320];
        std::snprintf(line, sizeof line,
                      "observability: condition %.3g, weak parameters %s (learned sets are not "
                      "activated until they are determined)",
                      m_obs.conditionNumber, policy::view(m_obs.weakParameters).data());
        m_log.info(line);
        m_weakLogged = true;
    } else if (m_obs.weakCount == 0 && m_weakLogged) {
        char line[120];
        std::snprintf(line, sizeof line,
                      "observability: condition %.3g, every parameter determined",
                      m_obs.conditionNumber);
        m_log.info(line);
        m_weakLogged = false;
    }
}

void PolicyRunner::recordEvent(std::string kind, double t_unix_s, std::uint64_t version,
                               std::string message) {
    if (m_eventLog.size() >= EVENT_LOG_CAP) {
        m_eventLog.erase(m_eventLog.begin());
        ++m_eventLogDropped;
    }
    m_eventLog.push_back({std::move(kind), t_unix_s, version, std::move(message)});
}

policy::SetQuality PolicyRunner::learnedQuality(const policy::VersionedSet& set) const {
    const bool firstSet = m_firstSetQuality.has_value() && set.params.matrix == m_firstSet.matrix &&
                          set.params.offset_nT == m_firstSet.offset_nT &&
                          set.params.hk_nT_per_unit == m_firstSet.hk_nT_per_unit;
    policy::SetQuality q = firstSet ? *m_firstSetQuality
                                    : qualityOf(set.params, m_opt.learnedEstimator, m_learnedSteps);
    q.heldOutSamples = set.quality.heldOutSamples;
    return q;
}

policy::SetQuality PolicyRunner::qualityOf(const calib::CalibrationParams& set,
                                           policy::Estimator estimator, std::uint64_t steps) const {
    const calib::FitReport rep =
        m_trained.report(m_opt.spec, set, policy::toString(estimator), 0, steps);
    return setQuality(rep, estimator, m_trained.oldest_unix_s(), m_trained.newest_unix_s());
}

PolicyStatus PolicyRunner::status() const noexcept {
    PolicyStatus s;
    s.mode = m_policy.mode();
    s.activeVersion = m_policy.active().version;
    const auto* c = m_policy.candidate();
    s.candidateVersion = c != nullptr ? c->version : 0;
    s.candidatePending = c != nullptr;
    s.hkStale = m_hkStale;
    const auto& r = m_policy.compareResult();
    s.compareState = r.state;
    s.compareOrbitsDone = r.state == policy::CompareState::WAITING_FOR_NODE ? 0U
                          : r.state == policy::CompareState::RUNNING_B
                              ? r.orbitsPerSet + r.orbitsDone
                          : r.state == policy::CompareState::DONE && !r.aborted ? 2 * r.orbitsPerSet
                                                                                : r.orbitsDone;
    s.compareOrbitsTotal = 2 * r.orbitsPerSet;
    s.lastCommandId = m_policy.lastCommandId();
    s.validationRms_nT = m_policy.validationRms_nT();
    s.conditionNumber = m_obs.known ? m_obs.conditionNumber : std::nan("");
    s.changeDetections = m_policy.changeDetections();
    s.lastChange_unix_s = m_policy.lastChange_unix_s();
    return s;
}

}  // namespace magcal::daemon
