#pragma once
/// @file estimator_state.hpp
/// @brief The persisted estimator state (StateStore estimator blobs): the whole streaming SGD
/// state ("sgd", schema 2: G, b_NN, d_k, base G, open batch gradient, Fisher diagonal and full
/// Fisher, counters, learned-set version) and the shadow RLS statistics ("rls", schema 1). A
/// restart that restores both continues exactly as an uninterrupted run
/// (tests/unit/daemon/estimator_state_test.cpp). Schema 1 of "sgd" (counters only, before
/// this file) is refused by decode, and the daemon then starts SGD fresh from the persisted set.
/// Layout (little-endian, app/bytes.hpp): see estimator_state.cpp.

#include <cstdint>
#include <vector>

#include "app/log.hpp"
#include "app/sample_loop.hpp"
#include "app/state_store.hpp"
#include "calib/sgd.hpp"
#include "calib/twostep.hpp"
#include "calib/types.hpp"
#include "core/result.hpp"

namespace magcal::daemon {

inline constexpr std::uint32_t SGD_BLOB_SCHEMA = 2;
inline constexpr std::uint32_t RLS_BLOB_SCHEMA = 1;

/// What the "sgd" blob holds.
struct SgdCheckpoint {
    calib::ModelSpec model{};
    calib::SgdStreamState state{};
    std::uint64_t learnedVersion{0};  ///< version of the learned set this state produced
};

/// What the "rls" blob holds.
struct RlsCheckpoint {
    calib::ModelKind kind{calib::ModelKind::SYM};
    calib::CentredAccumulator::State state{};
};

EstimatorBlob encodeSgdBlob(const SgdCheckpoint& c);
/// Fails naming the problem: another blob name or schema, a model other than `expected`, a
/// truncated or oversized payload, sizes that do not match the model.
Result<SgdCheckpoint> decodeSgdBlob(const EstimatorBlob& blob, calib::ModelSpec expected);

EstimatorBlob encodeRlsBlob(const RlsCheckpoint& c);
Result<RlsCheckpoint> decodeRlsBlob(const EstimatorBlob& blob, calib::ModelKind expected);

/// The blob called `name` in `blobs`, or nullptr.
const EstimatorBlob* findBlob(const std::vector<EstimatorBlob>& blobs, std::string_view name);

/// The blobs of the loop's estimators: "sgd", plus "rls" when the shadow RLS runs.
std::vector<EstimatorBlob> estimatorBlobs(const SampleLoop& loop, calib::ModelSpec spec,
                                          std::uint64_t learnedVersion);

/// Restore the loop's estimators from persisted blobs, logging each outcome. SGD is restored
/// only when its blob was written with the restored candidate set (`candidateVersion`, 0 =
/// none restored): otherwise its state belongs to another set and SGD restarts from the
/// candidate with a fresh Fisher. RLS statistics are restored whenever they fit the model.
/// Returns how many estimators were restored.
int restoreEstimators(SampleLoop& loop, const std::vector<EstimatorBlob>& blobs,
                      calib::ModelSpec spec, std::uint64_t candidateVersion, Logger& log);

}  // namespace magcal::daemon
