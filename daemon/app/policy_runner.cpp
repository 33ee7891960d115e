// SPDX-License-Identifier: Apache-2.0
#include "app/policy_runner.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>

#include <Eigen/Eigenvalues>

#include "calib/params.hpp"
#include "policy/store_mapping.hpp"
#include "sim/environment.hpp"

namespace magcal::daemon {

namespace {

policy::Mode parseMode(const std::string& m) {
    return m == "manual"   ? policy::Mode::MANUAL
           : m == "frozen" ? policy::Mode::FROZEN
                           : policy::Mode::AUTO;
}

template <std::size_t N>
void copyText(char (&dst)[N], const std::string& src) noexcept {
    const std::size_t n = std::min(src.size(), N - 1);
    std::memcpy(dst, src.data(), n);
    dst[n] = '\0';
}

void toIdl(const calib::ResidualStats& r, magcal_FitStats& out) noexcept {
    out.n = static_cast<std::uint32_t>(r.n);
    out.mean_abs_nT = r.n > 0 ? r.mean_abs_nT : std::nan("");
    out.rms_nT = r.n > 0 ? r.rms_nT : std::nan("");
    out.max_abs_nT = r.n > 0 ? r.max_nT : std::nan("");
}

/// [nT] a direction whose 1σ field effect exceeds this is poorly determined (lib/calib's default).
constexpr double WEAK_SIGMA_NT = 50.0;
/// Trained samples between two observability reports.
constexpr std::uint64_t OBSERVABILITY_EVERY_SAMPLES = 200;

/// RMS from the population mean and standard deviation: E[x²] = mean² + std².
double rmsDeg(const calib::AngleStats& a) noexcept {
    return std::sqrt(a.mean_deg * a.mean_deg + a.std_deg * a.std_deg);
}

}  // namespace

policy::PolicyConfig toPolicyConfig(const Config& cfg) {
    policy::PolicyConfig p;
    p.mode = parseMode(cfg.policy.mode);
    p.bounds.gainMin = cfg.policy.gainMin;
    p.bounds.gainMax = cfg.policy.gainMax;
    p.bounds.offDiagMax = cfg.policy.offDiagMax;
    p.bounds.offsetMax_nT = cfg.policy.offsetMax_nT;
    p.bounds.hkCoeffMax_nT = cfg.policy.hkCoeffMax_nT;
    p.bounds.maxGainChange = cfg.policy.maxGainChange;
    p.bounds.maxOffsetChange_nT = cfg.policy.maxOffsetChange_nT;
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
    for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) {
            p.dcmBodySensor(r, c) = cfg.sensor.dcmBodySensor[static_cast<std::size_t>(3 * r + c)];
        }
    }
    return p;
}

calib::CalibrationParams scenarioFactorySet(const sim::Scenario& sc) {
    calib::CalibrationParams p;
    if (sc.output.onboardCalibration) {
        for (int i = 0; i < 3; ++i) {
            p.matrix(i, i) = sc.output.onboardGain[static_cast<std::size_t>(i)];
            p.offset_nT(i) = -sc.output.onboardBias_nT[static_cast<std::size_t>(i)];
        }
    }
    return p;
}

PolicyRunner::Options PolicyRunner::optionsFrom(const Config& cfg, calib::ModelSpec spec) {
    Options o;
    o.policy = toPolicyConfig(cfg);
    o.sensorId = static_cast<std::uint32_t>(cfg.dds.sensorId);
    o.model = cfg.calibration.model + (spec.hkCount > 0 ? "+hk" : "");
    o.spec = spec;
    for (const auto& name : cfg.calibration.hkChannels) {
        o.hkChannels.push_back(hkChannelFromName(name));
    }
    o.sensorSigma_nT = cfg.field.sigmaSensor_nT;
    return o;
}

calib::CalibrationParams fromIdl(const magcal_ParamSet& s) {
    calib::CalibrationParams p;
    for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) {
            p.matrix(r, c) = s.matrix[3 * r + c];
        }
        p.offset_nT(r) = s.offset_S_nT[r];
    }
    int k = 0;
    for (int t = 0;
         t < static_cast<int>(magcal_HK_MAX_TERMS) && k < static_cast<int>(calib::MAX_HK); ++t) {
        if (s.hk_channel[t] == magcal_HK_CHANNEL_NONE) {
            continue;
        }
        for (int i = 0; i < 3; ++i) {
            p.hk_nT_per_unit(i, k) = s.hk_coeff_S_nT_per_unit[3 * t + i];
        }
        ++k;
    }
    p.hkCount = static_cast<std::uint8_t>(k);
    return p;
}

void toIdl(const calib::CalibrationParams& p, magcal_ModelKind model, magcal_ParamSet& out,
           std::span<const std::uint32_t> hkChannels) {
    out = magcal_ParamSet{};
    out.model = model;
    for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) {
            out.matrix[3 * r + c] = p.matrix(r, c);
        }
        out.offset_S_nT[r] = p.offset_nT(r);
    }
    // Without the configured channel list the terms keep their order, labelled AUX.
    for (int k = 0; k < p.hkCount && k < static_cast<int>(magcal_HK_MAX_TERMS); ++k) {
        const auto ku = static_cast<std::size_t>(k);
        out.hk_channel[k] = ku < hkChannels.size() && hkChannels[ku] != 0
                                ? static_cast<magcal_HkChannel>(hkChannels[ku])
                                : static_cast<magcal_HkChannel>(magcal_HK_CHANNEL_AUX_0 + k);
        for (int i = 0; i < 3; ++i) {
            out.hk_coeff_S_nT_per_unit[3 * k + i] = p.hk_nT_per_unit(i, k);
        }
    }
}

policy::Command fromIdl(const magcal_Command& c) {
    policy::Command pc;
    pc.commandId = c.command_id;
    pc.sensorId = c.sensor_id;
    pc.kind = static_cast<policy::CommandKind>(c.kind);
    pc.mode = static_cast<policy::Mode>(c.mode);
    pc.revertTarget = static_cast<policy::RevertTarget>(c.revert_target);
    pc.targetVersion = c.target_version;
    pc.setA = fromIdl(c.set_a);
    pc.setB = fromIdl(c.set_b);
    pc.compareOrbits = c.compare_orbits;
    pc.issuer.assign(c.issuer, strnlen(c.issuer, sizeof c.issuer));
    return pc;
}

void toIdl(const policy::CommandResult& r, std::uint32_t sensorId, std::int64_t time_unix_ns,
           magcal_CommandAck& out) {
    out = magcal_CommandAck{};
    out.command_id = r.commandId;
    out.sensor_id = sensorId;
    out.kind = static_cast<magcal_CommandKind>(r.kind);
    out.accepted = r.accepted;
    out.reason = static_cast<magcal_AckReason>(r.reason);
    out.param_version = r.paramVersion;
    out.time_unix_ns = time_unix_ns;
    copyText(out.message, r.message);
}

void toIdl(const policy::CompareResult& r, std::uint32_t sensorId, magcal_ModelKind model,
           std::int64_t time_unix_ns, magcal_CompareResult& out) {
    out = magcal_CompareResult{};
    out.sensor_id = sensorId;
    out.command_id = r.commandId;
    out.completed = !r.aborted && r.state == policy::CompareState::DONE;
    const auto leg = [&](const calib::CalibrationParams& set, const policy::CompareFigures& f,
                         double start_s, double end_s, std::uint32_t orbits, magcal_CompareLeg& l) {
        toIdl(set, model, l.param_set);
        l.param_version = 0;  // the sets under test are not stored versions
        l.start_time_unix_ns = static_cast<std::int64_t>(std::llround(start_s * 1e9));
        l.end_time_unix_ns = static_cast<std::int64_t>(std::llround(end_s * 1e9));
        l.orbits = orbits;
        toIdl(f.magnitude, l.magnitude_error);
        l.sun_samples = static_cast<std::uint32_t>(f.sunMag.n);
        l.sun_mag_angle_error_mean_deg = f.sunMag.n > 0 ? f.sunMag.mean_deg : std::nan("");
        l.sun_mag_angle_error_rms_deg = f.sunMag.n > 0 ? rmsDeg(f.sunMag) : std::nan("");
    };
    const std::uint32_t orbitsB = r.state == policy::CompareState::DONE && !r.aborted
                                      ? r.orbitsPerSet
                                      : (r.startB_unix_s > 0 ? r.orbitsDone : 0U);
    const std::uint32_t orbitsA =
        r.startB_unix_s > 0 ? r.orbitsPerSet : (r.startA_unix_s > 0 ? r.orbitsDone : 0U);
    leg(r.setA, r.a, r.startA_unix_s, r.startB_unix_s > 0 ? r.startB_unix_s : r.end_unix_s, orbitsA,
        out.a);
    leg(r.setB, r.b, r.startB_unix_s, r.end_unix_s, orbitsB, out.b);
    out.angle_samples = static_cast<std::uint32_t>(r.angularChange.n);
    out.angle_change_mean_deg = r.angularChange.n > 0 ? r.angularChange.mean_deg : std::nan("");
    out.angle_change_rms_deg = r.angularChange.n > 0 ? rmsDeg(r.angularChange) : std::nan("");
    out.angle_change_max_deg = r.angularChange.n > 0 ? r.angularChange.max_deg : std::nan("");
    out.time_unix_ns = time_unix_ns;
    char msg[magcal_ACK_MESSAGE_CAPACITY];
    if (out.completed) {
        std::snprintf(msg, sizeof msg,
                      "winner %c: A %.1f nT, B %.1f nT mean |error| (same samples)", r.winner,
                      r.a.magnitudeAll.mean_abs_nT, r.b.magnitudeAll.mean_abs_nT);
    } else {
        std::snprintf(msg, sizeof msg, "aborted: no valid adcs/orbit input (%u orbits done)",
                      r.orbitsDone);
    }
    std::memcpy(out.message, msg, sizeof msg);
}

void toIdl(const policy::VersionedSet& v, std::uint32_t sensorId, magcal_ModelKind model,
           magcal_ParamOrigin origin, magcal_CalibrationParams& m,
           std::span<const std::uint32_t> hkChannels) {
    m = magcal_CalibrationParams{};
    m.sensor_id = sensorId;
    m.version = v.version;
    m.parent_version = v.parentVersion;
    m.created_time_unix_ns = static_cast<std::int64_t>(std::llround(v.created_unix_s * 1e9));
    m.activated_time_unix_ns = static_cast<std::int64_t>(std::llround(v.activated_unix_s * 1e9));
    m.origin = origin;
    m.estimator =
        v.origin == policy::Origin::LEARNED ? magcal_ESTIMATOR_SGD : magcal_ESTIMATOR_NONE;
    toIdl(v.params, model, m.param_set, hkChannels);
    for (double& s : m.sigma.matrix) {
        s = std::nan("");
    }
    for (double& s : m.sigma.offset_S_nT) {
        s = std::nan("");
    }
    for (double& s : m.sigma.hk_coeff_S_nT_per_unit) {
        s = std::nan("");
    }
    m.sigma_valid = false;
    m.condition_number = std::nan("");
    m.train.mean_abs_nT = m.train.rms_nT = m.train.max_abs_nT = std::nan("");
    m.validation.mean_abs_nT = m.validation.max_abs_nT = std::nan("");
    m.validation.rms_nT = v.validationRms_nT;
}

// --- SunEphemeris

Eigen::Vector3d SunEphemeris::sunGcrs(double t_unix_s, const Eigen::Vector3d& pos_gcrs_m) noexcept {
    if (std::abs(t_unix_s - m_sunT) > 60.0) {
        m_sun_gcrs_m = sim::sunPositionGcrs_m(t_unix_s);
        m_sunT = t_unix_s;
    }
    return (m_sun_gcrs_m - pos_gcrs_m).normalized();
}

bool SunEphemeris::sunItrs(double t_unix_s, const Eigen::Vector3d& pos_gcrs_m,
                           Eigen::Vector3d& sun_itrs) noexcept {
    const Eigen::Vector3d s = sunGcrs(t_unix_s, pos_gcrs_m);
    auto m = m_frames.gcrsToItrsMatrix(t_unix_s);
    if (!m) {
        return false;
    }
    sun_itrs = *m * s;
    return std::isfinite(sun_itrs.x()) && std::isfinite(sun_itrs.y()) &&
           std::isfinite(sun_itrs.z());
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
      m_lastT(now_unix_s) {}

magcal_ModelKind PolicyRunner::modelKind(calib::ModelKind k) noexcept {
    switch (k) {
        case calib::ModelKind::BIAS:
            return magcal_MODEL_BIAS;
        case calib::ModelKind::SYM:
            return magcal_MODEL_SYM;
        case calib::ModelKind::DIAG:
        default:
            return magcal_MODEL_DIAG;
    }
}

policy::VersionedSet withConfiguredHk(const StoredParameterSet& s,
                                      std::span<const std::uint32_t> channels, std::string* note) {
    policy::VersionedSet v = policy::fromStored(s);
    bool identified = !s.hk.empty();
    for (const auto& t : s.hk) {
        identified = identified && t.channel != 0;
    }
    if (!identified) {
        return v;  // no terms, or stored before sets recorded channels: terms stay in order
    }
    // Term k of the set must multiply configured channel k (SampleInput::hk order).
    calib::CalibrationParams& p = v.params;
    p.hk_nT_per_unit.setZero();
    p.hkCount = static_cast<std::uint8_t>(std::min<std::size_t>(channels.size(), calib::MAX_HK));
    std::size_t matched = 0;
    for (std::size_t k = 0; k < p.hkCount; ++k) {
        for (const auto& t : s.hk) {
            if (t.channel == channels[k]) {
                for (int i = 0; i < 3; ++i) {
                    p.hk_nT_per_unit(i, static_cast<int>(k)) =
                        t.coeff_S_nT_per_unit[static_cast<std::size_t>(i)];
                }
                ++matched;
            }
        }
    }
    bool sameOrder = s.hk.size() == channels.size();
    for (std::size_t k = 0; sameOrder && k < s.hk.size(); ++k) {
        sameOrder = s.hk[k].channel == channels[k];
    }
    if (!sameOrder && note != nullptr) {
        *note += " v" + std::to_string(s.version) + ": " + std::to_string(s.hk.size()) +
                 " stored hk term(s) mapped onto the " + std::to_string(channels.size()) +
                 " configured channel(s) by channel (" + std::to_string(matched) + " kept)";
    }
    return v;
}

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
    for (const auto& c : m_store.commands()) {
        rs.commands.push_back(policy::fromRecord(c));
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
    if (o.train) {
        (void)m_rls.update(pin.obs);
        m_sumRef_nT += pin.obs.refMagnitude_nT;
        ++m_nRef;
        const int k = std::min<int>(pin.obs.hkCount, static_cast<int>(m_opt.hkChannels.size()));
        if (k > 0) {  // Welford, fixed 4×4: no allocation
            Eigen::Vector4d h = Eigen::Vector4d::Zero();
            for (int i = 0; i < std::min(k, 4); ++i) {
                h(i) = pin.obs.hk[static_cast<std::size_t>(i)];
            }
            ++m_hkN;
            const Eigen::Vector4d d = h - m_hkMean;
            m_hkMean += d / static_cast<double>(m_hkN);
            m_hkScatter += d * (h - m_hkMean).transpose();
        }
    }
    if (std::isfinite(in.t_unix_s)) {
        m_lastT = std::max(m_lastT, in.t_unix_s);
    }
    Step st;
    st.paramVersion = o.inUseVersion;
    st.qualityFlags = o.which == policy::InUse::COMPARE_B ? magcal_QUALITY_COMPARE_B : 0U;
    st.heldOut = o.heldOut;
    st.events = o.events > 0;
    return st;
}

void PolicyRunner::onSunVector(const magcal_SunVector& s) noexcept {
    const double n =
        std::sqrt(s.sun_B[0] * s.sun_B[0] + s.sun_B[1] * s.sun_B[1] + s.sun_B[2] * s.sun_B[2]);
    m_sunValid = s.valid && std::isfinite(n) && n > 0.5 && n < 1.5;
    m_sunT = static_cast<double>(s.time_unix_ns) * 1e-9;
    if (m_sunValid) {
        m_sun_B = {s.sun_B[0] / n, s.sun_B[1] / n, s.sun_B[2] / n};
    }
}

magcal_CommandAck PolicyRunner::onCommand(const magcal_Command& cmd, std::int64_t wall_unix_ns,
                                          double mono_s) {
    const policy::Command pc = fromIdl(cmd);
    policy::CommandResult r = m_policy.handle(pc, m_lastT);
    if (!r.duplicate) {
        daemon::CommandRecord rec = policy::toRecord(r);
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
    magcal_CommandAck ack;
    toIdl(r, m_opt.sensorId, wall_unix_ns, ack);
    return ack;
}

void PolicyRunner::persistPolicyState(double mono_s) {
    StateStore::PolicySnapshot snap;
    const auto stored = [&](const policy::VersionedSet& v, const char* why) {
        return policy::toStored(v, m_opt.sensorId, m_opt.model, why, m_opt.hkChannels);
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
        switch (e.kind) {
            case policy::EventKind::ACTIVATED:
            case policy::EventKind::ROLLED_BACK:
                persist = true;
                if (sinks.setActive) {
                    sinks.setActive(e.set.params);
                }
                if (sinks.publishActive) {
                    sinks.publishActive(e.set, static_cast<magcal_ParamOrigin>(e.set.origin));
                }
                (e.kind == policy::EventKind::ROLLED_BACK ? m_log.warning(msg) : m_log.notice(msg));
                m_log.info("active v" + std::to_string(e.set.version) + " (parent v" +
                           std::to_string(e.set.parentVersion) +
                           "): " + calib::formatSet(e.set.params));
                break;
            case policy::EventKind::CANDIDATE:
            case policy::EventKind::CANDIDATE_CLEARED:
            case policy::EventKind::MODE_CHANGED:
                persist = true;
                m_log.notice(msg);
                break;
            case policy::EventKind::ACTIVATION_BLOCKED:
                m_log.info(msg);
                break;
            case policy::EventKind::RESET_ESTIMATOR:
                m_rls = calib::RlsEstimator(m_opt.spec, m_policy.active().params.matrix);
                m_sumRef_nT = 0.0;
                m_nRef = 0;
                m_nRefAtObs = 0;
                m_hkN = 0;
                m_hkMean.setZero();
                m_hkScatter.setZero();
                m_obs = {};
                m_policy.setLearnedObservability(m_obs);
                if (sinks.resetEstimators) {
                    sinks.resetEstimators(m_policy.active().params);
                }
                m_log.notice(msg);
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
            case policy::EventKind::COMPARE_DONE:
            case policy::EventKind::COMPARE_ABORTED: {
                magcal_CompareResult cr;
                toIdl(m_policy.compareResult(), m_opt.sensorId, modelKind(m_opt.spec.kind),
                      wall_unix_ns, cr);
                if (sinks.publishCompare) {
                    sinks.publishCompare(cr);
                }
                const auto& r = m_policy.compareResult();
                char line[256];
                std::snprintf(line, sizeof line,
                              "compare %s: A %.1f nT / %.2f deg, B %.1f nT / %.2f deg (own legs), "
                              "angle change mean %.2f max %.2f deg, winner %c",
                              cr.completed ? "done" : "aborted", r.a.magnitude.mean_abs_nT,
                              r.a.sunMag.mean_deg, r.b.magnitude.mean_abs_nT, r.b.sunMag.mean_deg,
                              r.angularChange.mean_deg, r.angularChange.max_deg, r.winner);
                (cr.completed ? m_log.notice(line) : m_log.warning(line));
                break;
            }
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

calib::Observability gateObservability(const calib::Observability& o, double maxConditionNumber,
                                       double weakSigma_nT) {
    // lib/calib flags a direction weak when its eigenvalue is below λ_max/1e3; the policy's
    // own limit is policy.max_condition_number (default 1e4), so re-apply the ratio with it and
    // keep calib's absolute criterion (σ of the direction above weakSigma_nT).
    calib::Observability g;
    g.conditionNumber = o.conditionNumber;
    g.sigma_nT = o.sigma_nT;
    double sMin = std::numeric_limits<double>::infinity();
    for (double s : o.sigma_nT) {
        if (s > 0.0) {
            sMin = std::min(sMin, s);
        }
    }
    for (const calib::WeakDirection& w : o.weak) {
        const double ratio = (w.sigma_nT / sMin) * (w.sigma_nT / sMin);
        if (std::isfinite(w.sigma_nT) && w.sigma_nT <= weakSigma_nT &&
            ratio <= maxConditionNumber) {
            continue;
        }
        g.weak.push_back(w);
        // "M22 (0.97) + o_y (0.24)": the names before each " (".
        std::size_t pos = 0;
        while (pos < w.description.size()) {
            const std::size_t open = w.description.find(" (", pos);
            if (open == std::string::npos) {
                break;
            }
            const std::string name = w.description.substr(pos, open - pos);
            if (std::find(g.weakParameters.begin(), g.weakParameters.end(), name) ==
                g.weakParameters.end()) {
                g.weakParameters.push_back(name);
            }
            const std::size_t plus = w.description.find(" + ", open);
            pos = plus == std::string::npos ? w.description.size() : plus + 3;
        }
    }
    return g;
}

void addWeakHkTerms(std::size_t channels, std::uint64_t n, const Eigen::Vector4d& mean,
                    const Eigen::Matrix4d& scatter, std::vector<std::string>& weakParameters) {
    const auto c = static_cast<Eigen::Index>(std::min<std::size_t>(channels, 4));
    if (c == 0 || n < 2) {
        return;
    }
    const Eigen::MatrixXd cov = scatter.topLeftCorner(c, c) / static_cast<double>(n);
    // Pseudo-inverse through the eigen-decomposition: a singular covariance (a constant or two
    // proportional channels) gives an infinite (Cov⁻¹)_kk, i.e. no unexplained variation.
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(cov);
    const double lmax = std::max(es.eigenvalues().maxCoeff(), 0.0);
    for (Eigen::Index k = 0; k < c; ++k) {
        const double meanSquare = mean(k) * mean(k) + cov(k, k);
        if (!(meanSquare > 0.0)) {
            continue;  // always zero: no effect, not weak
        }
        double inv = 0.0;  // (Cov⁻¹)_kk
        for (Eigen::Index j = 0; j < c; ++j) {
            const double l = es.eigenvalues()(j);
            const double v = es.eigenvectors()(k, j);
            inv += l > 1e-12 * lmax && l > 0.0 ? v * v / l : (v * v > 1e-24 ? 1e300 : 0.0);
        }
        const double unexplained = inv > 0.0 ? 1.0 / inv : 0.0;
        if (unexplained < 1e-3 * meanSquare) {
            weakParameters.push_back("c" + std::to_string(k));
        }
    }
}

void PolicyRunner::statusTick() {
    // Throttled by trained samples, not by wall time: in an accelerated simulation a 1 Hz status
    // tick would be several orbits apart. A few hundred µs per report (9×9 eigen-decomposition).
    if (m_nRef < 50 || m_nRef < m_nRefAtObs + OBSERVABILITY_EVERY_SAMPLES) {
        return;
    }
    m_nRefAtObs = m_nRef;
    calib::Observability o =
        gateObservability(m_rls.observabilityNow(m_sumRef_nT / static_cast<double>(m_nRef)),
                          m_opt.policy.maxConditionNumber, WEAK_SIGMA_NT);
    addWeakHkTerms(std::min<std::size_t>(m_opt.hkChannels.size(), 4), m_hkN, m_hkMean, m_hkScatter,
                   o.weakParameters);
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

void PolicyRunner::fillStatus(magcal_Status& s) const noexcept {
    s.mode = static_cast<magcal_Mode>(m_policy.mode());
    s.active_param_version = m_policy.active().version;
    const auto* c = m_policy.candidate();
    s.candidate_param_version = c != nullptr ? c->version : 0;
    if (c != nullptr) {
        s.flags |= magcal_STATUS_CANDIDATE_PENDING;
    }
    if (m_hkStale) {
        s.flags |= magcal_STATUS_HK_STALE;
    }
    const auto& r = m_policy.compareResult();
    switch (r.state) {
        case policy::CompareState::IDLE:
            s.compare_state = magcal_COMPARE_IDLE;
            break;
        case policy::CompareState::WAITING_FOR_NODE:  // no IDL value: running A, 0 done
        case policy::CompareState::RUNNING_A:
            s.compare_state = magcal_COMPARE_RUNNING_A;
            break;
        case policy::CompareState::RUNNING_B:
            s.compare_state = magcal_COMPARE_RUNNING_B;
            break;
        case policy::CompareState::DONE:
            s.compare_state = magcal_COMPARE_DONE;
            break;
    }
    s.compare_orbits_done =
        r.state == policy::CompareState::WAITING_FOR_NODE     ? 0U
        : r.state == policy::CompareState::RUNNING_B          ? r.orbitsPerSet + r.orbitsDone
        : r.state == policy::CompareState::DONE && !r.aborted ? 2 * r.orbitsPerSet
                                                              : r.orbitsDone;
    s.compare_orbits_total = 2 * r.orbitsPerSet;
    s.last_command_id = m_policy.lastCommandId();
    s.validation_rms_nT = m_policy.validationRms_nT();
    s.condition_number = m_obs.known ? m_obs.conditionNumber : std::nan("");
}

}  // namespace magcal::daemon
