// SPDX-License-Identifier: Apache-2.0
#include "policy/policy.hpp"

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <limits>

#include <Eigen/Geometry>

#include "calib/params.hpp"

namespace magcal::policy {

namespace {

constexpr double DEG_PER_RAD = 57.295779513082320876798154814105;
constexpr double NaN = std::numeric_limits<double>::quiet_NaN();

void format(Text& out, const char* fmt, ...) __attribute__((format(printf, 2, 3)));
void format(Text& out, const char* fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    std::vsnprintf(out.data(), out.size(), fmt, ap);
    va_end(ap);
}

double angleBetween(const Eigen::Vector3d& a, const Eigen::Vector3d& b) noexcept {
    return std::atan2(a.cross(b).norm(), a.dot(b));
}

double residual(const calib::CalibrationParams& p, const calib::Observation& o) noexcept {
    return calib::apply(p, o).norm() - o.refMagnitude_nT;
}

}  // namespace

const char* toString(Mode m) noexcept {
    switch (m) {
        case Mode::AUTO:
            return "auto";
        case Mode::MANUAL:
            return "manual";
        case Mode::FROZEN:
            return "frozen";
    }
    return "unknown";
}

const char* toString(CommandKind k) noexcept {
    switch (k) {
        case CommandKind::SET_MODE:
            return "set-mode";
        case CommandKind::LOAD:
            return "load";
        case CommandKind::ACTIVATE:
            return "activate";
        case CommandKind::REVERT:
            return "revert";
        case CommandKind::RESET:
            return "reset";
        case CommandKind::COMPARE:
            return "compare";
        case CommandKind::SAVE:
            return "save";
    }
    return "unknown";
}

const char* toString(AckReason r) noexcept {
    switch (r) {
        case AckReason::OK:
            return "OK";
        case AckReason::DUPLICATE:
            return "DUPLICATE";
        case AckReason::BAD_ARGUMENT:
            return "BAD_ARGUMENT";
        case AckReason::OUT_OF_BOUNDS:
            return "OUT_OF_BOUNDS";
        case AckReason::WRONG_MODE:
            return "WRONG_MODE";
        case AckReason::NO_SUCH_SET:
            return "NO_SUCH_SET";
        case AckReason::BUSY:
            return "BUSY";
        case AckReason::UNKNOWN_SENSOR:
            return "UNKNOWN_SENSOR";
        case AckReason::UNSUPPORTED:
            return "UNSUPPORTED";
        case AckReason::INTERNAL:
            return "INTERNAL";
    }
    return "unknown";
}

const char* toString(EventKind k) noexcept {
    switch (k) {
        case EventKind::ACTIVATED:
            return "activated";
        case EventKind::ROLLED_BACK:
            return "rolled-back";
        case EventKind::CANDIDATE:
            return "candidate";
        case EventKind::CANDIDATE_CLEARED:
            return "candidate-cleared";
        case EventKind::ACTIVATION_BLOCKED:
            return "activation-blocked";
        case EventKind::MODE_CHANGED:
            return "mode-changed";
        case EventKind::RESET_ESTIMATOR:
            return "reset-estimator";
        case EventKind::SAVE:
            return "save";
        case EventKind::COMPARE_STARTED:
            return "compare-started";
        case EventKind::COMPARE_PHASE_B:
            return "compare-phase-b";
        case EventKind::COMPARE_DONE:
            return "compare-done";
        case EventKind::COMPARE_ABORTED:
            return "compare-aborted";
        case EventKind::COLD_START:
            return "cold-start";
        case EventKind::CHANGE_DETECTED:
            return "change-detected";
    }
    return "unknown";
}

// ------------------------------------------------------------------------------------------
// Bounds

BoundsCheck checkBounds(const calib::CalibrationParams& set, const Bounds& b,
                        const calib::CalibrationParams* from) noexcept {
    BoundsCheck out;
    auto fail = [&out](const char* name, double value, double bound, bool change,
                       const char* what) {
        out.ok = false;
        out.change = change;
        std::snprintf(out.param.data(), out.param.size(), "%s", name);
        out.value = value;
        out.bound = bound;
        if (!std::isfinite(value)) {
            out.nonFinite = true;
            format(out.message, "%s is not finite", name);
        } else {
            format(out.message, "%s%s=%.9g %s %.9g", change ? "change of " : "", name, value, what,
                   bound);
        }
    };
    static constexpr const char* M_NAMES[9] = {"M11", "M12", "M13", "M21", "M22",
                                               "M23", "M31", "M32", "M33"};
    static constexpr const char* O_NAMES[3] = {"o_x", "o_y", "o_z"};
    static constexpr const char AXES[3] = {'x', 'y', 'z'};
    // Non-finite first, so that a NaN anywhere is BAD_ARGUMENT, not a bound.
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) {
            if (!std::isfinite(set.matrix(i, j))) {
                fail(M_NAMES[3 * i + j], set.matrix(i, j), 0.0, false, "");
                return out;
            }
        }
        if (!std::isfinite(set.offset_nT(i))) {
            fail(O_NAMES[i], set.offset_nT(i), 0.0, false, "");
            return out;
        }
    }
    const int hk = std::min<int>(set.hkCount, static_cast<int>(calib::MAX_HK));
    for (int k = 0; k < hk; ++k) {
        for (int i = 0; i < 3; ++i) {
            if (!std::isfinite(set.hk_nT_per_unit(i, k))) {
                char name[8];
                std::snprintf(name, sizeof name, "c%d_%c", k, AXES[i]);
                fail(name, set.hk_nT_per_unit(i, k), 0.0, false, "");
                return out;
            }
        }
    }
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) {
            const double v = set.matrix(i, j);
            const char* name = M_NAMES[3 * i + j];
            if (i == j) {
                if (v < b.gainMin) {
                    fail(name, v, b.gainMin, false, "below gain_min");
                    return out;
                }
                if (v > b.gainMax) {
                    fail(name, v, b.gainMax, false, "above gain_max");
                    return out;
                }
            } else if (std::abs(v) > b.offDiagMax) {
                fail(name, v, b.offDiagMax, false, "beyond off_diagonal_max +-");
                return out;
            }
        }
        if (std::abs(set.offset_nT(i)) > b.offsetMax_nT) {
            fail(O_NAMES[i], set.offset_nT(i), b.offsetMax_nT, false, "nT beyond offset_max_nT +-");
            return out;
        }
    }
    for (int k = 0; k < hk; ++k) {
        for (int i = 0; i < 3; ++i) {
            if (std::abs(set.hk_nT_per_unit(i, k)) > b.hkCoeffMax_nT) {
                char name[8];
                std::snprintf(name, sizeof name, "c%d_%c", k, AXES[i]);
                fail(name, set.hk_nT_per_unit(i, k), b.hkCoeffMax_nT, false,
                     "beyond hk_coeff_max_nT +-");
                return out;
            }
        }
    }
    if (from != nullptr) {
        for (int i = 0; i < 3; ++i) {
            for (int j = 0; j < 3; ++j) {
                const double d = set.matrix(i, j) - from->matrix(i, j);
                if (std::abs(d) > b.maxGainChange) {
                    fail(M_NAMES[3 * i + j], d, b.maxGainChange, true, "exceeds max_gain_change");
                    return out;
                }
            }
            const double d = set.offset_nT(i) - from->offset_nT(i);
            if (std::abs(d) > b.maxOffsetChange_nT) {
                fail(O_NAMES[i], d, b.maxOffsetChange_nT, true, "nT exceeds max_offset_change_nT");
                return out;
            }
        }
    }
    return out;
}

BoundsCheck checkFirstSetBounds(const calib::CalibrationParams& set, const FirstSetBounds& first,
                                const Bounds& bounds) noexcept {
    // Finiteness, off-diagonal and hk terms as for any set; the gains and offsets only against
    // the first-set bounds below (open here, so that the message names the first-set key).
    Bounds b = bounds;
    b.gainMin = -std::numeric_limits<double>::infinity();
    b.gainMax = std::numeric_limits<double>::infinity();
    b.offsetMax_nT = std::numeric_limits<double>::infinity();
    BoundsCheck out = checkBounds(set, b, nullptr);
    if (!out.ok) {
        return out;
    }
    static constexpr const char* G_NAMES[3] = {"M11", "M22", "M33"};
    static constexpr const char* O_NAMES[3] = {"o_x", "o_y", "o_z"};
    auto fail = [&out](const char* name, double value, double bound, const char* what) {
        out.ok = false;
        std::snprintf(out.param.data(), out.param.size(), "%s", name);
        out.value = value;
        out.bound = bound;
        format(out.message, "%s=%.9g %s %.9g", name, value, what, bound);
    };
    for (int i = 0; i < 3; ++i) {
        const double g = set.matrix(i, i);
        if (g < first.gainMin) {
            fail(G_NAMES[i], g, first.gainMin, "below first_set_gain_min");
            return out;
        }
        if (g > first.gainMax) {
            fail(G_NAMES[i], g, first.gainMax, "above first_set_gain_max");
            return out;
        }
    }
    for (int i = 0; i < 3; ++i) {
        if (std::abs(set.offset_nT(i)) > first.offsetMax_nT) {
            fail(O_NAMES[i], set.offset_nT(i), first.offsetMax_nT,
                 "nT beyond first_set_offset_max_nT +-");
            return out;
        }
    }
    return out;
}

ObservabilitySummary summarise(const calib::Observability& obs) {
    ObservabilitySummary s;
    s.known = true;
    s.conditionNumber = obs.conditionNumber;
    s.weakCount = static_cast<std::uint32_t>(obs.weakParameters.size());
    std::string joined;
    for (const std::string& p : obs.weakParameters) {
        if (!joined.empty()) {
            joined += ',';
        }
        joined += p;
    }
    std::snprintf(s.weakParameters.data(), s.weakParameters.size(), "%s", joined.c_str());
    return s;
}

double referenceSunMagAngle(const std::array<double, 3>& sun_ref,
                            const std::array<double, 3>& field_ref) noexcept {
    return angleBetween(Eigen::Vector3d(sun_ref[0], sun_ref[1], sun_ref[2]),
                        Eigen::Vector3d(field_ref[0], field_ref[1], field_ref[2]));
}

// ------------------------------------------------------------------------------------------
// SetHistory

void SetHistory::pushFront(const VersionedSet& set, std::size_t limit) noexcept {
    const std::size_t cap = std::clamp<std::size_t>(limit, 1, CAPACITY);
    m_head = (m_head + CAPACITY - 1) % CAPACITY;
    m_sets[m_head] = set;
    m_size = std::min(m_size + 1, cap);
}

void SetHistory::popFront() noexcept {
    if (m_size > 0) {
        m_head = (m_head + 1) % CAPACITY;
        --m_size;
    }
}

// ------------------------------------------------------------------------------------------
// Policy

std::deque<VersionedSet> Policy::historyCopy() const {
    std::deque<VersionedSet> out;
    for (std::size_t i = 0; i < m_history.size(); ++i) {
        out.push_back(m_history[i]);
    }
    return out;
}

Policy::Policy(const PolicyConfig& config, const calib::CalibrationParams& factory,
               double now_unix_s)
    : m_cfg(config), m_mode(config.mode), m_lastActiveRms_nT(NaN) {
    m_factory.version = 1;
    m_factory.origin = Origin::FACTORY;
    m_factory.params = factory;
    m_factory.created_unix_s = now_unix_s;
    m_factory.activated_unix_s = now_unix_s;
    m_factory.validationRms_nT = NaN;
    m_active = m_factory;
    m_lastVersion = 1;
}

void Policy::setConfig(const PolicyConfig& config) noexcept {
    const Mode keep = m_mode;
    m_cfg = config;
    m_mode = keep;
}

void Policy::restore(const RestoredState& st) {
    m_active = st.active;
    m_history.clear();
    for (auto it = st.history.rbegin(); it != st.history.rend(); ++it) {  // oldest first
        m_history.pushFront(*it, m_cfg.historyLen);
    }
    m_hasCandidate = st.hasCandidate;
    m_candidate = st.candidate;
    m_hasGround = st.hasGround;
    m_ground = st.ground;
    // A learned candidate waiting while the factory set is active and no ground set exists has
    // no parent to bound its change against: a cold start's first set.
    m_candidateFirstSet = m_hasCandidate && !m_hasGround && m_active.origin == Origin::FACTORY &&
                          m_candidate.origin == Origin::LEARNED;
    std::uint64_t v = std::max({m_lastVersion, st.maxVersionSeen, m_active.version});
    for (const VersionedSet& h : st.history) {
        v = std::max(v, h.version);
    }
    if (m_hasCandidate) {
        v = std::max(v, m_candidate.version);
    }
    if (m_hasGround) {
        v = std::max(v, m_ground.version);
    }
    m_lastVersion = v;
    m_commands = st.commands;
    while (m_commands.size() > m_cfg.commandHistoryLen) {
        m_commands.pop_front();
    }
    if (!m_commands.empty()) {
        m_lastCommandId = m_commands.back().commandId;
    }
    if (st.hasMode) {
        m_mode = st.mode;
    }
    m_window = {};
    m_monitor = {};
}

void Policy::push(EventKind kind, double t, const VersionedSet* set, const char* fmt,
                  ...) noexcept {
    if (m_evCount == m_events.size()) {  // drop the oldest
        m_evHead = (m_evHead + 1) % m_events.size();
        --m_evCount;
        ++m_droppedEvents;
    }
    Event& e = m_events[(m_evHead + m_evCount) % m_events.size()];
    ++m_evCount;
    ++m_eventsThisCall;
    e.kind = kind;
    e.t_unix_s = t;
    e.mode = m_mode;
    if (set != nullptr) {
        e.set = *set;
    } else {
        e.set = m_active;
    }
    va_list ap;
    va_start(ap, fmt);
    std::vsnprintf(e.message.data(), e.message.size(), fmt, ap);
    va_end(ap);
}

bool Policy::popEvent(Event& out) noexcept {
    if (m_evCount == 0) {
        return false;
    }
    out = m_events[m_evHead];
    m_evHead = (m_evHead + 1) % m_events.size();
    --m_evCount;
    return true;
}

const calib::CalibrationParams& Policy::inUse() const noexcept {
    switch (m_compare.state) {
        case CompareState::RUNNING_A:
            return m_compare.setA;
        case CompareState::RUNNING_B:
            return m_compare.setB;
        default:
            return m_active.params;
    }
}

std::uint32_t Policy::rollbackWindow() const noexcept {
    return std::max<std::uint32_t>(
        1, m_cfg.rollbackWindow != 0 ? m_cfg.rollbackWindow : m_cfg.minValidationSamples);
}

void Policy::makeActive(VersionedSet set, double now, EventKind kind, bool watch,
                        const Text& why) noexcept {
    m_history.pushFront(m_active, m_cfg.historyLen);
    const calib::CalibrationParams previous = m_active.params;
    set.activated_unix_s = now;
    m_active = set;
    m_monitor = {};
    if (watch) {
        m_monitor.active = true;
        m_monitor.previous = previous;
        m_monitor.startAccepted = m_accepted;
    }
    m_window.active = false;  // a challenger is judged against the new active set
    m_relearning = false;     // a new active set ends a re-learning after a detected change
    push(kind, now, &m_active, "%s", why.data());
}

SampleOutcome Policy::onSample(const SampleInput& in) noexcept {
    m_eventsThisCall = 0;
    SampleOutcome out;
    const double t = in.obs.t_unix_s;

    bool node = false;
    if (in.orbit.valid && std::isfinite(in.orbit.pos_m[2])) {
        const double z = in.orbit.pos_m[2];
        node = m_havePrevZ && m_prevZ < 0.0 && z >= 0.0;
        m_prevZ = z;
        m_havePrevZ = true;
        m_lastOrbit_s = t;
    }
    compareSample(in, node);

    if (in.accepted) {
        ++m_accepted;
        const std::uint32_t k = std::max<std::uint32_t>(1, m_cfg.holdoutEvery);
        out.heldOut = (m_accepted % k) == 0;
        out.train = !out.heldOut && m_mode != Mode::FROZEN;
        if (out.heldOut) {
            onHeldOut(in);
        }
    }
    out.inUse = &inUse();
    out.inUseVersion = m_active.version;
    out.which = m_compare.state == CompareState::RUNNING_A   ? InUse::COMPARE_A
                : m_compare.state == CompareState::RUNNING_B ? InUse::COMPARE_B
                                                             : InUse::ACTIVE;
    out.events = m_eventsThisCall;
    return out;
}

void Policy::onHeldOut(const SampleInput& in) noexcept {
    const CompareState cs = m_compare.state;
    if (cs == CompareState::WAITING_FOR_NODE || cs == CompareState::RUNNING_A ||
        cs == CompareState::RUNNING_B) {
        return;  // the operator's test owns the output; decisions wait for its end
    }
    if (m_mode == Mode::FROZEN) {
        return;
    }
    const double t = in.obs.t_unix_s;
    const double rA = residual(m_active.params, in.obs);
    if (!std::isfinite(rA)) {
        return;
    }
    if (m_monitor.active) {
        const double rP = residual(m_monitor.previous, in.obs);
        if (!std::isfinite(rP)) {
            return;
        }
        ++m_monitor.n;
        m_monitor.sumSqNew += rA * rA;
        m_monitor.sumSqPrevious += rP * rP;
        if (m_monitor.n >= rollbackWindow()) {
            const double n = static_cast<double>(m_monitor.n);
            const double rmsNew = std::sqrt(m_monitor.sumSqNew / n);
            const double rmsPrev = std::sqrt(m_monitor.sumSqPrevious / n);
            m_lastActiveRms_nT = rmsNew;
            m_monitor.active = false;
            if (rmsNew > (1.0 + m_cfg.rollbackMargin) * rmsPrev && !m_history.empty()) {
                VersionedSet back = m_history.front();
                m_history.popFront();
                const std::uint64_t bad = m_active.version;
                back.parentVersion = back.version;
                back.version = ++m_lastVersion;
                back.validationRms_nT = rmsPrev;
                Text why;
                format(why,
                       "rollback: v%llu held-out rms %.1f nT > (1+%.2f) x %.1f nT of v%llu "
                       "(%u samples)",
                       static_cast<unsigned long long>(bad), rmsNew, m_cfg.rollbackMargin, rmsPrev,
                       static_cast<unsigned long long>(back.parentVersion), m_monitor.n);
                makeActive(back, t, EventKind::ROLLED_BACK, false, why);
                m_lastActiveRms_nT = rmsPrev;
            }
        }
        return;  // no challenger while an activation is on probation
    }
    if (!m_window.active) {
        if (in.learned == nullptr || t < m_windowNotBefore_s) {
            return;
        }
        m_window = {};
        m_window.active = true;
        m_window.challenger = *in.learned;
    }
    const double rC = residual(m_window.challenger, in.obs);
    if (!std::isfinite(rC)) {
        return;
    }
    ++m_window.n;
    m_window.sumSqActive += rA * rA;
    m_window.sumSqChallenger += rC * rC;
    if (m_window.n >= std::max<std::uint32_t>(1, m_cfg.minValidationSamples)) {
        closeWindow(t);
    }
}

void Policy::closeWindow(double t) noexcept {
    const double n = static_cast<double>(m_window.n);
    const double rmsA = std::sqrt(m_window.sumSqActive / n);
    const double rmsC = std::sqrt(m_window.sumSqChallenger / n);
    m_window.active = false;
    m_lastActiveRms_nT = rmsA;
    if (!(rmsC < (1.0 - m_cfg.minImprovement) * rmsA)) {
        return;  // not better: the active set stays, a new window starts
    }
    // Also after a detected change: the change bound is relative to the active set, which is
    // the set in use when the change was detected (re-learning ends at the next activation).
    const BoundsCheck bc = checkBounds(m_window.challenger, m_cfg.bounds, &m_active.params);
    if (!bc.ok) {
        push(EventKind::ACTIVATION_BLOCKED, t, nullptr, "learned set refused: %s",
             bc.message.data());
        return;
    }
    if (m_cfg.requireObservability && !m_obs.known) {
        push(EventKind::ACTIVATION_BLOCKED, t, nullptr,
             "learned set blocked: no observability report yet");
        return;
    }
    if (m_obs.known &&
        (!(m_obs.conditionNumber <= m_cfg.maxConditionNumber) || m_obs.weakCount > 0)) {
        push(EventKind::ACTIVATION_BLOCKED, t, nullptr,
             "learned set blocked: poorly determined [%s] (condition %.3g)",
             m_obs.weakParameters.data(), m_obs.conditionNumber);
        return;
    }
    VersionedSet vs;
    vs.version = ++m_lastVersion;
    vs.parentVersion = m_active.version;
    vs.origin = Origin::LEARNED;
    vs.params = m_window.challenger;
    vs.created_unix_s = t;
    vs.validationRms_nT = rmsC;
    vs.quality = m_window.quality;  // σ and statistics, when the daemon judged the challenger
    vs.quality.heldOutSamples = m_window.n;
    Text why;
    format(why, "validation %.1f nT -> %.1f nT over %u held-out samples", rmsA, rmsC, m_window.n);
    if (m_mode == Mode::AUTO) {
        makeActive(vs, t, EventKind::ACTIVATED, true, why);
    } else {
        m_candidate = vs;
        m_hasCandidate = true;
        m_candidateFirstSet = false;
        push(EventKind::CANDIDATE, t, &m_candidate, "candidate: %s", why.data());
    }
}

bool Policy::offerFirstSet(const calib::CalibrationParams& set, const ObservabilitySummary& obs,
                           double validationRms_nT, double t, const char* why) {
    VersionedSet first;
    first.origin = Origin::LEARNED;
    first.params = set;
    first.created_unix_s = t;
    first.validationRms_nT = validationRms_nT;
    push(EventKind::COLD_START, t, &first, "cold start: %s", why);
    if (m_mode == Mode::FROZEN) {
        push(EventKind::ACTIVATION_BLOCKED, t, nullptr, "first set not used: mode is frozen");
        return false;
    }
    if (comparing()) {
        push(EventKind::ACTIVATION_BLOCKED, t, nullptr,
             "first set not used: a comparison is running");
        return false;
    }
    const BoundsCheck bc = checkFirstSetBounds(set, m_cfg.firstSet, m_cfg.bounds);
    if (!bc.ok) {
        push(EventKind::ACTIVATION_BLOCKED, t, nullptr, "first set refused: %s", bc.message.data());
        return false;
    }
    if (!obs.known || !(obs.conditionNumber <= m_cfg.maxConditionNumber) || obs.weakCount > 0) {
        push(EventKind::ACTIVATION_BLOCKED, t, nullptr,
             "first set blocked: poorly determined [%s] (condition %.3g)",
             obs.weakParameters.data(), obs.conditionNumber);
        return false;
    }
    first.version = ++m_lastVersion;
    first.parentVersion = m_active.version;
    Text text;
    format(text, "cold start: %s", why);
    if (m_mode == Mode::AUTO) {
        // Watched like any activation: a first set worse than the factory set on held-out
        // samples is rolled back.
        makeActive(first, t, EventKind::ACTIVATED, true, text);
    } else {
        m_candidate = first;
        m_hasCandidate = true;
        m_candidateFirstSet = true;
        push(EventKind::CANDIDATE, t, &m_candidate, "candidate: %s", text.data());
    }
    return true;
}

void Policy::onChangeDetected(const calib::ChangeEvent& ev) noexcept {
    if (!ev || comparing()) {
        return;  // the operator's test owns the output; its sets are not the active one
    }
    const double t = ev.t_unix_s;
    ++m_changeCount;
    m_lastChange_s = t;
    m_lastChangeOnset_s = ev.onset_unix_s;
    if (m_mode == Mode::AUTO) {
        m_relearning = true;
        m_window = {};
        m_monitor = {};
        m_windowNotBefore_s = t + std::max(0.0, m_cfg.changeSettle_s);
    }
    push(EventKind::CHANGE_DETECTED, t, nullptr,
         "change %llu (%s, cusum %.1f > %.1f, onset %.0f s before): %s",
         static_cast<unsigned long long>(m_changeCount), calib::toString(ev.kind), ev.statistic,
         ev.threshold, t - ev.onset_unix_s, m_mode == Mode::AUTO ? "re-learning" : "reported only");
}

void Policy::compareSample(const SampleInput& in, bool node) noexcept {
    CompareResult& c = m_compare;
    const double t = in.obs.t_unix_s;
    if (c.state != CompareState::WAITING_FOR_NODE && c.state != CompareState::RUNNING_A &&
        c.state != CompareState::RUNNING_B) {
        return;
    }
    if (!node && std::isfinite(t) && t - m_lastOrbit_s > m_cfg.compareOrbitTimeout_s) {
        finishCompare(t, CompareState::DONE);
        c.aborted = true;
        push(EventKind::COMPARE_ABORTED, t, nullptr, "compare aborted: no orbit input for %.0f s",
             t - m_lastOrbit_s);
        return;
    }
    if (node) {
        if (c.state == CompareState::WAITING_FOR_NODE) {
            c.state = CompareState::RUNNING_A;
            c.orbitsDone = 0;
            c.startA_unix_s = t;
            push(EventKind::COMPARE_STARTED, t, nullptr, "compare: set A for %u orbits",
                 c.orbitsPerSet);
        } else if (++c.orbitsDone >= c.orbitsPerSet) {
            if (c.state == CompareState::RUNNING_A) {
                c.state = CompareState::RUNNING_B;
                c.orbitsDone = 0;
                c.startB_unix_s = t;
                push(EventKind::COMPARE_PHASE_B, t, nullptr, "compare: set B for %u orbits",
                     c.orbitsPerSet);
            } else {
                finishCompare(t, CompareState::DONE);
                return;
            }
        }
    }
    if (!in.accepted || c.state == CompareState::WAITING_FOR_NODE) {
        return;
    }
    const bool phaseA = c.state == CompareState::RUNNING_A;
    const Eigen::Vector3d vA = calib::apply(c.setA, in.obs);
    const Eigen::Vector3d vB = calib::apply(c.setB, in.obs);
    auto addMag = [](Acc& a, double r) {
        ++a.n;
        a.sum += r;
        a.sumAbs += std::abs(r);
        a.sumSq += r * r;
        a.mx = std::max(a.mx, std::abs(r));
    };
    auto addAngle = [](Acc& a, double deg) {
        ++a.n;
        a.sum += deg;
        a.sumSq += deg * deg;
        a.mx = std::max(a.mx, deg);
    };
    const double rA = vA.norm() - in.obs.refMagnitude_nT;
    const double rB = vB.norm() - in.obs.refMagnitude_nT;
    addMag(m_cmpMag[phaseA ? 0 : 1], phaseA ? rA : rB);
    addMag(m_cmpMag[2], rA);
    addMag(m_cmpMag[3], rB);
    if (vA.norm() > 0.0 && vB.norm() > 0.0 && vA.allFinite() && vB.allFinite()) {
        addAngle(m_cmpAngle, angleBetween(vA, vB) * DEG_PER_RAD);
    }
    if (in.sun.valid) {
        const Eigen::Vector3d sunB(in.sun.sun_B[0], in.sun.sun_B[1], in.sun.sun_B[2]);
        const Eigen::Vector3d sunS = m_cfg.dcmBodySensor.transpose() * sunB;
        const double ref = in.sun.refSunMagAngle_rad;
        if (sunS.norm() > 0.0 && sunS.allFinite() && std::isfinite(ref)) {
            auto err = [&](const Eigen::Vector3d& v, Acc& own, Acc& all, bool isOwn) {
                if (v.norm() > 0.0 && v.allFinite()) {
                    const double e = std::abs(angleBetween(sunS, v) - ref) * DEG_PER_RAD;
                    if (isOwn) {
                        addAngle(own, e);
                    }
                    addAngle(all, e);
                }
            };
            err(vA, m_cmpSun[0], m_cmpSun[2], phaseA);
            err(vB, m_cmpSun[1], m_cmpSun[3], !phaseA);
        }
    }
}

void Policy::finishCompare(double t, CompareState endState) noexcept {
    CompareResult& c = m_compare;
    auto mag = [](const Acc& a) {
        calib::ResidualStats s;
        s.n = a.n;
        if (a.n > 0) {
            const double n = static_cast<double>(a.n);
            s.mean_nT = a.sum / n;
            s.mean_abs_nT = a.sumAbs / n;
            s.rms_nT = std::sqrt(a.sumSq / n);
            s.max_nT = a.mx;
        }
        return s;
    };
    auto ang = [](const Acc& a) {
        calib::AngleStats s;
        s.n = a.n;
        if (a.n > 0) {
            const double n = static_cast<double>(a.n);
            s.mean_deg = a.sum / n;
            s.max_deg = a.mx;
            s.std_deg = std::sqrt(std::max(0.0, a.sumSq / n - s.mean_deg * s.mean_deg));
        }
        return s;
    };
    c.a.magnitude = mag(m_cmpMag[0]);
    c.b.magnitude = mag(m_cmpMag[1]);
    c.a.magnitudeAll = mag(m_cmpMag[2]);
    c.b.magnitudeAll = mag(m_cmpMag[3]);
    c.a.sunMag = ang(m_cmpSun[0]);
    c.b.sunMag = ang(m_cmpSun[1]);
    c.a.sunMagAll = ang(m_cmpSun[2]);
    c.b.sunMagAll = ang(m_cmpSun[3]);
    c.angularChange = ang(m_cmpAngle);
    c.end_unix_s = t;
    c.state = endState;
    if (c.a.magnitudeAll.n > 0) {
        c.winner = c.b.magnitudeAll.mean_abs_nT < c.a.magnitudeAll.mean_abs_nT ? 'B' : 'A';
    }
    m_window.active = false;
    push(EventKind::COMPARE_DONE, t, nullptr,
         "compare: A %.1f nT, B %.1f nT mean |error|; angle change mean %.2f max %.2f deg; "
         "winner %c",
         c.a.magnitude.mean_abs_nT, c.b.magnitude.mean_abs_nT, c.angularChange.mean_deg,
         c.angularChange.max_deg, c.winner);
}

}  // namespace magcal::policy
