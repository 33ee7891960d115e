// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file store_mapping.hpp
/// @brief Conversions between the policy's values and the state store's records
/// (state_store.hpp), for PolicyRunner's restore and event handling and for the controller's
/// checkpoints. The inline mappings work on the store's plain structs only (no link
/// dependency); withConfiguredHk is in store_mapping.cpp. Control path only (allocates).
///
/// Every VersionedSet field is persisted (a state-format-1 set has no parentVersion and
/// created_unix_s: it reads back with parentVersion 0 and created = activated; a format-1 or -2
/// set has no quality: it reads back with quality unknown). The hk channel of
/// each term is the daemon's choice, passed in.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <optional>
#include <span>
#include <string>

#include "app/state_store.hpp"
#include "policy/policy.hpp"

namespace magcal::daemon {

/// policy::SetQuality -> the store's plain quality block; none when nothing is known about it
/// (no estimator, no σ, no counts: a factory or ground set).
inline std::optional<StoredQuality> toStoredQuality(const policy::SetQuality& q) {
    if (!q.known && q.estimator == policy::Estimator::NONE && q.steps == 0 && q.epochs == 0 &&
        q.heldOutSamples == 0) {
        return std::nullopt;
    }
    const auto stats = [](const calib::ResidualStats& r) {
        return StoredResidualStats{r.n, r.mean_nT, r.mean_abs_nT, r.rms_nT, r.max_nT};
    };
    StoredQuality s;
    s.known = q.known;
    s.estimator = static_cast<std::uint8_t>(q.estimator);
    s.modelKind = static_cast<std::uint8_t>(q.spec.kind);
    s.hkCount = q.spec.hkCount;
    if (q.known) {
        const auto p = static_cast<Eigen::Index>(calib::paramCount(q.spec));
        for (Eigen::Index i = 0; i < p; ++i) {
            s.sigma.push_back(i < q.sigma.size() ? q.sigma(i) : std::nan(""));
            s.weakestDirection.push_back(i < q.weakestDirection.size() ? q.weakestDirection(i)
                                                                       : 0.0);
            for (Eigen::Index j = 0; j < p; ++j) {
                s.covariance.push_back(i < q.covariance.rows() && j < q.covariance.cols()
                                           ? q.covariance(i, j)
                                           : std::nan(""));
            }
        }
    }
    s.undetermined = q.undetermined;
    s.conditionNumber = q.conditionNumber;
    s.sigmaInflation = q.sigmaInflation;
    s.train = stats(q.train);
    s.val = stats(q.val);
    s.trainStart_unix_s = q.trainStart_unix_s;
    s.trainEnd_unix_s = q.trainEnd_unix_s;
    s.steps = q.steps;
    s.epochs = q.epochs;
    s.heldOutSamples = q.heldOutSamples;
    return s;
}

/// The store's quality block -> policy::SetQuality (validated on restore by
/// validateStoredQuality; a block whose vectors do not fit its model stays unknown here too).
inline policy::SetQuality fromStoredQuality(const std::optional<StoredQuality>& stored) {
    policy::SetQuality q;
    if (!stored) {
        return q;
    }
    const StoredQuality& s = *stored;
    const auto stats = [](const StoredResidualStats& r) {
        calib::ResidualStats out;
        out.n = static_cast<std::size_t>(r.n);
        out.mean_nT = r.mean_nT;
        out.mean_abs_nT = r.meanAbs_nT;
        out.rms_nT = r.rms_nT;
        out.max_nT = r.max_nT;
        return out;
    };
    q.estimator = s.estimator <= static_cast<std::uint8_t>(policy::Estimator::EKF)
                      ? static_cast<policy::Estimator>(s.estimator)
                      : policy::Estimator::NONE;
    q.spec.kind = s.modelKind <= static_cast<std::uint8_t>(calib::ModelKind::SYM)
                      ? static_cast<calib::ModelKind>(s.modelKind)
                      : calib::ModelKind::DIAG;
    q.spec.hkCount = static_cast<std::uint8_t>(std::min<std::size_t>(s.hkCount, calib::MAX_HK));
    const auto p = static_cast<std::size_t>(calib::paramCount(q.spec));
    q.known = s.known && s.sigma.size() == p && s.weakestDirection.size() == p &&
              s.covariance.size() == p * p;
    if (q.known) {
        const auto n = static_cast<Eigen::Index>(p);
        q.sigma = Eigen::Map<const Eigen::VectorXd>(s.sigma.data(), n);
        q.weakestDirection = Eigen::Map<const Eigen::VectorXd>(s.weakestDirection.data(), n);
        q.covariance = Eigen::Map<
            const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
            s.covariance.data(), n, n);
    }
    q.undetermined = s.undetermined;
    q.conditionNumber = s.conditionNumber;
    q.sigmaInflation = s.sigmaInflation;
    q.train = stats(s.train);
    q.val = stats(s.val);
    q.trainStart_unix_s = s.trainStart_unix_s;
    q.trainEnd_unix_s = s.trainEnd_unix_s;
    q.steps = s.steps;
    q.epochs = s.epochs;
    q.heldOutSamples = s.heldOutSamples;
    return q;
}

/// VersionedSet -> the state store's set. `model` is "bias" | "diag" | "sym" (+hk); hkChannels[k]
/// is the idl HkChannel of hk column k (missing entries: 0 = HK_CHANNEL_NONE).
inline StoredParameterSet toStored(const policy::VersionedSet& v, std::uint32_t sensorId,
                                   std::string model, std::string reason,
                                   std::span<const std::uint32_t> hkChannels = {}) {
    StoredParameterSet s;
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
        HkTerm t;
        t.channel = static_cast<std::size_t>(k) < hkChannels.size()
                        ? hkChannels[static_cast<std::size_t>(k)]
                        : 0U;
        for (int i = 0; i < 3; ++i) {
            t.coeff_S_nT_per_unit[static_cast<std::size_t>(i)] = v.params.hk_nT_per_unit(i, k);
        }
        s.hk.push_back(t);
    }
    s.origin = static_cast<ParamOrigin>(static_cast<std::uint8_t>(v.origin));
    s.reason = std::move(reason);
    s.activated_unix_s = v.activated_unix_s != 0.0 ? v.activated_unix_s : v.created_unix_s;
    s.validationRms_nT = v.validationRms_nT;
    s.parentVersion = v.parentVersion;
    s.created_unix_s = v.created_unix_s;
    s.quality = toStoredQuality(v.quality);
    return s;
}

/// The state store's set -> VersionedSet (hk terms in stored order; at most calib::MAX_HK).
inline policy::VersionedSet fromStored(const StoredParameterSet& s) {
    policy::VersionedSet v;
    v.version = s.version;
    v.origin = static_cast<policy::Origin>(static_cast<std::uint32_t>(s.origin));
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
    v.quality = fromStoredQuality(s.quality);
    return v;
}

/// CommandResult -> the record for StateStore::recordCommand (reasonCode = the first outcome).
inline CommandRecord toRecord(const policy::CommandResult& r) {
    CommandRecord c;
    c.commandId = r.commandId;
    c.kind = policy::toString(r.kind);
    c.accepted = r.accepted;
    c.reasonCode = static_cast<std::uint32_t>(r.originalReason);
    c.message = r.message;
    c.paramVersion = r.paramVersion;
    c.time_unix_s = r.time_unix_s;
    return c;
}

/// A stored command record -> CommandResult (for RestoredState::commands). An unknown kind
/// string keeps CommandKind::SAVE; only id, outcome, message and version matter for a repeat.
inline policy::CommandResult fromRecord(const CommandRecord& c) {
    policy::CommandResult r;
    r.commandId = c.commandId;
    for (std::uint32_t k = 0; k <= static_cast<std::uint32_t>(policy::CommandKind::SAVE); ++k) {
        if (c.kind == policy::toString(static_cast<policy::CommandKind>(k))) {
            r.kind = static_cast<policy::CommandKind>(k);
        }
    }
    r.accepted = c.accepted;
    r.reason = static_cast<policy::AckReason>(c.reasonCode);
    r.originalReason = r.reason;
    r.message = c.message;
    r.paramVersion = c.paramVersion;
    r.time_unix_s = c.time_unix_s;
    return r;
}

/// A stored set with its hk terms in the configured channel order (`channels`, idl HkChannel
/// numbering = SampleInput::hk order): a term of a channel no longer configured is dropped, a
/// configured channel the set has no term for gets 0. Terms stored without channels (0, before
/// sets recorded them) keep their order. A re-mapping is described in `note` (if given).
/// PolicyRunner::restore applies it to every persisted set, so a changed
/// calibration.hk_channels never applies a coefficient to another channel's regressor.
policy::VersionedSet withConfiguredHk(const StoredParameterSet& s,
                                      std::span<const std::uint32_t> channels,
                                      std::string* note = nullptr);

/// The online estimator's set as the store's learned set (origin LEARNED, no validation yet).
/// hkChannels[k] (idl HkChannel) is recorded with hk term k, for withConfiguredHk on restart.
StoredParameterSet learnedToStored(const calib::CalibrationParams& p, std::uint64_t version,
                                   std::uint32_t sensorId, const std::string& model,
                                   const std::string& reason, double t_unix_s,
                                   std::span<const std::uint32_t> hkChannels);

}  // namespace magcal::daemon
