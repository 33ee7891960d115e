// SPDX-License-Identifier: Apache-2.0
#include "app/state_store.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "app/bytes.hpp"
#include "app/crc32.hpp"

namespace magcal::daemon {
namespace {

constexpr std::uint8_t MAGIC[8] = {'M', 'A', 'G', 'C', 'A', 'L', 'S', 'T'};
constexpr std::size_t HEADER_SIZE = STATE_FILE_HEADER_SIZE;
constexpr std::size_t TRAILER_SIZE = STATE_FILE_TRAILER_SIZE;

void putLe(std::span<std::uint8_t> out, std::size_t at, std::uint64_t v, int n) noexcept {
    for (int i = 0; i < n; ++i) {
        out[at + static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(v >> (8 * i));
    }
}

std::uint16_t kindOf(RecordId id) noexcept {
    return static_cast<std::uint16_t>(id) + 1;
}
std::size_t idx(RecordId id) noexcept {
    return static_cast<std::size_t>(id);
}

void putDoubles(ByteWriter& w, const std::vector<double>& v) {
    w.u32(static_cast<std::uint32_t>(v.size()));
    for (double x : v) {
        w.f64(x);
    }
}

std::vector<double> getDoubles(ByteReader& r) {
    std::vector<double> v;
    const std::uint32_t n = r.count(8);
    for (std::uint32_t i = 0; i < n && r.ok(); ++i) {
        v.push_back(r.f64());
    }
    return v;
}

void putStats(ByteWriter& w, const StoredResidualStats& s) {
    w.u64(s.n);
    w.f64(s.mean_nT);
    w.f64(s.meanAbs_nT);
    w.f64(s.rms_nT);
    w.f64(s.max_nT);
}

StoredResidualStats getStats(ByteReader& r) {
    StoredResidualStats s;
    s.n = r.u64();
    s.mean_nT = r.f64();
    s.meanAbs_nT = r.f64();
    s.rms_nT = r.f64();
    s.max_nT = r.f64();
    return s;
}

void putQuality(ByteWriter& w, const std::optional<StoredQuality>& q) {
    w.boolean(q.has_value());
    if (!q) {
        return;
    }
    w.boolean(q->known);
    w.u8(q->estimator);
    w.u8(q->modelKind);
    w.u8(q->hkCount);
    putDoubles(w, q->sigma);
    putDoubles(w, q->covariance);
    w.u64(q->undetermined);
    w.f64(q->conditionNumber);
    putDoubles(w, q->weakestDirection);
    w.f64(q->sigmaInflation);
    putStats(w, q->train);
    putStats(w, q->val);
    w.f64(q->trainStart_unix_s);
    w.f64(q->trainEnd_unix_s);
    w.u64(q->steps);
    w.u32(q->epochs);
    w.u32(q->heldOutSamples);
}

std::optional<StoredQuality> getQuality(ByteReader& r) {
    if (!r.boolean()) {
        return std::nullopt;
    }
    StoredQuality q;
    q.known = r.boolean();
    q.estimator = r.u8();
    q.modelKind = r.u8();
    q.hkCount = r.u8();
    q.sigma = getDoubles(r);
    q.covariance = getDoubles(r);
    q.undetermined = r.u64();
    q.conditionNumber = r.f64();
    q.weakestDirection = getDoubles(r);
    q.sigmaInflation = r.f64();
    q.train = getStats(r);
    q.val = getStats(r);
    q.trainStart_unix_s = r.f64();
    q.trainEnd_unix_s = r.f64();
    q.steps = r.u64();
    q.epochs = r.u32();
    q.heldOutSamples = r.u32();
    return q;
}

/// Cholesky of the rows/columns `keep` of the n × n row-major `a`: true when that block is
/// positive definite. n is at most 33 (sym + 8 hk channels): plain loops, no library.
bool positiveDefinite(const std::vector<double>& a, std::size_t n, const std::vector<bool>& keep) {
    std::vector<std::size_t> idx;
    for (std::size_t i = 0; i < n; ++i) {
        if (keep[i]) {
            idx.push_back(i);
        }
    }
    const std::size_t m = idx.size();
    std::vector<double> l(m * m, 0.0);
    for (std::size_t j = 0; j < m; ++j) {
        double d = a[idx[j] * n + idx[j]];
        for (std::size_t k = 0; k < j; ++k) {
            d -= l[j * m + k] * l[j * m + k];
        }
        if (!(d > 0.0) || !std::isfinite(d)) {
            return false;
        }
        l[j * m + j] = std::sqrt(d);
        for (std::size_t i = j + 1; i < m; ++i) {
            double v = a[idx[i] * n + idx[j]];
            for (std::size_t k = 0; k < j; ++k) {
                v -= l[i * m + k] * l[j * m + k];
            }
            l[i * m + j] = v / l[j * m + j];
        }
    }
    return true;
}

void putSet(ByteWriter& w, const StoredParameterSet& s) {  // always the current format
    w.u64(s.version);
    w.u32(s.sensorId);
    w.str(s.model);
    for (double v : s.matrix) {
        w.f64(v);
    }
    for (double v : s.offset_S_nT) {
        w.f64(v);
    }
    w.u32(static_cast<std::uint32_t>(s.hk.size()));
    for (const auto& t : s.hk) {
        w.u32(t.channel);
        for (double v : t.coeff_S_nT_per_unit) {
            w.f64(v);
        }
    }
    w.u32(static_cast<std::uint32_t>(s.sigma.size()));
    for (double v : s.sigma) {
        w.f64(v);
    }
    w.u8(static_cast<std::uint8_t>(s.origin));
    w.str(s.reason);
    w.f64(s.activated_unix_s);
    w.f64(s.validationRms_nT);
    w.u64(s.parentVersion);
    w.f64(s.created_unix_s);
    putQuality(w, s.quality);  // format 3
}

void putOptionalSet(ByteWriter& w, const std::optional<StoredParameterSet>& s) {
    w.boolean(s.has_value());
    if (s) {
        putSet(w, *s);
    }
}

StoredParameterSet getSet(ByteReader& r, std::uint16_t formatVersion) {
    StoredParameterSet s;
    s.version = r.u64();
    s.sensorId = r.u32();
    s.model = r.str();
    for (double& v : s.matrix) {
        v = r.f64();
    }
    for (double& v : s.offset_S_nT) {
        v = r.f64();
    }
    const std::uint32_t nHk = r.count(4 + 24);
    for (std::uint32_t i = 0; i < nHk && r.ok(); ++i) {
        HkTerm t;
        t.channel = r.u32();
        for (double& v : t.coeff_S_nT_per_unit) {
            v = r.f64();
        }
        s.hk.push_back(t);
    }
    const std::uint32_t nSigma = r.count(8);
    for (std::uint32_t i = 0; i < nSigma && r.ok(); ++i) {
        s.sigma.push_back(r.f64());
    }
    const std::uint8_t origin = r.u8();
    s.origin = origin <= static_cast<std::uint8_t>(ParamOrigin::RESTORED)
                   ? static_cast<ParamOrigin>(origin)
                   : ParamOrigin::UNKNOWN;
    s.reason = r.str();
    s.activated_unix_s = r.f64();
    s.validationRms_nT = r.f64();
    if (formatVersion >= 2) {
        s.parentVersion = r.u64();
        s.created_unix_s = r.f64();
    }
    if (formatVersion >= 3) {
        s.quality = getQuality(r);  // older formats: quality unknown
    }
    return s;
}

}  // namespace

Result<void> validateStoredSet(const StoredParameterSet& set,
                               std::optional<std::uint32_t> sensorId) {
    const auto bad = [&](const std::string& what) -> Result<void> {
        return fail(ErrorCode::INVALID_ARGUMENT, "v" + std::to_string(set.version) + ": " + what);
    };
    if (set.version == 0) {
        return bad("version 0 (versions start at 1)");
    }
    if (set.version >= MAX_RESTORED_VERSION) {
        return bad("version above 2^62 (the next one would wrap)");
    }
    if (sensorId && set.sensorId != *sensorId) {
        return bad("sensor_id " + std::to_string(set.sensorId) + " is not the configured " +
                   std::to_string(*sensorId));
    }
    std::string_view base = set.model;
    if (base.size() > 3 && base.substr(base.size() - 3) == "+hk") {
        base.remove_suffix(3);
    }
    if (base != "bias" && base != "diag" && base != "sym") {
        std::string shown;  // the model may hold anything: show it escaped
        for (const char c : set.model.substr(0, 32)) {
            const auto u = static_cast<unsigned char>(c);
            if (u < 0x20 || u == 0x7f) {
                char hex[8];
                std::snprintf(hex, sizeof hex, "\\x%02x", u);
                shown += hex;
            } else {
                shown += c;
            }
        }
        return bad("model '" + shown + "' is not bias, diag or sym (+hk)");
    }
    const auto finiteWithin = [](double v, double limit) {
        return std::isfinite(v) && std::abs(v) <= limit;
    };
    for (std::size_t i = 0; i < set.matrix.size(); ++i) {
        if (!finiteWithin(set.matrix[i], 100.0)) {
            return bad("M" + std::to_string(i / 3 + 1) + std::to_string(i % 3 + 1) + "=" +
                       std::to_string(set.matrix[i]) + " not finite or above 100");
        }
    }
    const char* axis[] = {"o_x", "o_y", "o_z"};
    for (std::size_t i = 0; i < 3; ++i) {
        if (!finiteWithin(set.offset_S_nT[i], 2e6)) {
            return bad(std::string(axis[i]) + "=" + std::to_string(set.offset_S_nT[i]) +
                       " nT not finite or above 2e6");
        }
    }
    if (set.hk.size() > 4) {
        return bad(std::to_string(set.hk.size()) + " hk terms (at most 4)");
    }
    for (std::size_t k = 0; k < set.hk.size(); ++k) {
        for (const double c : set.hk[k].coeff_S_nT_per_unit) {
            if (!finiteWithin(c, 1e7)) {
                return bad("hk term " + std::to_string(k) + " coefficient " + std::to_string(c) +
                           " not finite or above 1e7");
            }
        }
    }
    const auto& m = set.matrix;
    const double det = m[0] * (m[4] * m[8] - m[5] * m[7]) - m[1] * (m[3] * m[8] - m[5] * m[6]) +
                       m[2] * (m[3] * m[7] - m[4] * m[6]);
    if (!(std::abs(det) >= 1e-6)) {
        return bad("M is singular (det " + std::to_string(det) + ")");
    }
    return {};
}

Result<void> validateStoredQuality(const StoredQuality& q, std::string_view setModel) {
    const auto bad = [](const std::string& what) -> Result<void> {
        return fail(ErrorCode::INVALID_ARGUMENT, "quality " + what);
    };
    // The numbers mirror calib::ModelKind, calib::MAX_HK and policy::Estimator (the store does
    // not link them): bias 3, diag 6, sym 9 parameters, 3 per hk channel.
    static constexpr const char* KINDS[] = {"bias", "diag", "sym"};
    if (q.modelKind > 2) {
        return bad("model kind " + std::to_string(q.modelKind) + " is not bias, diag or sym");
    }
    if (q.hkCount > 8) {
        return bad(std::to_string(q.hkCount) + " hk channels (at most 8)");
    }
    if (q.estimator > 6) {
        return bad("estimator " + std::to_string(q.estimator) + " unknown");
    }
    std::string_view base = setModel;
    const bool setHk = base.size() > 3 && base.substr(base.size() - 3) == "+hk";
    if (setHk) {
        base.remove_suffix(3);
    }
    const int setRank = base == "bias" ? 0 : base == "diag" ? 1 : 2;
    if (static_cast<int>(q.modelKind) > setRank || (q.hkCount > 0 && !setHk)) {
        return bad(std::string("model ") + KINDS[q.modelKind] +
                   (q.hkCount > 0 ? "+hk" + std::to_string(q.hkCount) : "") +
                   " is richer than the set's '" + std::string(setModel) + "'");
    }
    const auto finite = [](double v) { return std::isfinite(v); };
    const auto stats = [&](const StoredResidualStats& s, const char* name) -> Result<void> {
        if (!finite(s.mean_nT) || !finite(s.meanAbs_nT) || !finite(s.rms_nT) || !finite(s.max_nT) ||
            s.meanAbs_nT < 0.0 || s.rms_nT < 0.0 || s.max_nT < 0.0) {
            return bad(std::string(name) + " statistics not finite or negative (rms " +
                       std::to_string(s.rms_nT) + " nT)");
        }
        return {};
    };
    if (auto ok = stats(q.train, "train"); !ok) {
        return ok;
    }
    if (auto ok = stats(q.val, "validation"); !ok) {
        return ok;
    }
    if (!finite(q.trainStart_unix_s) || !finite(q.trainEnd_unix_s)) {
        return bad("training window times not finite");
    }
    if (!q.known) {
        if (!q.sigma.empty() || !q.covariance.empty() || !q.weakestDirection.empty()) {
            return bad("not known but carries sigma, covariance or weakest direction");
        }
        return {};
    }
    const std::size_t p = static_cast<std::size_t>(3 * (q.modelKind + 1) + 3 * q.hkCount);
    if (q.sigma.size() != p || q.covariance.size() != p * p || q.weakestDirection.size() != p) {
        return bad("sizes sigma " + std::to_string(q.sigma.size()) + ", covariance " +
                   std::to_string(q.covariance.size()) + ", weakest direction " +
                   std::to_string(q.weakestDirection.size()) + " are not " + std::to_string(p) +
                   ", " + std::to_string(p * p) + ", " + std::to_string(p) + " for " +
                   KINDS[q.modelKind] + (q.hkCount > 0 ? "+hk" : ""));
    }
    for (std::size_t i = 0; i < p; ++i) {
        if (!finite(q.sigma[i]) || q.sigma[i] < 0.0) {
            return bad("sigma[" + std::to_string(i) + "]=" + std::to_string(q.sigma[i]) +
                       " not finite or negative");
        }
        if (!finite(q.weakestDirection[i])) {
            return bad("weakest direction[" + std::to_string(i) + "] not finite");
        }
    }
    for (std::size_t i = 0; i < p * p; ++i) {
        if (!finite(q.covariance[i])) {
            return bad("covariance[" + std::to_string(i / p) + "][" + std::to_string(i % p) +
                       "] not finite");
        }
    }
    for (std::size_t i = 0; i < p; ++i) {
        for (std::size_t j = 0; j < i; ++j) {
            const double a = q.covariance[i * p + j], b = q.covariance[j * p + i];
            if (std::abs(a - b) > 1e-9 * std::max(std::abs(a), std::abs(b))) {
                return bad("covariance not symmetric at [" + std::to_string(i) + "][" +
                           std::to_string(j) + "]");
            }
        }
    }
    // An undetermined parameter's variance is a placeholder (1e30 from calib::safeInverse): it
    // must be positive, and positive definiteness is checked on the determined block, whose
    // numbers rounding against the placeholder would otherwise swamp.
    std::vector<bool> determined(p, true);
    for (std::size_t i = 0; i < p && i < 64; ++i) {
        determined[i] = ((q.undetermined >> i) & 1U) == 0;
        if (!determined[i] && !(q.covariance[i * p + i] > 0.0)) {
            return bad("covariance[" + std::to_string(i) + "][" + std::to_string(i) +
                       "] of an undetermined parameter not positive");
        }
    }
    if (!positiveDefinite(q.covariance, p, determined)) {
        return bad("covariance not positive definite");
    }
    if (std::isnan(q.conditionNumber) || q.conditionNumber < 0.0 || !finite(q.sigmaInflation) ||
        q.sigmaInflation <= 0.0) {
        return bad("condition number " + std::to_string(q.conditionNumber) +
                   " or sigma inflation " + std::to_string(q.sigmaInflation) + " invalid");
    }
    return {};
}

std::string_view toString(FileFault f) noexcept {
    switch (f) {
        case FileFault::NONE:
            return "ok";
        case FileFault::MISSING:
            return "missing";
        case FileFault::READ_ERROR:
            return "read error";
        case FileFault::TRUNCATED:
            return "truncated";
        case FileFault::BAD_MAGIC:
            return "not a state file";
        case FileFault::BAD_CHECKSUM:
            return "checksum mismatch";
        case FileFault::WRONG_VERSION:
            return "unsupported format version";
        case FileFault::WRONG_KIND:
            return "wrong record kind";
        case FileFault::UNDECODABLE:
            return "malformed payload";
    }
    return "?";
}

std::string_view toString(LoadOutcome o) noexcept {
    switch (o) {
        case LoadOutcome::FRESH:
            return "fresh";
        case LoadOutcome::PRIMARY:
            return "loaded";
        case LoadOutcome::FELL_BACK:
            return "fell back to .prev";
        case LoadOutcome::NO_GOOD_COPY:
            return "no good copy";
    }
    return "?";
}

void sealStateFile(std::span<std::uint8_t> file, std::uint16_t formatVersion, std::uint16_t kind,
                   std::uint64_t generation) noexcept {
    if (file.size() < HEADER_SIZE + TRAILER_SIZE) {
        return;  // not a framed buffer (a caller bug); checkStateFile would refuse it
    }
    const std::size_t body = file.size() - TRAILER_SIZE;
    std::copy(std::begin(MAGIC), std::end(MAGIC), file.begin());
    putLe(file, 8, formatVersion, 2);
    putLe(file, 10, kind, 2);
    putLe(file, 12, 0, 4);
    putLe(file, 16, generation, 8);
    putLe(file, 24, body - HEADER_SIZE, 8);
    putLe(file, body, crc32(file.first(body)), 4);
}

std::vector<std::uint8_t> encodeStateFile(std::uint16_t formatVersion, std::uint16_t kind,
                                          std::uint64_t generation,
                                          std::span<const std::uint8_t> payload) {
    std::vector<std::uint8_t> file(HEADER_SIZE + payload.size() + TRAILER_SIZE);
    std::copy(payload.begin(), payload.end(),
              file.begin() + static_cast<std::ptrdiff_t>(HEADER_SIZE));
    sealStateFile(file, formatVersion, kind, generation);
    return file;
}

FileFault checkStateFile(std::span<const std::uint8_t> file, std::uint16_t expectedKind,
                         std::span<const std::uint8_t>& payload, std::uint64_t& generation) {
    std::uint16_t formatVersion = 0;
    return checkStateFile(file, expectedKind, payload, generation, formatVersion);
}

FileFault checkStateFile(std::span<const std::uint8_t> file, std::uint16_t expectedKind,
                         std::span<const std::uint8_t>& payload, std::uint64_t& generation,
                         std::uint16_t& formatVersion) {
    if (file.size() < HEADER_SIZE + TRAILER_SIZE) {
        return file.size() >= sizeof MAGIC && std::memcmp(file.data(), MAGIC, sizeof MAGIC) != 0
                   ? FileFault::BAD_MAGIC
                   : FileFault::TRUNCATED;
    }
    if (std::memcmp(file.data(), MAGIC, sizeof MAGIC) != 0) {
        return FileFault::BAD_MAGIC;
    }
    ByteReader h(file.subspan(sizeof MAGIC, HEADER_SIZE - sizeof MAGIC));
    const std::uint16_t version = h.u16();
    const std::uint16_t kind = h.u16();
    (void)h.u32();
    const std::uint64_t gen = h.u64();
    const std::uint64_t len = h.u64();
    const std::size_t available = file.size() - HEADER_SIZE - TRAILER_SIZE;
    if (len > available) {
        return FileFault::TRUNCATED;
    }
    if (len < available) {
        // Trailing garbage, or a length field hit by a bit flip: the CRC would be misplaced.
        return FileFault::BAD_CHECKSUM;
    }
    const std::size_t body = HEADER_SIZE + static_cast<std::size_t>(len);
    ByteReader t(file.subspan(body, TRAILER_SIZE));
    if (crc32(file.first(body)) != t.u32()) {
        return FileFault::BAD_CHECKSUM;
    }
    if (version < StateStore::MIN_FORMAT_VERSION || version > StateStore::FORMAT_VERSION) {
        return FileFault::WRONG_VERSION;
    }
    if (kind != expectedKind) {
        return FileFault::WRONG_KIND;
    }
    payload = file.subspan(HEADER_SIZE, static_cast<std::size_t>(len));
    generation = gen;
    formatVersion = version;
    return FileFault::NONE;
}

StateStore::StateStore(FileSystem& fs, StoreOptions options)
    : m_fs(fs), m_options(std::move(options)) {
    m_options.historyLen = std::max<std::size_t>(m_options.historyLen, 1);
    m_options.commandHistoryLen = std::max<std::size_t>(m_options.commandHistoryLen, 1);
    std::vector<WriteTarget> targets;
    for (std::size_t i = 0; i < RECORD_COUNT; ++i) {
        const auto id = static_cast<RecordId>(i);
        targets.push_back({path(id, ""), kindOf(id), 0, false});
    }
    m_writer = std::make_unique<StateWriter>(m_fs, m_options.dir, std::move(targets),
                                             m_options.backgroundWrites);
}

StateStore::~StateStore() = default;

std::string_view StateStore::fileName(RecordId id) noexcept {
    switch (id) {
        case RecordId::PARAMS:
            return "params.bin";
        case RecordId::ESTIMATORS:
            return "estimators.bin";
        case RecordId::COMMANDS:
            return "commands.bin";
    }
    return "unknown.bin";
}

std::string StateStore::path(RecordId id, std::string_view suffix) const {
    return m_options.dir + "/" + std::string(fileName(id)) + std::string(suffix);
}

void StateStore::validateRestored() {
    const auto noteVersion = [&](std::uint64_t v) {
        if (v < MAX_RESTORED_VERSION) {
            m_refusedMaxVersion = std::max(m_refusedMaxVersion, v);
        }
    };
    const auto check = [&](std::optional<StoredParameterSet>& slot, const char* name) {
        if (!slot) {
            return;
        }
        if (auto ok = validateStoredSet(*slot, m_options.sensorId); !ok) {
            noteVersion(slot->version);
            m_refused.push_back(std::string(name) + " set " + ok.error().message + ": dropped");
            slot.reset();
        }
    };
    for (auto it = m_history.begin(); it != m_history.end();) {
        if (auto ok = validateStoredSet(*it, m_options.sensorId); !ok) {
            noteVersion(it->version);
            m_refused.push_back("previous set " + ok.error().message + ": dropped");
            it = m_history.erase(it);
        } else {
            ++it;
        }
    }
    if (m_active) {
        if (auto ok = validateStoredSet(*m_active, m_options.sensorId); !ok) {
            noteVersion(m_active->version);
            std::string line = "active set " + ok.error().message + ": ";
            if (!m_history.empty()) {
                line += "previous v" + std::to_string(m_history.front().version) + " is active";
                m_active = std::move(m_history.front());
                m_history.pop_front();
            } else {
                line += "the factory set is active";
                m_active.reset();
            }
            m_refused.push_back(std::move(line));
        }
    }
    check(m_candidate, "candidate");
    check(m_ground, "ground");
    check(m_learned, "learned");
    // A quality block that fails its checks is dropped, the set kept (quality unknown): σ that
    // cannot be trusted is worse than none, a good set is still good.
    const auto checkQuality = [&](std::optional<StoredParameterSet>& slot, const char* name) {
        if (slot && slot->quality) {
            if (auto ok = validateStoredQuality(*slot->quality, slot->model); !ok) {
                m_refused.push_back(std::string(name) + " set v" + std::to_string(slot->version) +
                                    " " + ok.error().message +
                                    ": dropped (the set is kept, quality unknown)");
                slot->quality.reset();
            }
        }
    };
    checkQuality(m_active, "active");
    checkQuality(m_candidate, "candidate");
    checkQuality(m_ground, "ground");
    checkQuality(m_learned, "learned");
    for (auto& h : m_history) {
        std::optional<StoredParameterSet> slot = std::move(h);
        checkQuality(slot, "previous");
        h = std::move(*slot);
    }
    for (auto it = m_commands.begin(); it != m_commands.end();) {
        if (it->paramVersion >= MAX_RESTORED_VERSION) {
            m_refused.push_back("command " + std::to_string(it->commandId) +
                                ": param version above 2^62: dropped");
            it = m_commands.erase(it);
        } else {
            ++it;
        }
    }
}

bool StateStore::open() {
    // Reads are synchronous; nothing may be in flight while the files are read (open() is
    // called once, before any write, but a second call must not race the I/O thread).
    (void)m_writer->waitIdle(m_options.flushTimeout_s);
    bool clean = true;
    if (auto made = m_fs.makeDirs(m_options.dir); !made) {
        clean = false;
        m_dirError = made.error().message;
    }
    for (std::size_t i = 0; i < RECORD_COUNT; ++i) {
        const auto id = static_cast<RecordId>(i);
        load(id);
        const auto& s = m_status[i];
        clean = clean && (s.outcome == LoadOutcome::PRIMARY || s.outcome == LoadOutcome::FRESH) &&
                s.primaryFault != FileFault::READ_ERROR;
        if (m_promoteTmp[i]) {
            // Finish the interrupted rotation; if the rename fails the next write replaces the
            // file anyway (its content is in memory), so the result only matters for the log.
            const bool moved = m_fs.rename(path(id, ".tmp"), path(id, "")).has_value() &&
                               m_fs.syncDir(m_options.dir).has_value();
            m_status[i].primaryFault = moved ? FileFault::NONE : FileFault::MISSING;
            m_promoteTmp[i] = false;
        } else {
            (void)m_fs.remove(path(id, ".tmp"));  // a stale temp file from an interrupted write
        }
        m_writer->setTarget(
            i, {path(id, ""), kindOf(id), s.generation, s.primaryFault == FileFault::NONE});
    }
    m_refused.clear();
    m_refusedMaxVersion = 0;
    validateRestored();
    m_writer->start();  // now, from the normal-priority start-up thread (see StateWriter::start)
    return clean && m_refused.empty();
}

void StateStore::load(RecordId id) {
    auto& st = m_status[idx(id)];
    clear(id);
    const auto tryCopy = [&](std::string_view suffix, std::uint64_t& gen) -> FileFault {
        auto bytes = m_fs.readFile(path(id, suffix));
        if (!bytes) {
            if (bytes.error().code == ErrorCode::NOT_FOUND) {
                return FileFault::MISSING;
            }
            st.lastError = bytes.error().message;
            return FileFault::READ_ERROR;
        }
        std::span<const std::uint8_t> payload;
        std::uint16_t version = 0;
        const FileFault f = checkStateFile(*bytes, kindOf(id), payload, gen, version);
        if (f != FileFault::NONE) {
            return f;
        }
        if (!decode(id, payload, version)) {
            clear(id);
            return FileFault::UNDECODABLE;
        }
        return FileFault::NONE;
    };
    std::uint64_t gen = 0;
    st.primaryFault = tryCopy("", gen);
    if (st.primaryFault == FileFault::NONE) {
        st.outcome = LoadOutcome::PRIMARY;
        st.prevFault = FileFault::NONE;  // not checked: not needed
        st.generation = gen;
        return;
    }
    if (st.primaryFault == FileFault::MISSING) {
        // A write killed between its two renames (current → .prev, .tmp → current) leaves no
        // current file and a complete, fsynced .tmp that is newer than .prev: that write, not a
        // fault. open() renames it into place.
        std::uint64_t tmpGen = 0;
        if (tryCopy(".tmp", tmpGen) == FileFault::NONE) {
            std::uint64_t prevGen = 0;
            const auto prevBytes = m_fs.readFile(path(id, ".prev"));
            std::span<const std::uint8_t> prevPayload;
            const bool prevOk = prevBytes && checkStateFile(*prevBytes, kindOf(id), prevPayload,
                                                            prevGen) == FileFault::NONE;
            if (!prevOk || tmpGen > prevGen) {
                st.outcome = LoadOutcome::PRIMARY;
                st.primaryFault = FileFault::NONE;
                st.prevFault = prevOk ? FileFault::NONE : FileFault::MISSING;
                st.generation = tmpGen;
                m_promoteTmp[idx(id)] = true;
                return;
            }
            clear(id);  // an older .tmp than .prev: not the interrupted rotation
        }
    }
    st.prevFault = tryCopy(".prev", gen);
    if (st.prevFault == FileFault::NONE) {
        st.outcome = LoadOutcome::FELL_BACK;
        st.generation = gen;
    } else if (st.primaryFault == FileFault::MISSING && st.prevFault == FileFault::MISSING) {
        st.outcome = LoadOutcome::FRESH;
    } else {
        st.outcome = LoadOutcome::NO_GOOD_COPY;
    }
}

void StateStore::clear(RecordId id) {
    switch (id) {
        case RecordId::PARAMS:
            m_active.reset();
            m_candidate.reset();
            m_history.clear();
            m_ground.reset();
            m_learned.reset();
            m_policyMode.reset();
            break;
        case RecordId::ESTIMATORS:
            m_estimators.clear();
            break;
        case RecordId::COMMANDS:
            m_commands.clear();
            break;
    }
}

void StateStore::encode(RecordId id, std::vector<std::uint8_t>& out) const {
    static constexpr std::uint8_t HEADER_ROOM[HEADER_SIZE] = {};
    ByteWriter w(std::move(out));
    w.raw(HEADER_ROOM);  // framed in place by the I/O thread (sealStateFile), without a copy
    switch (id) {
        case RecordId::PARAMS:
            w.boolean(m_active.has_value());
            if (m_active) {
                putSet(w, *m_active);
            }
            w.boolean(m_candidate.has_value());
            if (m_candidate) {
                putSet(w, *m_candidate);
            }
            w.u32(static_cast<std::uint32_t>(m_history.size()));
            for (const auto& s : m_history) {
                putSet(w, s);
            }
            // format 2
            putOptionalSet(w, m_ground);
            putOptionalSet(w, m_learned);
            w.boolean(m_policyMode.has_value());
            w.u8(m_policyMode.value_or(0));
            break;
        case RecordId::ESTIMATORS:
            w.u32(static_cast<std::uint32_t>(m_estimators.size()));
            for (const auto& b : m_estimators) {
                w.str(b.name);
                w.u32(b.schemaVersion);
                w.bytes(b.data);
            }
            break;
        case RecordId::COMMANDS:
            w.u32(static_cast<std::uint32_t>(m_commands.size()));
            for (const auto& c : m_commands) {
                w.u64(c.commandId);
                w.str(c.kind);
                w.boolean(c.accepted);
                w.u32(c.reasonCode);
                w.str(c.message);
                w.u64(c.paramVersion);
                w.f64(c.time_unix_s);
            }
            break;
    }
    w.u32(0);  // the CRC's room
    out = w.take();
}

bool StateStore::decode(RecordId id, std::span<const std::uint8_t> payload,
                        std::uint16_t formatVersion) {
    ByteReader r(payload);
    switch (id) {
        case RecordId::PARAMS: {
            if (r.boolean()) {
                m_active = getSet(r, formatVersion);
            }
            if (r.boolean()) {
                m_candidate = getSet(r, formatVersion);
            }
            const std::uint32_t n = r.count(64);
            for (std::uint32_t i = 0; i < n && r.ok(); ++i) {
                m_history.push_back(getSet(r, formatVersion));
            }
            while (m_history.size() > m_options.historyLen) {
                m_history.pop_back();
            }
            if (formatVersion >= 2) {
                if (r.boolean()) {
                    m_ground = getSet(r, formatVersion);
                }
                if (r.boolean()) {
                    m_learned = getSet(r, formatVersion);
                }
                const bool hasMode = r.boolean();
                const std::uint8_t mode = r.u8();
                if (hasMode) {
                    m_policyMode = mode;
                }
            } else {
                // Format 1 had no learned slot: magcald kept the estimator's checkpoint in the
                // candidate slot. It is the learned set, not a set awaiting "activate".
                m_learned = std::move(m_candidate);
                m_candidate.reset();
            }
            break;
        }
        case RecordId::ESTIMATORS: {
            const std::uint32_t n = r.count(12);
            for (std::uint32_t i = 0; i < n && r.ok(); ++i) {
                EstimatorBlob b;
                b.name = r.str();
                b.schemaVersion = r.u32();
                b.data = r.bytes();
                m_estimators.push_back(std::move(b));
            }
            break;
        }
        case RecordId::COMMANDS: {
            const std::uint32_t n = r.count(33);
            for (std::uint32_t i = 0; i < n && r.ok(); ++i) {
                CommandRecord c;
                c.commandId = r.u64();
                c.kind = r.str();
                c.accepted = r.boolean();
                c.reasonCode = r.u32();
                c.message = r.str();
                c.paramVersion = r.u64();
                c.time_unix_s = r.f64();
                m_commands.push_back(std::move(c));
            }
            while (m_commands.size() > m_options.commandHistoryLen) {
                m_commands.pop_front();
            }
            break;
        }
    }
    return r.finished();
}

Result<void> StateStore::persist(RecordId id, double now_s, bool ignoreBackoff) {
    const std::size_t i = idx(id);
    absorb(i);
    auto& st = m_status[i];
    ++m_changeSeq[i];  // every mutator comes here, also in backoff (the retry writes it)
    if (st.dirty && !ignoreBackoff && now_s < st.nextRetry_s) {
        m_unsubmitted[i] = true;  // service() hands it over when the backoff expires
        return fail(ErrorCode::IO_ERROR,
                    std::string(fileName(id)) + " not written: storage failing (" + st.lastError +
                        "); next retry in " + std::to_string(st.nextRetry_s - now_s) + " s");
    }
    // The caller's whole cost: encode into the reused buffer, swap it into the writer's slot.
    encode(id, m_encoded[i]);
    (void)m_writer->submit(i, m_encoded[i], now_s, m_changeSeq[i]);
    m_unsubmitted[i] = false;
    absorb(i, !m_options.backgroundWrites);  // inline: the write's result is there already
    if (!m_options.backgroundWrites) {
        if (st.failedWrites > 0) {  // the inline write's own error, as before
            return fail(m_lastErrorCode[i], st.lastError);
        }
        return {};
    }
    if (st.failedWrites > 0 || !m_dirError.empty()) {
        // Handed over, but the last write of this record (or the directory) failed: say so now
        // rather than when the I/O thread reports this write.
        return fail(ErrorCode::IO_ERROR,
                    std::string(fileName(id)) + " not persisted yet: storage failing (" +
                        (st.failedWrites > 0 ? st.lastError : "directory unusable: " + m_dirError) +
                        ")");
    }
    return {};
}

void StateStore::absorb(std::size_t i, bool wait) const {
    auto& st = m_status[i];
    WriteResult r;
    if (m_writer->poll(i, m_seenSeq[i], r, wait)) {
        m_seenSeq[i] = r.seq;
        m_durableSeq[i] = std::max(m_durableSeq[i], r.durableTicket);
        st.generation = r.generation;
        st.failedWrites = r.consecutiveFailures;
        if (r.ok) {
            m_dirError.clear();
            st.lastError.clear();
            st.nextRetry_s = 0.0;
            // Still dirty if memory changed in backoff after this write was handed over.
            st.dirty = m_unsubmitted[i];
        } else {
            st.dirty = true;
            st.lastError = r.error.message;
            m_lastErrorCode[i] = r.error.code;
            double delay = m_options.retryInitial_s;
            for (std::uint32_t k = 1; k < r.consecutiveFailures && delay < m_options.retryMax_s;
                 ++k) {
                delay *= 2.0;
            }
            // From the hand-over that failed, as the inline write scheduled it.
            st.nextRetry_s = r.submitted_s + std::min(delay, m_options.retryMax_s);
        }
    }
    st.coalescedWrites = m_writer->coalesced(i);
    st.writePending = m_writer->busy(i);
}

void StateStore::absorbAll(bool wait) const {
    for (std::size_t i = 0; i < RECORD_COUNT; ++i) {
        absorb(i, wait);
    }
}

Result<void> StateStore::activate(StoredParameterSet set, double now_s) {
    if (m_active) {
        m_history.push_front(std::move(*m_active));
        while (m_history.size() > m_options.historyLen) {
            m_history.pop_back();
        }
    }
    m_active = std::move(set);
    return persist(RecordId::PARAMS, now_s, false);
}

Result<void> StateStore::revertTo(std::size_t index, double now_s) {
    if (index >= m_history.size()) {
        return fail(ErrorCode::INVALID_ARGUMENT, "no parameter set " + std::to_string(index) +
                                                     " in a history of " +
                                                     std::to_string(m_history.size()));
    }
    StoredParameterSet target = m_history[index];
    m_history.erase(m_history.begin() + static_cast<std::ptrdiff_t>(index));
    return activate(std::move(target), now_s);
}

Result<void> StateStore::setCandidate(std::optional<StoredParameterSet> set, double now_s) {
    m_candidate = std::move(set);
    return persist(RecordId::PARAMS, now_s, false);
}

Result<void> StateStore::setLearned(std::optional<StoredParameterSet> set, double now_s) {
    m_learned = std::move(set);
    return persist(RecordId::PARAMS, now_s, false);
}

Result<void> StateStore::replacePolicyState(PolicySnapshot snapshot, double now_s) {
    m_active = std::move(snapshot.active);
    m_history = std::move(snapshot.history);
    while (m_history.size() > m_options.historyLen) {
        m_history.pop_back();
    }
    m_candidate = std::move(snapshot.candidate);
    m_ground = std::move(snapshot.ground);
    m_policyMode = snapshot.mode;
    return persist(RecordId::PARAMS, now_s, false);
}

Result<void> StateStore::saveEstimators(std::vector<EstimatorBlob> blobs, double now_s) {
    m_estimators = std::move(blobs);
    return persist(RecordId::ESTIMATORS, now_s, false);
}

const CommandRecord* StateStore::findCommand(std::uint64_t commandId) const noexcept {
    for (const auto& c : m_commands) {
        if (c.commandId == commandId) {
            return &c;
        }
    }
    return nullptr;
}

Result<void> StateStore::recordCommand(CommandRecord record, double now_s) {
    m_commands.push_back(std::move(record));
    while (m_commands.size() > m_options.commandHistoryLen) {
        m_commands.pop_front();
    }
    return persist(RecordId::COMMANDS, now_s, false);
}

bool StateStore::service(double now_s) {
    bool clean = true;
    for (std::size_t i = 0; i < RECORD_COUNT; ++i) {
        absorb(i);
        const auto& st = m_status[i];
        // A retry waits for a write of the same record still in flight (its result decides),
        // unless memory changed since that write was handed over.
        if (st.dirty && now_s >= st.nextRetry_s && (m_unsubmitted[i] || !st.writePending)) {
            (void)persist(static_cast<RecordId>(i), now_s, false);
        }
        clean = clean && !st.dirty;
    }
    return clean;
}

bool StateStore::flush(double now_s) {
    for (std::size_t i = 0; i < RECORD_COUNT; ++i) {
        absorb(i);
        const auto& st = m_status[i];
        if (st.dirty && (m_unsubmitted[i] || !st.writePending)) {
            (void)persist(static_cast<RecordId>(i), now_s, true);
        }
    }
    const bool drained = m_writer->waitIdle(m_options.flushTimeout_s);
    m_flushTimedOut = !drained;
    absorbAll(true);
    return drained && std::none_of(m_status.begin(), m_status.end(),
                                   [](const RecordStatus& s) { return s.dirty; });
}

bool StateStore::waitForWrites(double timeout_s) {
    const bool idle = m_writer->waitIdle(timeout_s);
    m_flushTimedOut = m_flushTimedOut && !idle;
    absorbAll(true);
    return idle;
}

const RecordStatus& StateStore::status(RecordId id) const {
    absorb(idx(id));
    return m_status[idx(id)];
}

bool StateStore::durable(const DurabilityTicket& t) const {
    for (std::size_t i = 0; i < RECORD_COUNT; ++i) {
        if (m_durableSeq[i] < t[i]) {
            absorb(i);
        }
        if (m_durableSeq[i] < t[i]) {
            return false;
        }
    }
    return true;
}

bool StateStore::corruptionDetected() const noexcept {
    return !m_refused.empty() ||
           std::any_of(m_status.begin(), m_status.end(), [](const RecordStatus& s) {
               return s.outcome == LoadOutcome::FELL_BACK || s.outcome == LoadOutcome::NO_GOOD_COPY;
           });
}

bool StateStore::storageFailing() const {
    absorbAll();
    return !m_dirError.empty() ||
           std::any_of(m_status.begin(), m_status.end(),
                       [](const RecordStatus& s) { return s.failedWrites > 0; });
}

std::string StateStore::summary() const {
    absorbAll();
    std::string out = m_dirError.empty() ? "" : "directory unusable (" + m_dirError + ")";
    for (std::size_t i = 0; i < RECORD_COUNT; ++i) {
        const auto& s = m_status[i];
        const auto name = fileName(static_cast<RecordId>(i));
        if (s.outcome == LoadOutcome::FELL_BACK || s.outcome == LoadOutcome::NO_GOOD_COPY) {
            out += (out.empty() ? "" : "; ") + std::string(name) + " " +
                   std::string(toString(s.outcome)) + " (" + std::string(toString(s.primaryFault)) +
                   ")";
        }
        if (s.dirty) {
            out += (out.empty() ? "" : "; ") + std::string(name) + " not saved (" +
                   (s.lastError.empty() ? std::string("write pending") : s.lastError) + ")";
        }
    }
    for (const auto& r : m_refused) {
        out += (out.empty() ? "" : "; ") + std::string("restored ") + r;
    }
    if (m_flushTimedOut) {
        out += (out.empty() ? "" : "; ") + std::string("writes still in flight after ") +
               std::to_string(m_options.flushTimeout_s) + " s";
    }
    return out.empty() ? "state ok" : "state: " + out;
}

}  // namespace magcal::daemon
