#pragma once
/// @file estimator_state.hpp
/// @brief The persisted estimator state (StateStore estimator blobs): the whole streaming SGD
/// state ("sgd", schema 3: G, b_NN, d_k, base G, open batch gradient, Fisher diagonal and full
/// Fisher, counters, learned-set version, and the housekeeping channel of every hk term) and
/// the shadow RLS statistics ("rls", schema 2: the +hk model's statistics and the channel of
/// every hk term; schema 1, written before RLS had hk terms, is still read for a model without
/// them and refused, naming the reason, for one with them). A restart that restores
/// both continues exactly as an uninterrupted run (tests/unit/daemon/estimator_state_test.cpp,
/// hk_regressors_test.cpp). Schema 2 of "sgd" (the same without the channel list) is still read
/// when it has no hk terms — magcald never wrote one with hk terms — and refused, naming the
/// reason, when it has some: which channel a d_k multiplies is unknown. Schema 1 (counters only)
/// is refused. A refused blob is logged and SGD starts fresh from the persisted set. The shadow
/// EKF ("ekf", schema 1: θ, P, the bias model's fixed M, the last sample time, the count and the
/// hk channels) is restored exactly too, so its covariance, and with it what it has learned of
/// a change, survives a restart.
/// Layout (little-endian, app/bytes.hpp): see estimator_state.cpp.

#include <cstdint>
#include <span>
#include <vector>

#include "app/log.hpp"
#include "app/sample_loop.hpp"
#include "app/state_store.hpp"
#include "calib/ekf.hpp"
#include "calib/rls_hk.hpp"
#include "calib/sgd.hpp"
#include "calib/twostep.hpp"
#include "calib/types.hpp"
#include "core/result.hpp"

namespace magcal::daemon {

inline constexpr std::uint32_t SGD_BLOB_SCHEMA = 3;
/// The previous "sgd" schema, still read without hk terms.
inline constexpr std::uint32_t SGD_BLOB_SCHEMA_NO_CHANNELS = 2;
inline constexpr std::uint32_t RLS_BLOB_SCHEMA = 2;
/// The previous "rls" schema (no hk terms, no channel list), still read without hk terms.
inline constexpr std::uint32_t RLS_BLOB_SCHEMA_NO_HK = 1;
inline constexpr std::uint32_t EKF_BLOB_SCHEMA = 1;

/// What the "sgd" blob holds.
struct SgdCheckpoint {
    calib::ModelSpec model{};
    calib::SgdStreamState state{};
    std::uint64_t learnedVersion{0};  ///< version of the learned set this state produced
    /// Housekeeping channel (idl HkChannel numbering) of each of the model.hkCount terms.
    std::vector<std::uint32_t> hkChannels;
};

/// What the "rls" blob holds.
struct RlsCheckpoint {
    calib::ModelSpec model{calib::ModelKind::SYM, 0};
    calib::RlsStatistics state{};  ///< calib::rlsRegressorCount(model) regressors
    /// Housekeeping channel (idl HkChannel numbering) of each of the model.hkCount terms.
    std::vector<std::uint32_t> hkChannels;
};

/// What the "ekf" blob holds.
struct EkfCheckpoint {
    calib::EkfState state{};  ///< state.spec is the model, hk terms included
    /// Housekeeping channel (idl HkChannel numbering) of each of the model's hk terms.
    std::vector<std::uint32_t> hkChannels;
};

EstimatorBlob encodeSgdBlob(const SgdCheckpoint& c);
/// Fails naming the problem: another blob name or schema, a model other than `expected`, hk
/// channels other than `expectedChannels` (first expected.hkCount entries), a truncated or
/// oversized payload, sizes that do not match the model.
Result<SgdCheckpoint> decodeSgdBlob(const EstimatorBlob& blob, calib::ModelSpec expected,
                                    std::span<const std::uint32_t> expectedChannels = {});

EstimatorBlob encodeRlsBlob(const RlsCheckpoint& c);
/// Fails naming the problem, as decodeSgdBlob: another name or schema, another model or hk
/// channels, a dimension other than the model's, a truncated or oversized payload. Schema 1
/// is read as a model without hk terms.
Result<RlsCheckpoint> decodeRlsBlob(const EstimatorBlob& blob, calib::ModelSpec expected,
                                    std::span<const std::uint32_t> expectedChannels = {});
/// The model without hk terms (schema 1's content).
Result<RlsCheckpoint> decodeRlsBlob(const EstimatorBlob& blob, calib::ModelKind expected);

EstimatorBlob encodeEkfBlob(const EkfCheckpoint& c);
/// Fails naming the problem, as decodeSgdBlob, and also for a non-finite value or a covariance
/// that is not symmetric positive definite.
Result<EkfCheckpoint> decodeEkfBlob(const EstimatorBlob& blob, calib::ModelSpec expected,
                                    std::span<const std::uint32_t> expectedChannels = {});

/// The blob called `name` in `blobs`, or nullptr.
const EstimatorBlob* findBlob(const std::vector<EstimatorBlob>& blobs, std::string_view name);

/// The blobs of the loop's estimators: "sgd" and, when they run, "rls" and "ekf" (hk channels
/// from loop.config().hkChannels).
std::vector<EstimatorBlob> estimatorBlobs(const SampleLoop& loop, calib::ModelSpec spec,
                                          std::uint64_t learnedVersion);

/// Restore the loop's estimators from persisted blobs, logging each outcome. SGD is restored
/// only when its blob was written with the restored candidate set (`candidateVersion`, 0 =
/// none restored): otherwise its state belongs to another set and SGD restarts from the
/// candidate with a fresh Fisher; also when its hk channels are not the loop's
/// (loop.config().hkChannels). RLS statistics and the EKF's state are restored whenever they
/// fit the model and its hk channels (the EKF: when it runs).
/// Returns how many estimators were restored.
int restoreEstimators(SampleLoop& loop, const std::vector<EstimatorBlob>& blobs,
                      calib::ModelSpec spec, std::uint64_t candidateVersion, Logger& log);

}  // namespace magcal::daemon
