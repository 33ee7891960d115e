// SPDX-License-Identifier: Apache-2.0
// Estimator blobs. "sgd" schema 3 payload:
//   u8 kind | u8 hkCount | u32 n (= paramCount) | f64 G[9] (row-major) | f64 b_NN[3] |
//   f64 d[3×MAX_HK] (column-major) | f64 baseG[9] | f64 gradSum[n] | f64 fisherDiag[n] |
//   f64 fisher[n×n] (column-major) | u32 inBatch | u64 samples | u64 steps | u64 fisherCount |
//   u64 learnedVersion | u32 hkChannel[hkCount] (idl HkChannel numbering)
// Schema 2 is the same without the trailing channel list (read when hkCount = 0).
// "rls" schema 2 payload (d = calib::rlsRegressorCount(kind + hkCount)):
//   u8 kind | u8 hkCount | u32 d | u64 count | f64 sumW | f64 mean[d] | f64 meanZ |
//   f64 scatter[d×d] (column-major) | f64 crossZ[d] | f64 scatterZ |
//   u32 hkChannel[hkCount] (idl HkChannel numbering)
// Schema 1 is the same without hkCount and the channel list (hkCount = 0, d = 3, 6 or 9).
// "ekf" schema 1 payload (n = calib::paramCount(kind + hkCount)):
//   u8 kind | u8 hkCount | u32 n | f64 theta[n] | f64 P[n×n] (column-major) |
//   f64 baseMatrix[9] (column-major) | f64 lastT_unix_s | u64 count |
//   u32 hkChannel[hkCount] (idl HkChannel numbering)
#include "app/estimator_state.hpp"

#include <cmath>
#include <string>

#include <Eigen/Cholesky>

#include "app/bytes.hpp"

namespace magcal::daemon {

namespace {

template <typename M>
void putAll(ByteWriter& w, const M& m) {
    for (Eigen::Index i = 0; i < m.size(); ++i) {
        w.f64(m.data()[i]);
    }
}

template <typename M>
void getAll(ByteReader& r, M& m) {
    for (Eigen::Index i = 0; i < m.size(); ++i) {
        m.data()[i] = r.f64();
    }
}

Result<void> checkHeader(const EstimatorBlob& blob, std::string_view name, std::uint32_t schema) {
    if (blob.name != name) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    "estimator blob '" + blob.name + "' is not '" + std::string(name) + "'");
    }
    if (blob.schemaVersion != schema) {
        return fail(ErrorCode::UNSUPPORTED, "estimator blob '" + blob.name + "' has schema " +
                                                std::to_string(blob.schemaVersion) +
                                                ", this build reads " + std::to_string(schema));
    }
    return {};
}

std::string channelText(std::span<const std::uint32_t> channels, std::size_t n) {
    std::string t = "[";
    for (std::size_t i = 0; i < n; ++i) {
        t += (i ? ", " : "") + std::string(hkChannelName(i < channels.size() ? channels[i] : 0));
    }
    return t + "]";
}

}  // namespace

EstimatorBlob encodeSgdBlob(const SgdCheckpoint& c) {
    ByteWriter w;
    w.u8(static_cast<std::uint8_t>(c.model.kind));
    w.u8(c.model.hkCount);
    w.u32(static_cast<std::uint32_t>(c.state.gradSum.size()));
    putAll(w, c.state.gain);
    putAll(w, c.state.bnn);
    putAll(w, c.state.d);
    putAll(w, c.state.baseGain);
    putAll(w, c.state.gradSum);
    putAll(w, c.state.fisherDiag);
    putAll(w, c.state.fisher);
    w.u32(c.state.inBatch);
    w.u64(c.state.samples);
    w.u64(c.state.steps);
    w.u64(c.state.fisherCount);
    w.u64(c.learnedVersion);
    for (std::size_t k = 0; k < c.model.hkCount; ++k) {
        w.u32(k < c.hkChannels.size() ? c.hkChannels[k] : 0U);
    }
    return EstimatorBlob{"sgd", SGD_BLOB_SCHEMA, w.take()};
}

Result<SgdCheckpoint> decodeSgdBlob(const EstimatorBlob& blob, calib::ModelSpec expected,
                                    std::span<const std::uint32_t> expectedChannels) {
    const bool oldSchema = blob.name == "sgd" && blob.schemaVersion == SGD_BLOB_SCHEMA_NO_CHANNELS;
    if (!oldSchema) {
        if (auto h = checkHeader(blob, "sgd", SGD_BLOB_SCHEMA); !h) {
            return tl::unexpected(h.error());
        }
    }
    ByteReader r(blob.data);
    SgdCheckpoint c;
    c.model.kind = static_cast<calib::ModelKind>(r.u8());
    c.model.hkCount = r.u8();
    const std::uint32_t n = r.u32();
    if (!r.ok()) {
        return fail(ErrorCode::CORRUPT, "estimator blob 'sgd': truncated header");
    }
    if (c.model.kind != expected.kind || c.model.hkCount != expected.hkCount) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    std::string("estimator blob 'sgd' is for model ") +
                        calib::toString(c.model.kind) + "+" + std::to_string(c.model.hkCount) +
                        ", configured " + calib::toString(expected.kind) + "+" +
                        std::to_string(expected.hkCount));
    }
    const int want = calib::paramCount(expected);
    if (static_cast<int>(n) != want) {
        return fail(ErrorCode::CORRUPT, "estimator blob 'sgd': " + std::to_string(n) +
                                            " parameters, model has " + std::to_string(want));
    }
    const int ni = static_cast<int>(n);
    getAll(r, c.state.gain);
    getAll(r, c.state.bnn);
    getAll(r, c.state.d);
    getAll(r, c.state.baseGain);
    c.state.gradSum.resize(ni);
    getAll(r, c.state.gradSum);
    c.state.fisherDiag.resize(ni);
    getAll(r, c.state.fisherDiag);
    c.state.fisher.resize(ni, ni);
    getAll(r, c.state.fisher);
    c.state.inBatch = r.u32();
    c.state.samples = r.u64();
    c.state.steps = r.u64();
    c.state.fisherCount = r.u64();
    c.learnedVersion = r.u64();
    if (oldSchema && c.model.hkCount > 0) {
        return fail(ErrorCode::UNSUPPORTED,
                    "estimator blob 'sgd' has schema 2 and " + std::to_string(c.model.hkCount) +
                        " hk terms without their channels (schema 3 records them)");
    }
    if (!oldSchema) {
        for (std::size_t k = 0; k < c.model.hkCount; ++k) {
            c.hkChannels.push_back(r.u32());
        }
    }
    if (!r.finished()) {
        return fail(ErrorCode::CORRUPT,
                    "estimator blob 'sgd': payload of " + std::to_string(blob.data.size()) +
                        " bytes does not match " + std::to_string(n) + " parameters");
    }
    for (std::size_t k = 0; k < c.model.hkCount; ++k) {
        const std::uint32_t wantChannel = k < expectedChannels.size() ? expectedChannels[k] : 0U;
        if (c.hkChannels[k] != wantChannel) {
            return fail(ErrorCode::INVALID_ARGUMENT,
                        "estimator blob 'sgd' has hk channels " +
                            channelText(c.hkChannels, c.model.hkCount) + ", configured " +
                            channelText(expectedChannels, c.model.hkCount));
        }
    }
    return c;
}

EstimatorBlob encodeRlsBlob(const RlsCheckpoint& c) {
    ByteWriter w;
    w.u8(static_cast<std::uint8_t>(c.model.kind));
    w.u8(c.model.hkCount);
    w.u32(static_cast<std::uint32_t>(c.state.mean.size()));
    w.u64(c.state.count);
    w.f64(c.state.sumW);
    putAll(w, c.state.mean);
    w.f64(c.state.meanZ);
    putAll(w, c.state.scatter);
    putAll(w, c.state.crossZ);
    w.f64(c.state.scatterZ);
    for (std::size_t k = 0; k < c.model.hkCount; ++k) {
        w.u32(k < c.hkChannels.size() ? c.hkChannels[k] : 0U);
    }
    return EstimatorBlob{"rls", RLS_BLOB_SCHEMA, w.take()};
}

Result<RlsCheckpoint> decodeRlsBlob(const EstimatorBlob& blob, calib::ModelSpec expected,
                                    std::span<const std::uint32_t> expectedChannels) {
    const bool oldSchema = blob.name == "rls" && blob.schemaVersion == RLS_BLOB_SCHEMA_NO_HK;
    if (!oldSchema) {
        if (auto h = checkHeader(blob, "rls", RLS_BLOB_SCHEMA); !h) {
            return tl::unexpected(h.error());
        }
    }
    ByteReader r(blob.data);
    RlsCheckpoint c;
    c.model.kind = static_cast<calib::ModelKind>(r.u8());
    c.model.hkCount = oldSchema ? std::uint8_t{0} : r.u8();
    const std::uint32_t d = r.u32();
    if (!r.ok()) {
        return fail(ErrorCode::CORRUPT, "estimator blob 'rls': truncated header");
    }
    if (oldSchema && expected.hkCount > 0 && c.model.kind == expected.kind) {
        return fail(ErrorCode::UNSUPPORTED,
                    "estimator blob 'rls' has schema 1 (no hk terms), the configured model has " +
                        std::to_string(expected.hkCount) + " hk terms");
    }
    if (c.model.kind != expected.kind || c.model.hkCount != expected.hkCount) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    std::string("estimator blob 'rls' is for model ") +
                        calib::toString(c.model.kind) + "+" + std::to_string(c.model.hkCount) +
                        ", configured " + calib::toString(expected.kind) + "+" +
                        std::to_string(expected.hkCount));
    }
    const int want = calib::rlsRegressorCount(expected);
    if (d != static_cast<std::uint32_t>(want)) {
        return fail(ErrorCode::CORRUPT, "estimator blob 'rls': dimension " + std::to_string(d) +
                                            ", the model has " + std::to_string(want));
    }
    const int di = static_cast<int>(d);
    c.state.count = r.u64();
    c.state.sumW = r.f64();
    c.state.mean.resize(di);
    getAll(r, c.state.mean);
    c.state.meanZ = r.f64();
    c.state.scatter.resize(di, di);
    getAll(r, c.state.scatter);
    c.state.crossZ.resize(di);
    getAll(r, c.state.crossZ);
    c.state.scatterZ = r.f64();
    for (std::size_t k = 0; k < c.model.hkCount; ++k) {
        c.hkChannels.push_back(r.u32());
    }
    if (!r.finished()) {
        return fail(ErrorCode::CORRUPT, "estimator blob 'rls': payload of " +
                                            std::to_string(blob.data.size()) +
                                            " bytes does not match dimension " + std::to_string(d));
    }
    for (std::size_t k = 0; k < c.model.hkCount; ++k) {
        const std::uint32_t wantChannel = k < expectedChannels.size() ? expectedChannels[k] : 0U;
        if (c.hkChannels[k] != wantChannel) {
            return fail(ErrorCode::INVALID_ARGUMENT,
                        "estimator blob 'rls' has hk channels " +
                            channelText(c.hkChannels, c.model.hkCount) + ", configured " +
                            channelText(expectedChannels, c.model.hkCount));
        }
    }
    return c;
}

Result<RlsCheckpoint> decodeRlsBlob(const EstimatorBlob& blob, calib::ModelKind expected) {
    return decodeRlsBlob(blob, calib::ModelSpec{expected, 0});
}

EstimatorBlob encodeEkfBlob(const EkfCheckpoint& c) {
    ByteWriter w;
    w.u8(static_cast<std::uint8_t>(c.state.spec.kind));
    w.u8(c.state.spec.hkCount);
    w.u32(static_cast<std::uint32_t>(c.state.theta.size()));
    putAll(w, c.state.theta);
    putAll(w, c.state.covariance);
    putAll(w, c.state.baseMatrix);
    w.f64(c.state.lastT_unix_s);
    w.u64(c.state.count);
    for (std::size_t k = 0; k < c.state.spec.hkCount; ++k) {
        w.u32(k < c.hkChannels.size() ? c.hkChannels[k] : 0U);
    }
    return EstimatorBlob{"ekf", EKF_BLOB_SCHEMA, w.take()};
}

Result<EkfCheckpoint> decodeEkfBlob(const EstimatorBlob& blob, calib::ModelSpec expected,
                                    std::span<const std::uint32_t> expectedChannels) {
    if (auto h = checkHeader(blob, "ekf", EKF_BLOB_SCHEMA); !h) {
        return tl::unexpected(h.error());
    }
    ByteReader r(blob.data);
    EkfCheckpoint c;
    c.state.spec.kind = static_cast<calib::ModelKind>(r.u8());
    c.state.spec.hkCount = r.u8();
    const std::uint32_t n = r.u32();
    if (!r.ok()) {
        return fail(ErrorCode::CORRUPT, "estimator blob 'ekf': truncated header");
    }
    if (c.state.spec.kind != expected.kind || c.state.spec.hkCount != expected.hkCount) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    std::string("estimator blob 'ekf' is for model ") +
                        calib::toString(c.state.spec.kind) + "+" +
                        std::to_string(c.state.spec.hkCount) + ", configured " +
                        calib::toString(expected.kind) + "+" + std::to_string(expected.hkCount));
    }
    const int want = calib::paramCount(expected);
    if (static_cast<int>(n) != want) {
        return fail(ErrorCode::CORRUPT, "estimator blob 'ekf': " + std::to_string(n) +
                                            " parameters, model has " + std::to_string(want));
    }
    const int ni = static_cast<int>(n);
    c.state.theta.resize(ni);
    getAll(r, c.state.theta);
    c.state.covariance.resize(ni, ni);
    getAll(r, c.state.covariance);
    getAll(r, c.state.baseMatrix);
    c.state.lastT_unix_s = r.f64();
    c.state.count = r.u64();
    for (std::size_t k = 0; k < c.state.spec.hkCount; ++k) {
        c.hkChannels.push_back(r.u32());
    }
    if (!r.finished()) {
        return fail(ErrorCode::CORRUPT,
                    "estimator blob 'ekf': payload of " + std::to_string(blob.data.size()) +
                        " bytes does not match " + std::to_string(n) + " parameters");
    }
    if (!c.state.theta.allFinite() || !c.state.covariance.allFinite() ||
        !c.state.baseMatrix.allFinite() || !std::isfinite(c.state.lastT_unix_s)) {
        return fail(ErrorCode::CORRUPT, "estimator blob 'ekf': a non-finite value");
    }
    // P must be a covariance: symmetric (as the filter keeps it, to rounding) and positive
    // definite, or the next update's gain is meaningless.
    const calib::ParamMat& p = c.state.covariance;
    const double scale = p.cwiseAbs().maxCoeff();
    if (!((p - p.transpose()).cwiseAbs().maxCoeff() <= 1e-9 * scale) ||
        p.llt().info() != Eigen::Success) {
        return fail(ErrorCode::CORRUPT,
                    "estimator blob 'ekf': the covariance is not symmetric positive definite");
    }
    for (std::size_t k = 0; k < c.state.spec.hkCount; ++k) {
        const std::uint32_t wantChannel = k < expectedChannels.size() ? expectedChannels[k] : 0U;
        if (c.hkChannels[k] != wantChannel) {
            return fail(ErrorCode::INVALID_ARGUMENT,
                        "estimator blob 'ekf' has hk channels " +
                            channelText(c.hkChannels, c.state.spec.hkCount) + ", configured " +
                            channelText(expectedChannels, c.state.spec.hkCount));
        }
    }
    return c;
}

const EstimatorBlob* findBlob(const std::vector<EstimatorBlob>& blobs, std::string_view name) {
    for (const auto& b : blobs) {
        if (b.name == name) {
            return &b;
        }
    }
    return nullptr;
}

std::vector<EstimatorBlob> estimatorBlobs(const SampleLoop& loop, calib::ModelSpec spec,
                                          std::uint64_t learnedVersion) {
    std::vector<EstimatorBlob> blobs;
    SgdCheckpoint c{spec, loop.sgd().state(), learnedVersion, {}};
    const HkChannelList& ch = loop.config().hkChannels;
    c.hkChannels.assign(ch.channel.begin(), ch.channel.begin() + ch.count);
    blobs.push_back(encodeSgdBlob(c));
    if (loop.shadowRls().enabled()) {
        RlsCheckpoint r{loop.shadowRls().spec(), loop.shadowRls().state(), c.hkChannels};
        blobs.push_back(encodeRlsBlob(r));
    }
    if (loop.shadowEkf().enabled()) {
        blobs.push_back(
            encodeEkfBlob(EkfCheckpoint{loop.shadowEkf().filter().state(), c.hkChannels}));
    }
    return blobs;
}

int restoreEstimators(SampleLoop& loop, const std::vector<EstimatorBlob>& blobs,
                      calib::ModelSpec spec, std::uint64_t candidateVersion, Logger& log) {
    int restored = 0;
    if (const EstimatorBlob* b = findBlob(blobs, "sgd"); b != nullptr && candidateVersion != 0) {
        const HkChannelList& ch = loop.config().hkChannels;
        auto c =
            decodeSgdBlob(*b, spec, std::span<const std::uint32_t>(ch.channel.data(), ch.count));
        if (!c) {
            log.warning("estimator state: " + c.error().message + "; sgd starts fresh from v" +
                        std::to_string(candidateVersion));
        } else if (c->learnedVersion != candidateVersion) {
            log.warning("estimator state 'sgd' belongs to v" + std::to_string(c->learnedVersion) +
                        ", the persisted set is v" + std::to_string(candidateVersion) +
                        "; sgd starts fresh from it");
        } else if (!loop.restoreSgd(c->state)) {
            log.warning(
                "estimator state 'sgd' does not fit the configured batch/model; sgd "
                "starts fresh");
        } else {
            ++restored;
            log.notice("estimator state 'sgd' restored exactly (" +
                       std::to_string(c->state.samples) + " samples, " +
                       std::to_string(c->state.steps) + " steps)");
        }
    }
    if (const EstimatorBlob* b = findBlob(blobs, "rls");
        b != nullptr && loop.shadowRls().enabled()) {
        const HkChannelList& ch = loop.config().hkChannels;
        auto c = decodeRlsBlob(*b, loop.shadowRls().spec(),
                               std::span<const std::uint32_t>(ch.channel.data(), ch.count));
        if (!c) {
            log.warning("estimator state: " + c.error().message + "; rls starts empty");
        } else if (!loop.restoreRls(c->state)) {
            log.warning("estimator state 'rls' does not fit the model; rls starts empty");
        } else {
            ++restored;
            log.notice("estimator state 'rls' restored (" + std::to_string(c->state.count) +
                       " samples)");
        }
    }
    if (const EstimatorBlob* b = findBlob(blobs, "ekf");
        b != nullptr && loop.shadowEkf().enabled()) {
        const HkChannelList& ch = loop.config().hkChannels;
        auto c = decodeEkfBlob(*b, loop.shadowEkf().spec(),
                               std::span<const std::uint32_t>(ch.channel.data(), ch.count));
        if (!c) {
            log.warning("estimator state: " + c.error().message +
                        "; ekf starts again from the active set");
        } else if (!loop.restoreEkf(c->state)) {
            log.warning(
                "estimator state 'ekf' does not fit the model; ekf starts again from "
                "the active set");
        } else {
            ++restored;
            log.notice("estimator state 'ekf' restored (" + std::to_string(c->state.count) +
                       " samples)");
        }
    }
    return restored;
}

}  // namespace magcal::daemon
