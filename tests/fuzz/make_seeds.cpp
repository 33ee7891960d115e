/// @file make_seeds.cpp
/// @brief Writes the binary seed inputs of the state_store and estimator_blob harnesses
/// (corpus/state_store, corpus/estimator_blob) from the daemon's own encoders, so the seeds are
/// exactly what magcald writes: `fuzz_make_seeds DIR` (DIR = tests/fuzz/corpus). The text
/// seeds (CSV, TOML, COF, JSON, times) are plain files in the corpus directories.
///
/// Each seed starts with the harness's option bytes (see the harness), then the payload.

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "app/estimator_state.hpp"
#include "app/state_store.hpp"
#include "memory_file_system.hpp"

namespace {

using namespace magcal;
using namespace magcal::daemon;
namespace fs = std::filesystem;

void write(const fs::path& file, const std::vector<std::uint8_t>& prefix,
           const std::vector<std::uint8_t>& payload) {
    std::ofstream out(file, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(prefix.data()),
              static_cast<std::streamsize>(prefix.size()));
    out.write(reinterpret_cast<const char*>(payload.data()),
              static_cast<std::streamsize>(payload.size()));
}

StoredParameterSet set(std::uint64_t version, ParamOrigin origin, std::size_t hk) {
    StoredParameterSet s;
    s.version = version;
    s.sensorId = 3;
    s.model = hk > 0 ? "sym+hk" : "diag";
    s.matrix = {1.02, 0.0, 0.0, 0.0, 0.97, 0.0, 0.0, 0.0, 1.01};
    s.offset_S_nT = {1200.0, -800.0, 2500.0};
    for (std::size_t k = 0; k < hk; ++k) {
        s.hk.push_back({static_cast<std::uint32_t>(1 + k), {420.0, 0.0, 610.0}});
    }
    s.sigma = {0.001, 0.0, 0.0, 0.0, 0.001, 0.0, 0.0, 0.0, 0.001, 3.0, 3.0, 3.0};
    s.origin = origin;
    s.reason = "validation improved";
    s.activated_unix_s = 1.8e9 + static_cast<double>(version);
    s.validationRms_nT = 301.2;
    s.parentVersion = version > 1 ? version - 1 : 0;
    s.created_unix_s = 1.8e9;
    if (origin == ParamOrigin::LEARNED) {
        // Format 3: a learned set's quality block (diag layout: 6 parameters; sym+hk: 12).
        StoredQuality q;
        q.known = true;
        q.estimator = 2;  // sgd-pre
        q.modelKind = hk > 0 ? 2 : 1;
        q.hkCount = static_cast<std::uint8_t>(hk);
        const std::size_t p = (hk > 0 ? 9 : 6) + 3 * hk;
        for (std::size_t i = 0; i < p; ++i) {
            q.sigma.push_back(i < p - 3 ? 2e-4 : 3.0);
            q.weakestDirection.push_back(i == 0 ? 1.0 : 0.0);
        }
        q.covariance.assign(p * p, 0.0);
        for (std::size_t i = 0; i < p; ++i) {
            q.covariance[i * p + i] = q.sigma[i] * q.sigma[i];
        }
        q.conditionNumber = 640.0;
        q.sigmaInflation = 1.6;
        q.train = {1500, 0.1, 30.0, 37.5, 150.0};
        q.trainStart_unix_s = 1.8e9 - 6000.0;
        q.trainEnd_unix_s = 1.8e9;
        q.steps = 1500;
        q.heldOutSamples = 300;
        s.quality = q;
    }
    return s;
}

std::vector<std::uint8_t> payloadOf(fuzz::MemoryFileSystem& fs, RecordId id) {
    const auto& file = fs.files["/seed/" + std::string(StateStore::fileName(id))];
    std::span<const std::uint8_t> payload;
    std::uint64_t generation = 0;
    if (checkStateFile(file, static_cast<std::uint16_t>(static_cast<int>(id) + 1), payload,
                       generation) != FileFault::NONE) {
        std::fprintf(stderr, "make_seeds: bad %s\n", std::string(StateStore::fileName(id)).c_str());
        std::exit(1);
    }
    return {payload.begin(), payload.end()};
}

SgdCheckpoint sgd(calib::ModelSpec spec, std::uint8_t channelSeed) {
    SgdCheckpoint c;
    c.model = spec;
    const int n = calib::paramCount(spec);
    c.state.gradSum = calib::ParamVec::Constant(n, 0.5);
    c.state.fisherDiag = calib::ParamVec::Constant(n, 2.0);
    c.state.fisher = calib::ParamMat::Identity(n, n);
    c.state.inBatch = 3;
    c.state.samples = 12345;
    c.state.steps = 493;
    c.state.fisherCount = 12000;
    c.learnedVersion = 7;
    for (std::size_t k = 0; k < spec.hkCount; ++k) {
        c.hkChannels.push_back(static_cast<std::uint32_t>(1U + (k + channelSeed) % 12U));
    }
    return c;
}

/// A filter that learned nothing yet: the start set's θ and the prior covariance.
EkfCheckpoint ekf(calib::ModelSpec spec, std::uint8_t channelSeed) {
    calib::EkfEstimator f(spec);
    EkfCheckpoint c{f.state(), {}};
    c.state.lastT_unix_s = 1.8e9;
    c.state.count = 40;
    for (std::size_t k = 0; k < spec.hkCount; ++k) {
        c.hkChannels.push_back(static_cast<std::uint32_t>(1U + (k + channelSeed) % 12U));
    }
    return c;
}

RlsCheckpoint rls(calib::ModelSpec spec, std::uint8_t channelSeed) {
    RlsCheckpoint c;
    c.model = spec;
    const int d = calib::rlsRegressorCount(spec);
    c.state.count = 5000;
    c.state.sumW = 4999.5;
    c.state.mean = calib::RlsStatistics::Vec::Constant(d, 0.25);
    c.state.meanZ = 1.5e9;
    c.state.scatter = calib::RlsStatistics::Mat::Identity(d, d);
    c.state.crossZ = calib::RlsStatistics::Vec::Constant(d, -3.0);
    c.state.scatterZ = 42.0;
    for (std::size_t k = 0; k < spec.hkCount; ++k) {
        c.hkChannels.push_back(static_cast<std::uint32_t>(1U + (k + channelSeed) % 12U));
    }
    return c;
}

}  // namespace

int main(int argc, char** argv) {
    if (argc != 2) {
        std::fprintf(stderr, "usage: fuzz_make_seeds CORPUS_DIR\n");
        return 2;
    }
    const fs::path root = argv[1];
    fs::create_directories(root / "state_store");
    fs::create_directories(root / "estimator_blob");

    // estimator_blob: prefix {which, model, channelSeed}; which = rls bit | schema << 2 | ekf
    // bit 7.
    const std::uint8_t seed = 2;
    int n = 0;
    for (const auto kind :
         {calib::ModelKind::BIAS, calib::ModelKind::DIAG, calib::ModelKind::SYM}) {
        for (const std::uint8_t hk : {std::uint8_t{0}, std::uint8_t{1}, std::uint8_t{3}}) {
            const calib::ModelSpec spec{kind, hk};
            const auto model = static_cast<std::uint8_t>(static_cast<unsigned>(kind) | hk << 2U);
            const EstimatorBlob s = encodeSgdBlob(sgd(spec, seed));
            write(root / "estimator_blob" / ("sgd-" + std::to_string(n)),
                  {static_cast<std::uint8_t>(SGD_BLOB_SCHEMA << 2U), model, seed}, s.data);
            const EstimatorBlob r = encodeRlsBlob(rls(spec, seed));
            write(root / "estimator_blob" / ("rls-" + std::to_string(n)),
                  {static_cast<std::uint8_t>(RLS_BLOB_SCHEMA << 2U | 1U), model, seed}, r.data);
            const EstimatorBlob e = encodeEkfBlob(ekf(spec, seed));
            write(root / "estimator_blob" / ("ekf-" + std::to_string(n)),
                  {static_cast<std::uint8_t>(EKF_BLOB_SCHEMA << 2U | 0x80U), model, seed}, e.data);
            if (hk == 0) {
                // The older schemas of the same bytes: sgd 2 has no channel list (none here);
                // rls 1 has no hkCount byte.
                write(root / "estimator_blob" / ("sgd-schema2-" + std::to_string(n)),
                      {static_cast<std::uint8_t>(SGD_BLOB_SCHEMA_NO_CHANNELS << 2U), model, seed},
                      s.data);
                std::vector<std::uint8_t> old = r.data;
                old.erase(old.begin() + 1);
                write(root / "estimator_blob" / ("rls-schema1-" + std::to_string(n)),
                      {static_cast<std::uint8_t>(RLS_BLOB_SCHEMA_NO_HK << 2U | 1U), model, seed},
                      old);
            }
            ++n;
        }
    }

    // state_store: the three records as magcald writes them; prefix {mode, version, gen u32}.
    fuzz::MemoryFileSystem mem;
    StoreOptions o;
    o.dir = "/seed";
    o.backgroundWrites = false;
    StateStore store(mem, o);
    (void)store.open();
    (void)store.activate(set(2, ParamOrigin::GROUND, 0), 1.0);
    (void)store.activate(set(3, ParamOrigin::LEARNED, 1), 2.0);
    (void)store.setCandidate(set(4, ParamOrigin::GROUND, 2), 3.0);
    (void)store.setLearned(set(5, ParamOrigin::LEARNED, 0), 4.0);
    const calib::ModelSpec spec{calib::ModelKind::SYM, 1};
    (void)store.saveEstimators({encodeSgdBlob(sgd(spec, 0)), encodeRlsBlob(rls(spec, 0))}, 5.0);
    for (std::uint64_t id = 1; id <= 3; ++id) {
        CommandRecord c;
        c.commandId = 0x1000 + id;
        c.kind = id == 2 ? "activate" : "load";
        c.accepted = id != 3;
        c.reasonCode = id == 3 ? 3 : 0;
        c.message = id == 3 ? "M22=2.5 above gain_max 2" : "ok";
        c.paramVersion = id + 2;
        c.time_unix_s = 1.8e9 + static_cast<double>(id);
        (void)store.recordCommand(c, 6.0);
    }
    const std::uint8_t version = StateStore::FORMAT_VERSION;
    for (std::uint8_t r = 0; r < RECORD_COUNT; ++r) {
        const auto payload = payloadOf(mem, static_cast<RecordId>(r));
        const std::string name(StateStore::fileName(static_cast<RecordId>(r)));
        write(root / "state_store" / name, {r, version, 9, 0, 0, 0}, payload);
        // The same as the only copy (.prev): the fallback path.
        write(root / "state_store" / (name + ".prev-only"),
              {static_cast<std::uint8_t>(r | 8U), version, 9, 0, 0, 0}, payload);
    }
    // A raw (unsealed) file as written, for the framing checks.
    const auto& raw = mem.files["/seed/params.bin"];
    write(root / "state_store" / "params.bin.raw", {4, 0, 0, 0, 0, 0}, raw);
    std::printf("make_seeds: wrote the state_store and estimator_blob seeds into %s\n",
                root.string().c_str());
    return 0;
}
