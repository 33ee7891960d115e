// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file store_mapping.hpp
/// @brief Conversions between the policy's values and the state store's records
/// (daemon/app/state_store.hpp), for the daemon's event handler and for `Policy::restore`.
/// Header-only on the store's plain structs: no link dependency on magcal_daemon_core.
/// Control path only (allocates).
///
/// Every VersionedSet field is persisted (parentVersion and created_unix_s since state format 2;
/// a format-1 set reads back with parentVersion 0 and created = activated). The hk channel of
/// each term is the daemon's choice, passed in.

#include <algorithm>
#include <cstdint>
#include <span>
#include <string>

#include "app/state_store.hpp"
#include "policy/policy.hpp"

namespace magcal::policy {

/// VersionedSet -> the state store's set. `model` is "bias" | "diag" | "sym" (+hk); hkChannels[k]
/// is the idl HkChannel of hk column k (missing entries: 0 = HK_CHANNEL_NONE).
inline daemon::StoredParameterSet toStored(const VersionedSet& v, std::uint32_t sensorId,
                                           std::string model, std::string reason,
                                           std::span<const std::uint32_t> hkChannels = {}) {
    daemon::StoredParameterSet s;
    s.version = v.version;
    s.sensorId = sensorId;
    s.model = std::move(model);
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) {
            s.matrix[static_cast<std::size_t>(3 * i + j)] = v.params.matrix(i, j);
        }
        s.offset_S_nT[static_cast<std::size_t>(i)] = v.params.offset_nT(i);
    }
    for (int k = 0; k < v.params.hkCount; ++k) {
        daemon::HkTerm t;
        t.channel = static_cast<std::size_t>(k) < hkChannels.size()
                        ? hkChannels[static_cast<std::size_t>(k)]
                        : 0U;
        for (int i = 0; i < 3; ++i) {
            t.coeff_S_nT_per_unit[static_cast<std::size_t>(i)] = v.params.hk_nT_per_unit(i, k);
        }
        s.hk.push_back(t);
    }
    s.origin = static_cast<daemon::ParamOrigin>(static_cast<std::uint8_t>(v.origin));
    s.reason = std::move(reason);
    s.activated_unix_s = v.activated_unix_s != 0.0 ? v.activated_unix_s : v.created_unix_s;
    s.validationRms_nT = v.validationRms_nT;
    s.parentVersion = v.parentVersion;
    s.created_unix_s = v.created_unix_s;
    return s;
}

/// The state store's set -> VersionedSet (hk terms in stored order; at most calib::MAX_HK).
inline VersionedSet fromStored(const daemon::StoredParameterSet& s) {
    VersionedSet v;
    v.version = s.version;
    v.origin = static_cast<Origin>(static_cast<std::uint32_t>(s.origin));
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) {
            v.params.matrix(i, j) = s.matrix[static_cast<std::size_t>(3 * i + j)];
        }
        v.params.offset_nT(i) = s.offset_S_nT[static_cast<std::size_t>(i)];
    }
    const std::size_t n = std::min<std::size_t>(s.hk.size(), calib::MAX_HK);
    for (std::size_t k = 0; k < n; ++k) {
        for (int i = 0; i < 3; ++i) {
            v.params.hk_nT_per_unit(i, static_cast<int>(k)) =
                s.hk[k].coeff_S_nT_per_unit[static_cast<std::size_t>(i)];
        }
    }
    v.params.hkCount = static_cast<std::uint8_t>(n);
    v.activated_unix_s = s.activated_unix_s;
    v.created_unix_s = s.created_unix_s != 0.0 ? s.created_unix_s : s.activated_unix_s;
    v.validationRms_nT = s.validationRms_nT;
    v.parentVersion = s.parentVersion;
    return v;
}

/// CommandResult -> the record for StateStore::recordCommand (reasonCode = the first outcome).
inline daemon::CommandRecord toRecord(const CommandResult& r) {
    daemon::CommandRecord c;
    c.commandId = r.commandId;
    c.kind = toString(r.kind);
    c.accepted = r.accepted;
    c.reasonCode = static_cast<std::uint32_t>(r.originalReason);
    c.message = r.message;
    c.paramVersion = r.paramVersion;
    c.time_unix_s = r.time_unix_s;
    return c;
}

/// A stored command record -> CommandResult (for RestoredState::commands). An unknown kind
/// string keeps CommandKind::SAVE; only id, outcome, message and version matter for a repeat.
inline CommandResult fromRecord(const daemon::CommandRecord& c) {
    CommandResult r;
    r.commandId = c.commandId;
    for (std::uint32_t k = 0; k <= static_cast<std::uint32_t>(CommandKind::SAVE); ++k) {
        if (c.kind == toString(static_cast<CommandKind>(k))) {
            r.kind = static_cast<CommandKind>(k);
        }
    }
    r.accepted = c.accepted;
    r.reason = static_cast<AckReason>(c.reasonCode);
    r.originalReason = r.reason;
    r.message = c.message;
    r.paramVersion = c.paramVersion;
    r.time_unix_s = c.time_unix_s;
    return r;
}

}  // namespace magcal::policy
