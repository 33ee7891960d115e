// SPDX-License-Identifier: Apache-2.0
// Policy's operator commands (policy.hpp "Commands"): idempotency by command id, the checks
// every command passes, and each command's effect.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>

#include "policy/policy.hpp"

namespace magcal::policy {

namespace {

constexpr double NaN = std::numeric_limits<double>::quiet_NaN();

CommandResult rejected(CommandResult r, AckReason why, std::string msg) {
    r.accepted = false;
    r.reason = why;
    r.message = std::move(msg);
    return r;
}

CommandResult accepted(CommandResult r, std::string msg) {
    r.accepted = true;
    r.reason = AckReason::OK;
    r.message = std::move(msg);
    return r;
}

/// A set that fails its bounds: BAD_ARGUMENT for a NaN/inf entry, else OUT_OF_BOUNDS.
CommandResult outOfBounds(CommandResult r, const BoundsCheck& bc, const char* prefix) {
    return rejected(std::move(r), bc.nonFinite ? AckReason::BAD_ARGUMENT : AckReason::OUT_OF_BOUNDS,
                    std::string(prefix) + bc.message.data());
}

const char* modelName(std::uint32_t idlModel) {
    switch (idlModel) {
        case 0:
            return "MODEL_UNKNOWN";
        case 1:
            return "bias";
        case 2:
            return "diag";
        case 3:
            return "sym";
        default:
            return "an unknown model";
    }
}

/// A ground set's declaration against the daemon's model and hk channels ("" = fits). A set
/// this daemon cannot represent would be activated as something else: a sym daemon applying an
/// antisymmetric M, or a coefficient scaling another channel's regressor.
std::string declarationProblem(const calib::CalibrationParams& set, const SetDeclaration& d,
                               const PolicyConfig& cfg) {
    if (!d.declared || cfg.modelKind == 0) {
        return {};
    }
    if (d.model == 0 || d.model > 3) {
        return std::string("model is ") + modelName(d.model) + " (" + std::to_string(d.model) +
               "), not bias, diag or sym";
    }
    if (d.model > cfg.modelKind) {
        return std::string("a ") + modelName(d.model) + " set cannot run on this " +
               modelName(cfg.modelKind) + " daemon (calibration.model)";
    }
    const auto& m = set.matrix;
    if (cfg.modelKind == 3) {
        for (int r = 0; r < 3; ++r) {
            for (int c = r + 1; c < 3; ++c) {
                if (std::abs(m(r, c) - m(c, r)) > 1e-9 * std::max(1.0, std::abs(m(r, c)))) {
                    char msg[96];
                    std::snprintf(msg, sizeof msg, "M%d%d=%.6g but M%d%d=%.6g: not symmetric (sym)",
                                  r + 1, c + 1, m(r, c), c + 1, r + 1, m(c, r));
                    return msg;
                }
            }
        }
    }
    if (d.model == 2) {
        for (int r = 0; r < 3; ++r) {
            for (int c = 0; c < 3; ++c) {
                if (r != c && m(r, c) != 0.0) {
                    char msg[96];
                    std::snprintf(msg, sizeof msg, "M%d%d=%.6g off the diagonal of a diag set",
                                  r + 1, c + 1, m(r, c));
                    return msg;
                }
            }
        }
    }
    std::size_t k = 0;
    for (std::size_t t = 0; t < d.hkChannels.size(); ++t) {
        const std::uint32_t ch = d.hkChannels[t];
        if (ch == 0) {
            continue;
        }
        if (k >= cfg.hkChannels.size() || cfg.hkChannels[k] != ch) {
            std::string conf;
            for (const auto c : cfg.hkChannels) {
                conf += (conf.empty() ? "" : ",") + std::to_string(c);
            }
            return "hk term " + std::to_string(t) + " names channel " + std::to_string(ch) +
                   ", not the configured term " + std::to_string(k) +
                   " (hk_channels: " + (conf.empty() ? "none" : conf) + ")";
        }
        ++k;
    }
    return {};
}

}  // namespace

CommandResult Policy::handle(const Command& cmd, double now) {
    m_eventsThisCall = 0;
    if (cmd.commandId != 0) {
        for (const CommandResult& r : m_commands) {
            if (r.commandId == cmd.commandId) {
                CommandResult dup = r;
                dup.originalReason = r.reason;
                dup.reason = AckReason::DUPLICATE;
                dup.duplicate = true;
                dup.time_unix_s = now;
                return dup;
            }
        }
    }
    CommandResult res = execute(cmd, now);
    res.commandId = cmd.commandId;
    res.kind = cmd.kind;
    res.time_unix_s = now;
    res.originalReason = res.reason;
    if (res.message.size() >= std::tuple_size_v<Text>) {
        res.message.resize(std::tuple_size_v<Text> - 1);
    }
    if (cmd.commandId != 0) {
        m_commands.push_back(res);
        while (m_commands.size() > m_cfg.commandHistoryLen) {
            m_commands.pop_front();
        }
        m_lastCommandId = cmd.commandId;
    }
    return res;
}

bool Policy::comparing() const noexcept {
    return m_compare.state == CompareState::WAITING_FOR_NODE ||
           m_compare.state == CompareState::RUNNING_A || m_compare.state == CompareState::RUNNING_B;
}

CommandResult Policy::execute(const Command& cmd, double now) {
    CommandResult r;
    r.paramVersion = m_active.version;
    if (cmd.commandId == 0) {
        return rejected(r, AckReason::BAD_ARGUMENT, "command_id 0 is not allowed");
    }
    if (cmd.sensorId != m_cfg.sensorId) {
        return rejected(r, AckReason::UNKNOWN_SENSOR,
                        "sensor_id " + std::to_string(cmd.sensorId) + " is not served here (" +
                            std::to_string(m_cfg.sensorId) + ")");
    }
    switch (cmd.kind) {
        case CommandKind::SET_MODE: {
            if (static_cast<std::uint32_t>(cmd.mode) > 2) {
                return rejected(
                    r, AckReason::BAD_ARGUMENT,
                    "unknown mode " + std::to_string(static_cast<std::uint32_t>(cmd.mode)));
            }
            m_mode = cmd.mode;
            m_window.active = false;
            if (m_mode == Mode::FROZEN) {
                m_monitor.active = false;  // frozen: the active set is fixed, no rollback
            }
            push(EventKind::MODE_CHANGED, now, nullptr, "mode %s", toString(m_mode));
            return accepted(r, std::string("mode ") + toString(m_mode));
        }
        case CommandKind::LOAD: {
            if (auto why = declarationProblem(cmd.setA, cmd.declA, m_cfg); !why.empty()) {
                return rejected(r, AckReason::BAD_ARGUMENT, "load refused: " + why);
            }
            const BoundsCheck bc = checkBounds(cmd.setA, m_cfg.bounds, nullptr);
            if (!bc.ok) {
                return outOfBounds(r, bc, "load refused: ");
            }
            VersionedSet vs;
            vs.version = ++m_lastVersion;
            vs.parentVersion = m_active.version;
            vs.origin = Origin::GROUND;
            vs.params = cmd.setA;
            vs.created_unix_s = now;
            vs.validationRms_nT = NaN;
            m_ground = vs;
            m_hasGround = true;
            m_candidate = vs;
            m_hasCandidate = true;
            m_candidateFirstSet = false;
            push(EventKind::CANDIDATE, now, &m_candidate, "ground set v%llu stored as candidate",
                 static_cast<unsigned long long>(vs.version));
            r.paramVersion = vs.version;
            return accepted(r, "ground set stored as candidate v" + std::to_string(vs.version));
        }
        case CommandKind::ACTIVATE:
            return activateCandidate(cmd, now, r);
        case CommandKind::REVERT:
            return revert(cmd, now, r);
        case CommandKind::RESET: {
            m_window.active = false;
            push(EventKind::RESET_ESTIMATOR, now, nullptr, "restart the estimators from v%llu",
                 static_cast<unsigned long long>(m_active.version));
            return accepted(r, "estimators restart from v" + std::to_string(m_active.version));
        }
        case CommandKind::COMPARE:
            return armCompare(cmd, now, r);
        case CommandKind::SAVE: {
            push(EventKind::SAVE, now, nullptr, "save requested");
            return accepted(r, "save v" + std::to_string(m_active.version));
        }
    }
    return rejected(r, AckReason::BAD_ARGUMENT,
                    "unknown command kind " + std::to_string(static_cast<std::uint32_t>(cmd.kind)));
}

CommandResult Policy::activateCandidate(const Command& cmd, double now, CommandResult r) {
    if (m_mode == Mode::FROZEN) {
        return rejected(r, AckReason::WRONG_MODE, "activate refused: mode is frozen");
    }
    if (comparing()) {
        return rejected(r, AckReason::BUSY, "activate refused: a comparison is running");
    }
    if (!m_hasCandidate || (cmd.targetVersion != 0 && cmd.targetVersion != m_candidate.version)) {
        return rejected(r, AckReason::NO_SUCH_SET,
                        m_hasCandidate
                            ? "no candidate v" + std::to_string(cmd.targetVersion) +
                                  " (candidate is v" + std::to_string(m_candidate.version) + ")"
                            : std::string("no candidate to activate"));
    }
    // A first set (cold start) has no parent: absolute first-set bounds, no change bound.
    const BoundsCheck bc =
        m_candidateFirstSet ? checkFirstSetBounds(m_candidate.params, m_cfg.firstSet, m_cfg.bounds)
                            : checkBounds(m_candidate.params, m_cfg.bounds, &m_active.params);
    if (!bc.ok) {
        return outOfBounds(r, bc, "activate refused: ");
    }
    m_candidateFirstSet = false;
    VersionedSet vs = m_candidate;
    vs.parentVersion = m_candidate.version;
    vs.version = ++m_lastVersion;
    m_hasCandidate = false;
    Text why;
    std::snprintf(why.data(), why.size(), "activated candidate v%llu (command)",
                  static_cast<unsigned long long>(vs.parentVersion));
    makeActive(vs, now, EventKind::ACTIVATED, true, why);
    push(EventKind::CANDIDATE_CLEARED, now, nullptr, "candidate activated");
    r.paramVersion = m_active.version;
    return accepted(r, "active v" + std::to_string(m_active.version) + " (candidate v" +
                           std::to_string(vs.parentVersion) + ")");
}

CommandResult Policy::revert(const Command& cmd, double now, CommandResult r) {
    if (comparing()) {
        return rejected(r, AckReason::BUSY, "revert refused: a comparison is running");
    }
    VersionedSet target;
    const char* name = "";
    switch (cmd.revertTarget) {
        case RevertTarget::PREVIOUS:
            if (m_history.empty()) {
                return rejected(r, AckReason::NO_SUCH_SET, "no previous set");
            }
            target = m_history.front();
            m_history.popFront();
            name = "previous";
            break;
        case RevertTarget::GROUND:
            if (!m_hasGround) {
                return rejected(r, AckReason::NO_SUCH_SET, "no ground set was loaded");
            }
            target = m_ground;
            name = "ground";
            break;
        case RevertTarget::FACTORY:
            target = m_factory;
            name = "factory";
            break;
        default:
            return rejected(r, AckReason::BAD_ARGUMENT,
                            "unknown revert target " +
                                std::to_string(static_cast<std::uint32_t>(cmd.revertTarget)));
    }
    target.parentVersion = target.version;
    target.version = ++m_lastVersion;
    Text why;
    std::snprintf(why.data(), why.size(), "revert %s: v%llu again", name,
                  static_cast<unsigned long long>(target.parentVersion));
    makeActive(target, now, EventKind::ACTIVATED, false, why);
    r.paramVersion = m_active.version;
    return accepted(r, std::string("reverted to ") + name + " v" +
                           std::to_string(target.parentVersion) + " as v" +
                           std::to_string(m_active.version));
}

CommandResult Policy::armCompare(const Command& cmd, double now, CommandResult r) {
    if (comparing()) {
        return rejected(r, AckReason::BUSY, "a comparison is already running");
    }
    if (cmd.compareOrbits == 0 || cmd.compareOrbits > m_cfg.maxCompareOrbits) {
        return rejected(r, AckReason::BAD_ARGUMENT,
                        "orbits " + std::to_string(cmd.compareOrbits) + " outside 1.." +
                            std::to_string(m_cfg.maxCompareOrbits));
    }
    if (auto why = declarationProblem(cmd.setA, cmd.declA, m_cfg); !why.empty()) {
        return rejected(r, AckReason::BAD_ARGUMENT, "set A: " + why);
    }
    if (auto why = declarationProblem(cmd.setB, cmd.declB, m_cfg); !why.empty()) {
        return rejected(r, AckReason::BAD_ARGUMENT, "set B: " + why);
    }
    if (const BoundsCheck a = checkBounds(cmd.setA, m_cfg.bounds); !a.ok) {
        return outOfBounds(r, a, "set A: ");
    }
    if (const BoundsCheck b = checkBounds(cmd.setB, m_cfg.bounds); !b.ok) {
        return outOfBounds(r, b, "set B: ");
    }
    m_compare = {};
    m_compare.commandId = cmd.commandId;
    m_compare.state = CompareState::WAITING_FOR_NODE;
    m_compare.orbitsPerSet = cmd.compareOrbits;
    m_compare.setA = cmd.setA;
    m_compare.setB = cmd.setB;
    m_cmpMag = {};
    m_cmpSun = {};
    m_cmpAngle = {};
    m_lastOrbit_s = now;
    m_window.active = false;
    return accepted(r, "compare armed: " + std::to_string(cmd.compareOrbits) +
                           " orbits each from the next ascending node");
}

}  // namespace magcal::policy
