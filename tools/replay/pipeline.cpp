/// @file pipeline.cpp
/// @brief The replay pipeline: read, uncalibrate, reference (threaded), screen, split, fit
/// (threaded across methods), compare.

#include <algorithm>
#include <atomic>
#include <charconv>
#include <chrono>
#include <cmath>
#include <numeric>
#include <random>
#include <string_view>
#include <thread>

#include <Eigen/LU>

#include "calib/calib.hpp"
#include "core/number_text.hpp"
#include "core/time.hpp"
#include "field/model_catalogue.hpp"
#include "geo/transformer.hpp"
#include "replay/replay.hpp"
#include "telemetry/telemetry_csv.hpp"

namespace magcal::replay {

namespace {

using Clock = std::chrono::steady_clock;

double secondsSince(Clock::time_point t0) {
    return std::chrono::duration<double>(Clock::now() - t0).count();
}

std::string_view trim(std::string_view s) {
    while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) {
        s.remove_prefix(1);
    }
    while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) {
        s.remove_suffix(1);
    }
    return s;
}

std::vector<std::string_view> splitList(std::string_view s, char sep) {
    std::vector<std::string_view> out;
    std::size_t start = 0;
    while (start <= s.size()) {
        const std::size_t p = s.find(sep, start);
        const std::size_t end = p == std::string_view::npos ? s.size() : p;
        out.push_back(trim(s.substr(start, end - start)));
        if (p == std::string_view::npos) {
            break;
        }
        start = p + 1;
    }
    return out;
}

Result<double> number(std::string_view text, const std::string& what) {
    double v = 0.0;
    const auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
    if (text.empty() || ec != std::errc() || ptr != text.data() + text.size() ||
        !std::isfinite(v)) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    what + ": '" + std::string(text) + "' is not a finite number");
    }
    return v;
}

geo::PositionFrame toGeoFrame(telemetry::PositionFrame f) {
    switch (f) {
        case telemetry::PositionFrame::GCRS:
            return geo::PositionFrame::GCRS;
        case telemetry::PositionFrame::TEME:
            return geo::PositionFrame::TEME;
        case telemetry::PositionFrame::ITRS:
            return geo::PositionFrame::ITRS;
        case telemetry::PositionFrame::GEODETIC:
            return geo::PositionFrame::GEODETIC;
    }
    return geo::PositionFrame::GCRS;
}

calib::RejectReason reasonOf(field::FieldStatus s) {
    switch (s) {
        case field::FieldStatus::OK:
            return calib::RejectReason::ACCEPTED;
        case field::FieldStatus::TIME_BEFORE_MODEL:
        case field::FieldStatus::TIME_AFTER_MODEL:
        case field::FieldStatus::NO_MODEL_FOR_TIME:
            return calib::RejectReason::TIME_OUTSIDE_MODEL;
        case field::FieldStatus::HEIGHT_BELOW_MODEL:
        case field::FieldStatus::HEIGHT_ABOVE_MODEL:
            return calib::RejectReason::ALTITUDE_OUTSIDE_MODEL;
        case field::FieldStatus::NON_FINITE_INPUT:
        case field::FieldStatus::LATITUDE_OUT_OF_RANGE:
            return calib::RejectReason::POSITION_MISSING;
    }
    return calib::RejectReason::POSITION_MISSING;
}

calib::RejectReason reasonOf(geo::FrameFault f) {
    return f == geo::FrameFault::TIME_OUT_OF_RANGE || f == geo::FrameFault::NON_FINITE_TIME
               ? calib::RejectReason::TIME_OUTSIDE_MODEL
               : calib::RejectReason::POSITION_MISSING;
}

/// A parsed --split.
struct SplitSpec {
    enum class Kind { RANDOM, DATE, ORBIT } kind{Kind::RANDOM};
    double a{0.7}, b{0.1}, c{0.2};  ///< fractions (random, orbit) or orbit counts
    std::uint64_t seed{1};
    double date_unix_s{0.0};
    bool orbitCounts{false};
    std::string text;
};

Result<SplitSpec> parseSplit(const std::string& text) {
    SplitSpec s;
    s.text = text;
    const std::size_t colon = text.find(':');
    if (colon == std::string::npos) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    "--split '" + text +
                        "': expected date:YYYY-MM-DD[,val=F], "
                        "random:TRAIN,VAL,TEST[,seed=N] or orbit:TRAIN,VAL,TEST");
    }
    const std::string kind = text.substr(0, colon);
    const auto parts = splitList(std::string_view(text).substr(colon + 1), ',');
    const std::string what = "--split '" + text + "'";
    if (kind == "date") {
        s.kind = SplitSpec::Kind::DATE;
        if (parts.empty() || parts[0].size() != 10) {
            return fail(ErrorCode::INVALID_ARGUMENT, what + ": the date must be YYYY-MM-DD");
        }
        auto t = time::parseIso8601(std::string(parts[0]) + "T00:00:00Z");
        if (!t) {
            return fail(ErrorCode::INVALID_ARGUMENT,
                        what + ": bad date '" + std::string(parts[0]) + "'");
        }
        s.date_unix_s = *t;
        s.b = 0.1;  // the paper: 675 train, 75 validation before the date
        for (std::size_t i = 1; i < parts.size(); ++i) {
            if (parts[i].substr(0, 4) == "val=") {
                auto v = number(parts[i].substr(4), what + " val");
                if (!v) {
                    return tl::unexpected(v.error());
                }
                if (!(*v >= 0.0 && *v < 1.0)) {
                    return fail(ErrorCode::INVALID_ARGUMENT, what + ": val must be in [0, 1)");
                }
                s.b = *v;
            } else if (parts[i].substr(0, 5) == "seed=") {
                auto v = number(parts[i].substr(5), what + " seed");
                if (!v || *v < 0) {
                    return fail(ErrorCode::INVALID_ARGUMENT, what + ": bad seed");
                }
                s.seed = static_cast<std::uint64_t>(*v);
            } else {
                return fail(ErrorCode::INVALID_ARGUMENT,
                            what + ": unknown item '" + std::string(parts[i]) + "'");
            }
        }
        return s;
    }
    if (kind != "random" && kind != "orbit") {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    what + ": unknown kind '" + kind + "' (date, random or orbit)");
    }
    s.kind = kind == "random" ? SplitSpec::Kind::RANDOM : SplitSpec::Kind::ORBIT;
    std::vector<double> f;
    for (const auto& p : parts) {
        if (p.substr(0, 5) == "seed=") {
            auto v = number(p.substr(5), what + " seed");
            if (!v || *v < 0) {
                return fail(ErrorCode::INVALID_ARGUMENT, what + ": bad seed");
            }
            s.seed = static_cast<std::uint64_t>(*v);
            continue;
        }
        auto v = number(p, what);
        if (!v) {
            return tl::unexpected(v.error());
        }
        if (*v < 0) {
            return fail(ErrorCode::INVALID_ARGUMENT, what + ": negative share");
        }
        f.push_back(*v);
    }
    if (f.size() != 3) {
        return fail(ErrorCode::INVALID_ARGUMENT, what + ": needs three shares TRAIN,VAL,TEST");
    }
    const double sum = f[0] + f[1] + f[2];
    if (!(sum > 0.0) || f[0] <= 0.0) {
        return fail(ErrorCode::INVALID_ARGUMENT, what + ": the train share must be positive");
    }
    // orbit: fractions when they add up to 1, otherwise whole-orbit counts.
    s.orbitCounts = s.kind == SplitSpec::Kind::ORBIT && std::abs(sum - 1.0) > 1e-9;
    if (s.kind == SplitSpec::Kind::RANDOM || !s.orbitCounts) {
        s.a = f[0] / sum;
        s.b = f[1] / sum;
        s.c = f[2] / sum;
    } else {
        s.a = f[0];
        s.b = f[1];
        s.c = f[2];
    }
    return s;
}

/// Which value of a row feeds an --hk regressor.
struct HkSource {
    enum class Kind { PAYLOAD, TEMP, ECLIPSE, HK } kind{Kind::HK};
    std::size_t index{0};
};

Result<std::vector<HkSource>> resolveHk(const std::vector<std::string>& names,
                                        const telemetry::Columns& cols, const std::string& file) {
    if (names.size() > calib::MAX_HK) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    "--hk: at most " + std::to_string(calib::MAX_HK) + " columns");
    }
    std::vector<HkSource> out;
    for (const auto& n : names) {
        HkSource s;
        if (n == "payload_current_a" && cols.hasPayloadCurrent) {
            s.kind = HkSource::Kind::PAYLOAD;
        } else if (n == "temp_c" && cols.hasTemp) {
            s.kind = HkSource::Kind::TEMP;
        } else if (n == "eclipse" && cols.hasEclipse) {
            s.kind = HkSource::Kind::ECLIPSE;
        } else {
            const auto it = std::find(cols.hk.begin(), cols.hk.end(), n);
            if (it == cols.hk.end()) {
                std::string have;
                if (cols.hasPayloadCurrent) {
                    have += " payload_current_a";
                }
                if (cols.hasTemp) {
                    have += " temp_c";
                }
                if (cols.hasEclipse) {
                    have += " eclipse";
                }
                for (const auto& h : cols.hk) {
                    have += " " + h;
                }
                return fail(ErrorCode::INVALID_ARGUMENT,
                            file + ":1: --hk column '" + n + "' is not in the header (regressors:" +
                                (have.empty() ? std::string(" none") : have) + ")");
            }
            s.index = static_cast<std::size_t>(it - cols.hk.begin());
        }
        out.push_back(s);
    }
    return out;
}

Result<calib::ModelKind> parseModel(const std::string& m) {
    if (m == "bias") {
        return calib::ModelKind::BIAS;
    }
    if (m == "diag") {
        return calib::ModelKind::DIAG;
    }
    if (m == "sym") {
        return calib::ModelKind::SYM;
    }
    return fail(ErrorCode::INVALID_ARGUMENT, "--model '" + m + "': expected bias, diag or sym");
}

const std::vector<std::string>& allMethods() {
    static const std::vector<std::string> m{"default", "sgd-b25s0", "sgd-b1sb", "sgd",
                                            "sgd-pre", "nlls",      "twostep",  "rls"};
    return m;
}

Result<std::vector<std::string>> parseMethods(const std::string& text) {
    std::vector<std::string> out;
    for (auto p : splitList(text, ',')) {
        if (p.empty()) {
            continue;
        }
        const std::string s(p);
        if (s == "all") {
            for (const auto& m : allMethods()) {
                if (std::find(out.begin(), out.end(), m) == out.end()) {
                    out.push_back(m);
                }
            }
            continue;
        }
        if (std::find(allMethods().begin(), allMethods().end(), s) == allMethods().end()) {
            return fail(ErrorCode::INVALID_ARGUMENT,
                        "--methods: unknown method '" + s +
                            "' (default, sgd-b25s0, sgd-b1sb, sgd, sgd-pre, nlls, twostep, rls, "
                            "all)");
        }
        if (std::find(out.begin(), out.end(), s) == out.end()) {
            out.push_back(s);
        }
    }
    return out;
}

std::uint64_t nameHash(std::string_view s) {
    std::uint64_t h = 1469598103934665603ULL;
    for (char c : s) {
        h = (h ^ static_cast<unsigned char>(c)) * 1099511628211ULL;
    }
    return h;
}

/// Re-runs the paper's epoch loop with calib::SgdStream to record the loss per epoch (fitSgd
/// keeps only the checkpoint). Same start, shuffling and seed as the fit; used for the plot.
void traceSgd(const calib::DataSplit& split, calib::ModelSpec spec, const calib::SgdConfig& cfg,
              std::uint64_t seed, const calib::CalibrationParams* start, SetResult& out) {
    calib::CalibrationParams startSet;
    if (cfg.start == calib::SgdStart::WARM && start != nullptr) {
        startSet = calib::project(*start, spec);
    }
    startSet.hkCount = spec.hkCount;
    calib::SgdStream stream(spec, cfg.stream, startSet);
    std::mt19937_64 rng(seed);
    std::vector<std::size_t> idx(split.train.size());
    std::iota(idx.begin(), idx.end(), std::size_t{0});
    out.lossTrain.push_back(calib::sgdLoss(split.train, startSet));
    out.lossVal.push_back(calib::sgdLoss(split.val, startSet));
    for (std::uint32_t epoch = 1; epoch <= cfg.epochs; ++epoch) {
        const double f = 1.0 / (1.0 + cfg.lrDecay * static_cast<double>(epoch - 1));
        stream.setLearningRates(cfg.stream.gainLearningRate * f, cfg.stream.biasLearningRate * f,
                                cfg.stream.hkLearningRate * f);
        if (cfg.shuffle) {
            std::shuffle(idx.begin(), idx.end(), rng);
        }
        for (std::size_t i : idx) {
            stream.update(split.train[i]);
        }
        stream.flush();
        const auto p = stream.params();
        out.lossTrain.push_back(calib::sgdLoss(split.train, p));
        out.lossVal.push_back(calib::sgdLoss(split.val, p));
        if (!std::isfinite(out.lossTrain.back())) {
            break;
        }
    }
}

/// The integrated autocorrelation time τ = 1 + 2 Σ ρ_k of the training residuals (in time
/// order), summed until ρ falls below 0.05 (at most 2000 lags). The reference error along an
/// orbit is correlated (external fields, model error), so N samples carry only N/τ independent
/// ones (calibration-notes §4.2, N_eff) and the white-noise covariance is inflated by τ.
double correlationTime(std::span<const calib::Observation> data,
                       const calib::CalibrationParams& p) {
    const std::size_t n = data.size();
    if (n < 20) {
        return 1.0;
    }
    std::vector<double> r(n);
    double mean = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
        r[i] = calib::apply(p, data[i]).norm() - data[i].refMagnitude_nT;
        mean += r[i];
    }
    mean /= static_cast<double>(n);
    double var = 0.0;
    for (double& v : r) {
        v -= mean;
        var += v * v;
    }
    if (!(var > 0.0)) {
        return 1.0;
    }
    double tau = 1.0;
    const std::size_t maxLag = std::min<std::size_t>(2000, n / 4);
    for (std::size_t k = 1; k <= maxLag; ++k) {
        double c = 0.0;
        for (std::size_t i = k; i < n; ++i) {
            c += r[i] * r[i - k];
        }
        const double rho = c / var;
        if (rho < 0.05) {
            break;
        }
        tau += 2.0 * rho;
    }
    return tau;
}

bool isDiagonal(const Eigen::Matrix3d& m) {
    return m(0, 1) == 0.0 && m(0, 2) == 0.0 && m(1, 0) == 0.0 && m(1, 2) == 0.0 && m(2, 0) == 0.0 &&
           m(2, 1) == 0.0;
}

}  // namespace

Result<void> checkOptions(const ReplayOptions& opts) {
    if (auto u = telemetry::parseMagUnit(opts.magUnit); !u) {
        return fail(ErrorCode::INVALID_ARGUMENT, "--mag-unit: " + u.error().message);
    }
    if (auto k = parseModel(opts.model); !k) {
        return tl::unexpected(k.error());
    }
    if (auto m = parseMethods(opts.methods); !m) {
        return tl::unexpected(m.error());
    }
    if (auto s = parseSplit(opts.split); !s) {
        return tl::unexpected(s.error());
    }
    if (opts.uncalibrate) {
        if (auto p = calib::parseSet(*opts.uncalibrate); !p) {
            return fail(ErrorCode::INVALID_ARGUMENT, "--uncalibrate: " + p.error().message);
        }
    }
    for (const auto& c : opts.compare) {
        const std::size_t eq = c.find('=');
        if (eq == std::string::npos || eq == 0) {
            return fail(ErrorCode::INVALID_ARGUMENT, "--compare '" + c + "': expected NAME=SET");
        }
        if (auto p = calib::parseSet(c.substr(eq + 1)); !p) {
            return fail(ErrorCode::INVALID_ARGUMENT,
                        "--compare '" + c.substr(0, eq) + "': " + p.error().message);
        }
    }
    if (opts.hk.size() > calib::MAX_HK) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    "--hk: at most " + std::to_string(calib::MAX_HK) + " columns");
    }
    return {};
}

Result<ReplayResult> runPipeline(const ReplayOptions& opts, const Progress& progress) {
    ReplayResult res;
    res.options = opts;
    res.rejects.assign(calib::REJECT_REASON_COUNT, 0);
    const std::string file = opts.file.string();

    // ---- options that can fail before any I/O
    auto unit = telemetry::parseMagUnit(opts.magUnit);
    if (!unit) {
        return fail(ErrorCode::INVALID_ARGUMENT, "--mag-unit: " + unit.error().message);
    }
    auto kind = parseModel(opts.model);
    if (!kind) {
        return tl::unexpected(kind.error());
    }
    auto methods = parseMethods(opts.methods);
    if (!methods) {
        return tl::unexpected(methods.error());
    }
    auto split = parseSplit(opts.split);
    if (!split) {
        return tl::unexpected(split.error());
    }
    std::optional<calib::CalibrationParams> existing;
    if (opts.uncalibrate) {
        auto p = calib::parseSet(*opts.uncalibrate);
        if (!p) {
            return fail(ErrorCode::INVALID_ARGUMENT, "--uncalibrate: " + p.error().message);
        }
        if (std::abs(p->matrix.determinant()) < 1e-12) {
            return fail(ErrorCode::INVALID_ARGUMENT,
                        "--uncalibrate '" + *opts.uncalibrate + "': the matrix is singular");
        }
        existing = *p;
    }
    std::vector<std::pair<std::string, calib::CalibrationParams>> compares;
    for (const auto& c : opts.compare) {
        const std::size_t eq = c.find('=');
        if (eq == std::string::npos || eq == 0) {
            return fail(ErrorCode::INVALID_ARGUMENT, "--compare '" + c + "': expected NAME=SET");
        }
        auto p = calib::parseSet(c.substr(eq + 1));
        if (!p) {
            return fail(ErrorCode::INVALID_ARGUMENT,
                        "--compare '" + c.substr(0, eq) + "': " + p.error().message);
        }
        compares.emplace_back(c.substr(0, eq), *p);
    }
    if (!(opts.sensorSigma_nT >= 0.0) || !std::isfinite(opts.sensorSigma_nT)) {
        return fail(ErrorCode::INVALID_ARGUMENT, "--sensor-sigma must be finite and >= 0");
    }
    const unsigned nThreads = std::max(1U, std::min(opts.threads, 64U));

    // ---- reference models
    std::vector<std::filesystem::path> overrides(opts.modelDirs.begin(), opts.modelDirs.end());
    const char* env = std::getenv("GEOGRAPHICLIB_MAGNETIC_PATH");
    const auto dirs = field::modelSearchPath(overrides, env != nullptr ? env : "");
    auto models = field::ModelSet::load(opts.fieldModel, dirs);
    if (!models) {
        return tl::unexpected(models.error());
    }

    // ---- read
    auto t0 = Clock::now();
    telemetry::ReaderOptions ropts;
    ropts.magUnit = *unit;
    ropts.strict = opts.strict;
    auto reader = telemetry::CsvReader::open(opts.file, ropts);
    if (!reader) {
        return tl::unexpected(reader.error());
    }
    const telemetry::Columns cols = reader->columns();
    auto hkSources = resolveHk(opts.hk, cols, file);
    if (!hkSources) {
        return tl::unexpected(hkSources.error());
    }
    res.hkNames = opts.hk;
    const auto nHk = static_cast<std::uint8_t>(hkSources->size());
    std::vector<std::array<double, 3>> pos;
    telemetry::Sample s;
    const Eigen::Matrix3d existingInverse =
        existing ? Eigen::Matrix3d(existing->matrix.inverse()) : Eigen::Matrix3d::Identity();
    for (;;) {
        auto got = reader->next(s);
        if (!got) {
            return tl::unexpected(got.error());
        }
        if (!*got) {
            break;
        }
        Row row;
        row.t_unix_s = s.t_unix_s;
        row.line = s.line;
        if (existing) {
            // The downlink is B_C = M(B_M - o): B_M = M^-1 B_C + o.
            const Eigen::Vector3d bc(s.mag_nT[0], s.mag_nT[1], s.mag_nT[2]);
            const Eigen::Vector3d bm = existingInverse * bc + existing->offset_nT;
            row.mag_nT = {bm.x(), bm.y(), bm.z()};
        } else {
            row.mag_nT = s.mag_nT;
        }
        row.payloadCurrent_A = std::isnan(s.payloadCurrent_A) ? 0.0 : s.payloadCurrent_A;
        row.eclipse = s.eclipse;
        for (std::size_t k = 0; k < hkSources->size(); ++k) {
            const auto& src = (*hkSources)[k];
            switch (src.kind) {
                case HkSource::Kind::PAYLOAD:
                    row.hk[k] = s.payloadCurrent_A;
                    break;
                case HkSource::Kind::TEMP:
                    row.hk[k] = s.temp_C;
                    break;
                case HkSource::Kind::ECLIPSE:
                    row.hk[k] = s.eclipse < 0 ? std::nan("") : static_cast<double>(s.eclipse);
                    break;
                case HkSource::Kind::HK:
                    row.hk[k] = s.hk[src.index];
                    break;
            }
        }
        res.data.push_back(row);
        pos.push_back(s.pos);
        if (progress && (res.data.size() & 0xFFFF) == 0) {
            progress("read", res.data.size(), 0);
        }
    }
    res.rows = res.data.size();
    res.skippedRows = reader->skippedRows();
    res.skippedMessages = reader->skippedMessages();
    res.readSeconds = secondsSince(t0);
    if (res.data.empty()) {
        return fail(ErrorCode::INVALID_ARGUMENT, file + ": no data rows");
    }

    // ---- reference, on nThreads contiguous chunks (one FrameTransformer per thread)
    t0 = Clock::now();
    const geo::PositionFrame frame = toGeoFrame(cols.frame);
    const auto& modelList = models->models();
    for (const auto& m : modelList) {
        res.modelNames.push_back(m.info().name);
    }
    std::vector<double> lat(res.data.size(), 0.0);
    std::atomic<std::uint64_t> refDone{0};
    auto refWork = [&](std::size_t begin, std::size_t end, bool reporter) {
        geo::FrameTransformer ft;
        field::FieldSample fs;
        for (std::size_t i = begin; i < end; ++i) {
            Row& row = res.data[i];
            const Eigen::Vector3d p(pos[i][0], pos[i][1], pos[i][2]);
            auto g = ft.toGeodetic(frame, row.t_unix_s, p);
            if (!g) {
                row.reason = static_cast<std::uint8_t>(reasonOf(g.error()));
                continue;
            }
            lat[i] = g->lat_deg;
            auto year = time::decimalYear(row.t_unix_s);
            if (!year) {
                row.reason = static_cast<std::uint8_t>(calib::RejectReason::TIME_OUTSIDE_MODEL);
                continue;
            }
            const field::FieldStatus st = models->at(field::FieldQuery{*year, *g}, fs);
            if (st != field::FieldStatus::OK) {
                row.reason = static_cast<std::uint8_t>(reasonOf(st));
                continue;
            }
            row.ref_nT = fs.F_nT;
            row.refSigma_nT = opts.refSigma_nT >= 0.0 ? opts.refSigma_nT : fs.sigmaF_nT;
            for (std::size_t m = 0; m < modelList.size(); ++m) {
                if (&modelList[m].info() == fs.model) {
                    row.model = static_cast<std::uint8_t>(m);
                }
            }
            if (reporter && progress && ((i - begin) & 0x3FFF) == 0) {
                progress("reference", (i - begin) * nThreads, res.data.size());
            }
        }
        refDone += end - begin;
    };
    {
        const std::size_t n = res.data.size();
        const unsigned parts = n < 4096 ? 1U : nThreads;
        std::vector<std::thread> pool;
        for (unsigned k = 1; k < parts; ++k) {
            pool.emplace_back(refWork, n * k / parts, n * (k + 1) / parts, false);
        }
        refWork(0, n / parts, true);
        for (auto& th : pool) {
            th.join();
        }
    }
    res.referenceSeconds = secondsSince(t0);
    pos.clear();
    pos.shrink_to_fit();

    // ---- screen (sequential: the robust scale is a running estimate in time order)
    calib::ScreeningConfig scfg;
    scfg.rejectPayloadCurrent = opts.payloadFilter;
    scfg.outlierK = opts.outlierK;
    calib::Screening screen(scfg);
    const calib::CalibrationParams screenSet = existing ? *existing : calib::CalibrationParams{};
    std::vector<calib::Observation> accepted;
    std::vector<std::size_t> acceptedRow;
    accepted.reserve(res.data.size());
    double sumRefVar = 0.0;
    for (std::size_t i = 0; i < res.data.size(); ++i) {
        Row& row = res.data[i];
        calib::Observation obs{};
        obs.field_S_nT = row.mag_nT;
        obs.refMagnitude_nT = row.ref_nT;
        obs.refSigma_nT = row.refSigma_nT;
        obs.sensorSigma_nT = opts.sensorSigma_nT;
        obs.t_unix_s = row.t_unix_s;
        obs.hk = row.hk;
        obs.hkCount = nHk;
        if (row.reason != 0) {
            ++res.rejects[row.reason];
            continue;
        }
        calib::ScreenInput in{};
        in.obs = obs;
        in.payloadCurrent_A = row.payloadCurrent_A;
        const calib::RejectReason why = screen.check(in, screenSet);
        row.reason = static_cast<std::uint8_t>(why);
        ++res.rejects[row.reason];
        if (why == calib::RejectReason::ACCEPTED) {
            accepted.push_back(obs);
            acceptedRow.push_back(i);
            sumRefVar += row.refSigma_nT * row.refSigma_nT;
        }
    }
    res.accepted = accepted.size();
    res.sensorSigma_nT = opts.sensorSigma_nT;
    res.refSigmaRms_nT =
        accepted.empty() ? 0.0 : std::sqrt(sumRefVar / static_cast<double>(accepted.size()));
    res.floor_nT = std::sqrt(res.sensorSigma_nT * res.sensorSigma_nT +
                             res.refSigmaRms_nT * res.refSigmaRms_nT);
    if (accepted.empty()) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    file +
                        ": no sample passed screening (see the reject counts; is the data "
                        "calibrated onboard and --uncalibrate missing?)");
    }

    // ---- split: 0 train, 1 val, 2 test
    std::vector<std::uint8_t> part(accepted.size(), 0);
    const std::size_t n = accepted.size();
    auto randomAssign = [&](const std::vector<std::size_t>& members, double fa, double fb,
                            std::uint64_t seed, bool withTest) {
        std::vector<std::size_t> order = members;
        std::mt19937_64 rng(seed);
        std::shuffle(order.begin(), order.end(), rng);
        const double tot = withTest ? 1.0 : fa + fb;
        const auto nTrain =
            static_cast<std::size_t>(std::llround(fa / tot * static_cast<double>(order.size())));
        const auto nVal =
            static_cast<std::size_t>(std::llround(fb / tot * static_cast<double>(order.size())));
        for (std::size_t k = 0; k < order.size(); ++k) {
            part[order[k]] = k < nTrain ? 0 : (k < nTrain + nVal ? 1 : (withTest ? 2 : 1));
        }
    };
    switch (split->kind) {
        case SplitSpec::Kind::RANDOM: {
            res.splitKind = "random";
            std::vector<std::size_t> all(n);
            std::iota(all.begin(), all.end(), std::size_t{0});
            randomAssign(all, split->a, split->b, split->seed, true);
            break;
        }
        case SplitSpec::Kind::DATE: {
            res.splitKind = "date";
            std::vector<std::size_t> before;
            for (std::size_t k = 0; k < n; ++k) {
                if (accepted[k].t_unix_s < split->date_unix_s) {
                    before.push_back(k);
                } else {
                    part[k] = 2;
                }
            }
            randomAssign(before, 1.0 - split->b, split->b, split->seed, false);
            break;
        }
        case SplitSpec::Kind::ORBIT: {
            res.splitKind = "orbit";
            // Orbit number: count ascending equator crossings of the geodetic latitude.
            std::vector<std::uint32_t> orbit(n, 0);
            std::uint32_t cur = 0;
            for (std::size_t k = 1; k < n; ++k) {
                if (lat[acceptedRow[k - 1]] < 0.0 && lat[acceptedRow[k]] >= 0.0) {
                    ++cur;
                }
                orbit[k] = cur;
            }
            const double total = static_cast<double>(cur) + 1.0;
            double nA = split->a, nB = split->b;
            if (!split->orbitCounts) {
                nA = std::round(split->a * total);
                nB = std::round(split->b * total);
            }
            for (std::size_t k = 0; k < n; ++k) {
                const double o = orbit[k];
                part[k] = o < nA ? 0 : (o < nA + nB ? 1 : 2);
            }
            if (split->orbitCounts) {
                for (std::size_t k = 0; k < n; ++k) {
                    if (orbit[k] >= nA + nB + split->c) {
                        part[k] = 3;  // beyond the requested orbits: unused
                    }
                }
            }
            break;
        }
    }
    for (std::size_t k = 0; k < n; ++k) {
        if (part[k] == 0) {
            res.train.push_back(accepted[k]);
            res.trainValRows.push_back(acceptedRow[k]);
        }
    }
    for (std::size_t k = 0; k < n; ++k) {
        if (part[k] == 1) {
            res.val.push_back(accepted[k]);
            res.trainValRows.push_back(acceptedRow[k]);
        } else if (part[k] == 2) {
            res.test.push_back(accepted[k]);
            res.testRows.push_back(acceptedRow[k]);
        }
    }
    const calib::ModelSpec spec{*kind, nHk};
    if (res.train.size() < static_cast<std::size_t>(calib::paramCount(spec)) + 1) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    file + ": the split '" + opts.split + "' leaves " +
                        std::to_string(res.train.size()) + " training samples, too few for " +
                        std::to_string(calib::paramCount(spec)) + " parameters");
    }
    if (res.test.empty()) {
        res.warnings.push_back("the test split is empty: Table 2 uses no data");
    }

    // ---- the compared sets
    auto addFixed = [&](const std::string& name, const std::string& origin,
                        const calib::CalibrationParams& p) {
        SetResult sr;
        sr.name = name;
        sr.origin = origin;
        sr.params = p;
        sr.model = calib::ModelSpec{
            isDiagonal(p.matrix) ? calib::ModelKind::DIAG : calib::ModelKind::SYM, 0};
        res.sets.push_back(std::move(sr));
    };
    addFixed("default", "default", calib::CalibrationParams{});
    if (existing) {
        addFixed("existing", "existing", *existing);
    }
    for (const auto& [name, p] : compares) {
        addFixed(name, "compare", p);
    }

    // ---- fits, spread over nThreads workers (each method has its own seeded generator)
    t0 = Clock::now();
    std::vector<std::string> fitMethods;
    for (const auto& m : *methods) {
        if (m != "default") {
            fitMethods.push_back(m);
        }
    }
    const calib::DataSplit dsplit{res.train, res.val, res.test};
    const calib::CalibrationParams* warm = existing ? &*existing : nullptr;
    if (!warm && !compares.empty()) {
        warm = &compares.front().second;
    }
    const calib::CalibrationParams identity{};
    std::vector<SetResult> fitted(fitMethods.size());
    std::atomic<std::size_t> nextJob{0};
    auto fitWork = [&] {
        for (;;) {
            const std::size_t j = nextJob++;
            if (j >= fitMethods.size()) {
                return;
            }
            const std::string& m = fitMethods[j];
            SetResult& sr = fitted[j];
            sr.name = m;
            sr.origin = "fit";
            sr.model = spec;
            const std::uint64_t seed = opts.seed ^ nameHash(m);
            std::mt19937_64 rng(seed);
            Result<calib::FitReport> rep = fail(ErrorCode::INTERNAL, "not run");
            std::optional<calib::SgdConfig> traceCfg;
            const calib::CalibrationParams* traceStart = nullptr;
            if (m == "sgd-b25s0") {
                traceCfg = calib::sgdPresetB25S0();
                rep = calib::fitSgd(dsplit, spec, *traceCfg, rng);
            } else if (m == "sgd-b1sb") {
                traceCfg = calib::sgdPresetB1SB();
                traceStart = warm != nullptr ? warm : &identity;
                rep = calib::fitSgd(dsplit, spec, *traceCfg, rng, traceStart);
            } else if (m == "sgd-pre") {
                traceCfg = calib::sgdPresetPre();
                rep = calib::fitSgd(dsplit, spec, *traceCfg, rng);
            } else if (m == "sgd") {
                auto g = calib::gridSearchSgd(dsplit, spec, calib::sgdPresetB25S0(),
                                              calib::SgdGrid{}, rng);
                if (g) {
                    traceCfg = g->best;
                    rep = std::move(g->report);
                    rep->method = "sgd";
                    char buf[160];
                    std::snprintf(buf, sizeof buf,
                                  "grid of %zu: gain LR %.3g, bias LR %.3g, batch %u; ",
                                  g->combinations, g->best.stream.gainLearningRate,
                                  g->best.stream.biasLearningRate, g->best.stream.batchSize);
                    rep->reason = buf + rep->reason;
                } else {
                    rep = tl::unexpected(g.error());
                }
            } else if (m == "nlls") {
                rep = calib::fitNlls(dsplit, spec);
            } else if (m == "twostep") {
                rep = calib::fitTwoStep(dsplit, spec);
            } else if (m == "rls") {
                rep = calib::fitRls(dsplit, spec);
            }
            if (!rep) {
                sr.error = rep.error().message;
                continue;
            }
            sr.params = rep->params;
            sr.hasSigma = rep->sigma.size() > 0;
            if (sr.hasSigma && opts.correlatedSigma) {
                sr.sigmaInflation = std::sqrt(correlationTime(res.train, rep->params));
                rep->sigma *= sr.sigmaInflation;
                rep->covariance *= sr.sigmaInflation * sr.sigmaInflation;
            }
            sr.fit = std::move(*rep);
            if (traceCfg && !opts.plots.empty()) {
                traceSgd(dsplit, spec, *traceCfg, seed, traceStart, sr);
            }
        }
    };
    {
        const unsigned workers =
            std::min<unsigned>(nThreads, std::max<std::size_t>(fitMethods.size(), 1));
        std::vector<std::thread> pool;
        for (unsigned k = 1; k < workers; ++k) {
            pool.emplace_back(fitWork);
        }
        fitWork();
        for (auto& th : pool) {
            th.join();
        }
    }
    res.fitSeconds = secondsSince(t0);
    for (auto& f : fitted) {
        if (!f.error.empty()) {
            res.warnings.push_back(f.name + ": fit failed: " + f.error);
        }
        res.sets.push_back(std::move(f));
    }

    // ---- figures of every set
    double meanField = 0.0;
    for (const auto& o : res.train) {
        meanField += o.refMagnitude_nT;
    }
    meanField /= static_cast<double>(res.train.size());
    for (auto& sr : res.sets) {
        if (!sr.error.empty()) {
            continue;
        }
        sr.train = calib::magnitudeError(res.train, sr.params);
        sr.val = calib::magnitudeError(res.val, sr.params);
        sr.test = calib::magnitudeError(res.test, sr.params);
        if (sr.fit) {
            sr.observability = sr.fit->observability;
        } else {
            const calib::ModelSpec ospec{spec.kind, 0};
            sr.observability = calib::observability(
                calib::fisherInformation(res.train, ospec, sr.params), ospec, meanField);
        }
        if (sr.origin == "fit") {
            for (const auto& w : sr.observability.weak) {
                char buf[96];
                std::snprintf(buf, sizeof buf,
                              "%s: weak direction, 1 sigma %.3g nT: ", sr.name.c_str(), w.sigma_nT);
                res.warnings.push_back(buf + w.description);
            }
            if (sr.fit && !sr.fit->converged) {
                res.warnings.push_back(sr.name + ": did not converge: " + sr.fit->reason);
            }
        }
    }

    // ---- angular change against the baseline (Fig. 11)
    res.baseline = existing ? "existing" : "default";
    const SetResult* base = nullptr;
    for (const auto& sr : res.sets) {
        if (sr.name == res.baseline) {
            base = &sr;
        }
    }
    const std::span<const calib::Observation> angleData =
        res.test.empty() ? std::span<const calib::Observation>(res.train)
                         : std::span<const calib::Observation>(res.test);
    for (const auto& sr : res.sets) {
        if (&sr == base || !sr.error.empty() || base == nullptr) {
            continue;
        }
        const auto st = calib::angularChange(angleData, base->params, sr.params);
        res.angles.push_back(
            AnglePair{base->name, sr.name, st.mean_deg, st.max_deg, st.std_deg, st.n});
    }
    if (res.skippedRows > 0) {
        res.warnings.push_back(std::to_string(res.skippedRows) +
                               " malformed rows skipped (use --strict to make them fatal)");
    }
    return res;
}

}  // namespace magcal::replay
