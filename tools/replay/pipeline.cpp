/// @file pipeline.cpp
/// @brief The replay pipeline: read, uncalibrate, reference (threaded), screen, split, fit
/// (threaded across methods), compare.

#include <algorithm>
#include <array>
#include <atomic>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <numeric>
#include <random>
#include <string_view>
#include <thread>

#include <sys/mman.h>

#include <Eigen/Geometry>
#include <Eigen/LU>

#include "calib/calib.hpp"
#include "core/number_text.hpp"
#include "core/time.hpp"
#include "core/units.hpp"
#include "field/model_catalogue.hpp"
#include "geo/geodetic.hpp"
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

/// calib::apply(p, makeObservation(r, row, ..)): the calibrated vector of a row, with apply's
/// expressions (so the same bits), without building the 128-byte Observation when there are no
/// --hk terms.
Eigen::Vector3d applyRow(const ReplayResult& r, std::size_t row,
                         const calib::CalibrationParams& p) {
    if (!r.hkNames.empty()) {
        return calib::apply(p, makeObservation(r, row, r.sensorSigma_nT));
    }
    const Row& d = r.data[row];
    Eigen::Vector3d u(d.mag_nT[0], d.mag_nT[1], d.mag_nT[2]);
    u -= p.offset_nT;
    return p.matrix * u;
}

/// r = |B_C| - |B_ref| of a row.
double residualOf(const ReplayResult& r, std::size_t row, const calib::CalibrationParams& p) {
    return applyRow(r, row, p).norm() - r.data[row].ref_nT;
}

/// The integrated autocorrelation time τ = 1 + 2 Σ ρ_k of the training residuals (in time
/// order), summed until ρ falls below 0.05 (at most 2000 lags). The reference error along an
/// orbit is correlated (external fields, model error), so N samples carry only N/τ independent
/// ones (calibration-notes §4.2, N_eff) and the white-noise covariance is inflated by τ.
double correlationTime(const ObservationRows& data, const calib::CalibrationParams& p) {
    const std::size_t n = data.size();
    if (n < 20) {
        return 1.0;
    }
    std::vector<double> r(n);
    double mean = 0.0;
    const ReplayResult& res = data.result();
    const std::span<const std::size_t> rows = data.rows();
    for (std::size_t i = 0; i < n; ++i) {
        r[i] = residualOf(res, rows[i], p);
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
    // c_k = Σ_{i=k}^{n-1} r_i r_{i-k}, LAGS lags per sweep: each lag keeps its own running sum
    // in increasing i (so every c_k has the bits of the one-lag-at-a-time loop), but the LAGS
    // independent sums hide the latency of the add, which bound the plain loop (1 Hz orbit
    // data needs hundreds of lags over ~700k samples). The full sweep holds its 16 sums in 8
    // two-lane registers (GCC vector extension; lane-wise mul and add are the scalar
    // operations, no contraction in ISO C++ mode): an array of sums went through memory on
    // every sample (store-to-load bound, ~2 % of a 1M-row replay).
    constexpr std::size_t LAGS = 16;
    using V2 = double __attribute__((vector_size(16)));
    const auto load2 = [](const double* from) {
        V2 v;
        std::memcpy(&v, from, sizeof v);
        return v;
    };
    for (std::size_t k0 = 1; k0 <= maxLag; k0 += LAGS) {
        const std::size_t nk = std::min(LAGS, maxLag - k0 + 1);
        std::array<double, LAGS> c{};
        const std::size_t iStart = k0 + nk - 1;  // every lag of the sweep is defined from here
        for (std::size_t j = 0; j < nk; ++j) {
            for (std::size_t i = k0 + j; i < iStart && i < n; ++i) {
                c[j] += r[i] * r[i - k0 - j];
            }
        }
        if (nk == LAGS) {
            // lane 0 of a_m is lag k0 + 2m + 1, lane 1 lag k0 + 2m: the pair r[i-k0-2m-1],
            // r[i-k0-2m] is then one unaligned load, in memory order.
            V2 a0{c[1], c[0]}, a1{c[3], c[2]}, a2{c[5], c[4]}, a3{c[7], c[6]};
            V2 a4{c[9], c[8]}, a5{c[11], c[10]}, a6{c[13], c[12]}, a7{c[15], c[14]};
            for (std::size_t i = iStart; i < n; ++i) {
                const V2 ri{r[i], r[i]};
                const double* b = &r[i - k0 - 1];
                a0 += ri * load2(b);
                a1 += ri * load2(b - 2);
                a2 += ri * load2(b - 4);
                a3 += ri * load2(b - 6);
                a4 += ri * load2(b - 8);
                a5 += ri * load2(b - 10);
                a6 += ri * load2(b - 12);
                a7 += ri * load2(b - 14);
            }
            const std::array<V2, 8> a{a0, a1, a2, a3, a4, a5, a6, a7};
            for (std::size_t m = 0; m < 8; ++m) {
                c[2 * m] = a[m][1];
                c[2 * m + 1] = a[m][0];
            }
        } else {
            for (std::size_t i = iStart; i < n; ++i) {
                for (std::size_t j = 0; j < nk; ++j) {
                    c[j] += r[i] * r[i - k0 - j];
                }
            }
        }
        for (std::size_t j = 0; j < nk; ++j) {
            const double rho = c[j] / var;
            if (rho < 0.05) {
                return tau;
            }
            tau += 2.0 * rho;
        }
    }
    return tau;
}

bool isDiagonal(const Eigen::Matrix3d& m) {
    return m(0, 1) == 0.0 && m(0, 2) == 0.0 && m(1, 0) == 0.0 && m(1, 2) == 0.0 && m(2, 0) == 0.0 &&
           m(2, 1) == 0.0;
}

/// Asks for transparent huge pages on the reserved (still untouched) storage of a large vector:
/// first touches then fault 2 MB instead of 4 kB at a time. Page faults were ~10 % of a 1M-row
/// replay. Advice only: a failure (or THP off) changes nothing.
template <class T>
void adviseHugePages(std::vector<T>& v) {
    constexpr std::uintptr_t HUGE_PAGE = 2U << 20;
    const auto begin = reinterpret_cast<std::uintptr_t>(v.data());
    const std::uintptr_t end = begin + v.capacity() * sizeof(T);
    const std::uintptr_t a = (begin + HUGE_PAGE - 1) & ~(HUGE_PAGE - 1);
    if (end > a + HUGE_PAGE) {
        ::madvise(reinterpret_cast<void*>(a), (end - a) & ~(HUGE_PAGE - 1), MADV_HUGEPAGE);
    }
}

/// Decimal years for a run of times, recomputing the year's bounds only when a time leaves
/// them: the same arithmetic as time::decimalYear (y + (t - start) / (end - start)), without
/// the civil-calendar conversion per row.
class YearCache {
public:
    bool at(double t_unix_s, double& year) noexcept {
        if (!(t_unix_s >= m_start && t_unix_s < m_end)) {
            auto y = time::decimalYear(t_unix_s);
            if (!y) {
                return false;
            }
            const double yInt = std::floor(*y);
            auto a = time::fromDecimalYear(yInt);
            auto b = time::fromDecimalYear(yInt + 1.0);
            if (!a || !b) {
                year = *y;
                return true;
            }
            m_year = yInt;
            m_start = *a;
            m_end = *b;
        }
        year = m_year + (t_unix_s - m_start) / (m_end - m_start);
        return true;
    }

private:
    double m_year{0.0};
    double m_start{1.0};
    double m_end{0.0};  // empty range: the first call fills it
};

/// Removes from train, val and test (and their row indices) the samples whose residual
/// r = |B_C| - |B_ref| with `fitted` is more than k robust sigmas from the median of all of
/// them; the robust sigma is 1.4826 MAD, floored (as calib::robustOutliers does) at the
/// sample's own sqrt(σ_ref² + σ_s²), so the real heavy tails of the reference error (auroral
/// and ring-current fields, hundreds of nT) are kept and only spikes go. Marks the rows
/// RESIDUAL_OUTLIER_REASON. @return how many were removed
std::uint64_t residualScreen(ReplayResult& res, const calib::CalibrationParams& fitted, double k,
                             double minSigma_nT) {
    // r per accepted row, in the order train, val, test (trainValRows then testRows)
    std::vector<double> r;
    r.reserve(res.trainValRows.size() + res.testRows.size());
    for (const std::vector<std::size_t>* rows : {&res.trainValRows, &res.testRows}) {
        for (std::size_t row : *rows) {
            r.push_back(residualOf(res, row, fitted));
        }
    }
    if (r.size() < 8) {
        return 0;
    }
    std::vector<double> tmp = r;
    auto median = [](std::vector<double>& v) {
        const auto m = static_cast<std::ptrdiff_t>(v.size() / 2);
        std::nth_element(v.begin(), v.begin() + m, v.end());
        return v[static_cast<std::size_t>(m)];
    };
    const double med = median(tmp);
    for (std::size_t i = 0; i < r.size(); ++i) {
        tmp[i] = std::abs(r[i] - med);
    }
    const double sigmaHat = 1.4826 * median(tmp);
    res.residualLimit_nT = k * std::max(sigmaHat, minSigma_nT);
    std::uint64_t removed = 0;
    std::size_t at = 0;  // index into r
    // Keeps the rows of rows[b, e) that pass, compacted to start at rows[b]; returns how many.
    auto sweep = [&](std::vector<std::size_t>& rows, std::size_t b, std::size_t e) {
        std::size_t w = b;
        for (std::size_t i = b; i < e; ++i, ++at) {
            const Row& row = res.data[rows[i]];
            const double sr = res.refSigma_nT(row);
            const double floor = std::sqrt(sr * sr + res.sensorSigma_nT * res.sensorSigma_nT);
            const double limit = k * std::max(sigmaHat, std::max(floor, minSigma_nT));
            const bool out = !std::isfinite(r[at]) || std::abs(r[at] - med) > limit;
            if (out) {
                res.data[rows[i]].reason = RESIDUAL_OUTLIER_REASON;
                ++removed;
                continue;
            }
            rows[w++] = rows[i];
        }
        return w - b;
    };
    // trainValRows holds the train rows, then the val rows.
    const std::size_t nTrain = res.trainCount;
    const std::size_t nTrainVal = res.trainValRows.size();
    const std::size_t keptTrain = sweep(res.trainValRows, 0, nTrain);
    const std::size_t keptVal = sweep(res.trainValRows, nTrain, nTrainVal);
    std::copy(res.trainValRows.begin() + static_cast<std::ptrdiff_t>(nTrain),
              res.trainValRows.begin() + static_cast<std::ptrdiff_t>(nTrain + keptVal),
              res.trainValRows.begin() + static_cast<std::ptrdiff_t>(keptTrain));
    res.trainCount = keptTrain;
    res.trainValRows.resize(keptTrain + keptVal);
    const std::size_t keptTest = sweep(res.testRows, 0, res.testRows.size());
    res.testRows.resize(keptTest);
    return removed;
}

/// calib::residualStats (what calib::magnitudeError returns) over rows, in the same order and
/// with the same expressions.
calib::ResidualStats statsOf(const ObservationRows& data, const calib::CalibrationParams& p) {
    calib::ResidualAccumulator acc;
    for (std::size_t row : data.rows()) {
        acc.add(residualOf(data.result(), row, p));
    }
    return acc.stats();
}

/// calib::angularChange over rows: the angle atan2(|a × b|, a · b) between the two sets'
/// calibrated vectors, accumulated as lib/calib/metrics.cpp does.
calib::AngleStats anglesOf(const ObservationRows& data, const calib::CalibrationParams& a,
                           const calib::CalibrationParams& b) {
    calib::AngleAccumulator acc;
    for (std::size_t row : data.rows()) {
        const Eigen::Vector3d va = applyRow(data.result(), row, a);
        const Eigen::Vector3d vb = applyRow(data.result(), row, b);
        if (va.norm() > 0.0 && vb.norm() > 0.0 && va.allFinite() && vb.allFinite()) {
            acc.add(std::atan2(va.cross(vb).norm(), va.dot(vb)) * units::DEG_PER_RAD);
        }
    }
    return acc.stats();
}

}  // namespace

calib::Observation makeObservation(const ReplayResult& r, std::size_t row, double sensorSigma_nT) {
    const Row& d = r.data[row];
    calib::Observation o{};
    o.field_S_nT = d.mag_nT;
    o.refMagnitude_nT = d.ref_nT;
    o.refSigma_nT = r.refSigma_nT(d);
    o.sensorSigma_nT = sensorSigma_nT;
    o.t_unix_s = d.t_unix_s;
    const std::size_t nHk = r.hkNames.size();
    for (std::size_t k = 0; k < nHk; ++k) {
        o.hk[k] = r.hkValues[row * nHk + k];
    }
    o.hkCount = static_cast<std::uint8_t>(nHk);
    return o;
}

calib::Observation ObservationRows::operator[](std::size_t i) const noexcept {
    return makeObservation(*m_r, m_rows[i], m_r->sensorSigma_nT);
}

void ObservationRows::fill(std::size_t first, std::span<calib::Observation> out) const noexcept {
    // makeObservation's fields, written in place: no 128-byte temporary to zero and copy per
    // sample (this runs once per sample per NLLS pass). hk entries from hkCount on are left as
    // they were (unused by every estimator).
    const Row* rows = m_r->data.data();
    const std::size_t* idx = m_rows.data() + first;
    const std::size_t nHk = m_r->hkNames.size();
    const double* hk = m_r->hkValues.data();
    const double sensorSigma = m_r->sensorSigma_nT;
    for (std::size_t i = 0; i < out.size(); ++i) {
        const Row& d = rows[idx[i]];
        calib::Observation& o = out[i];
        o.field_S_nT = d.mag_nT;
        o.refMagnitude_nT = d.ref_nT;
        o.refSigma_nT = m_r->refSigma_nT(d);
        o.sensorSigma_nT = sensorSigma;
        o.t_unix_s = d.t_unix_s;
        for (std::size_t k = 0; k < nHk; ++k) {
            o.hk[k] = hk[idx[i] * nHk + k];
        }
        o.hkCount = static_cast<std::uint8_t>(nHk);
    }
}

std::vector<calib::Observation> ObservationRows::materialise() const {
    std::vector<calib::Observation> v(size());
    fill(0, v);
    return v;
}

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

    // ---- read, uncalibrate, reference and screen in ONE streaming pass over blocks of rows.
    // Per row only a compact Row (64 bytes) is kept; positions live in a block buffer. The
    // reference of a block runs on nThreads contiguous parts (one FrameTransformer per thread,
    // kept across blocks), then the block is screened in time order on this thread.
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
    const geo::PositionFrame frame = toGeoFrame(cols.frame);
    const auto& modelList = models->models();
    for (const auto& m : modelList) {
        res.modelNames.push_back(m.info().name);
        // the figure each row's reference carries (FieldMagnitude::sigmaF_nT is the model's)
        res.modelSigma_nT.push_back(opts.refSigma_nT >= 0.0 ? opts.refSigma_nT
                                                            : m.info().sigmaF_nT);
    }
    std::error_code sizeErr;
    const auto fileBytes = std::filesystem::file_size(opts.file, sizeErr);
    // Reserve from the file size (a row has at least ~40 bytes in practice): reserved pages
    // that are never touched cost nothing, while a vector that grows by doubling copies and
    // page-faults its memory twice over (that was ~20 % of the time on 1M rows).
    const std::size_t guessRows = sizeErr ? 0 : static_cast<std::size_t>(fileBytes / 40 + 16);
    res.data.reserve(guessRows);
    adviseHugePages(res.data);
    res.hkValues.reserve(guessRows * nHk);
    std::vector<double>
        lat;  // sign of the geodetic latitude per row (the orbit split): z_itrs or lat
    // Only the orbit split reads it: other splits keep no per-row latitude (8 MB per 1M rows).
    const bool keepLat = split->kind == SplitSpec::Kind::ORBIT;
    if (keepLat) {
        lat.reserve(guessRows);
    }
    adviseHugePages(lat);
    std::vector<std::size_t> acceptedRow;
    acceptedRow.reserve(guessRows);
    adviseHugePages(acceptedRow);

    const Eigen::Matrix3d existingInverse =
        existing ? Eigen::Matrix3d(existing->matrix.inverse()) : Eigen::Matrix3d::Identity();
    calib::ScreeningConfig scfg;
    scfg.rejectPayloadCurrent = opts.payloadFilter;
    scfg.outlierK = opts.outlierK;
    calib::Screening screen(scfg);
    const calib::CalibrationParams screenSet = existing ? *existing : calib::CalibrationParams{};
    std::vector<geo::FrameTransformer> transformers(nThreads);
    constexpr std::size_t BLOCK = 8192;
    std::vector<std::array<double, 3>> pos(BLOCK);
    std::vector<double> payload(BLOCK);
    telemetry::Sample s;
    double sumRefVar = 0.0;
    double readS = 0.0, refS = 0.0;

    // |B_ref| of rows [first + b, first + e) of the block, with transformer `w`.
    // Cartesian input (GCRS, TEME, ITRS) goes to ITRS and straight into the field sum in
    // geocentric axes (field::ModelSet::magnitudeAtItrs): no ITRS -> geodetic -> ITRS round
    // trip and no H, D, I, rates or NED rotation, which the replay does not use. The orbit
    // split only needs the sign of the geodetic latitude, which is the sign of z_itrs (the
    // ellipsoid is symmetric about the equator), so `lat` holds z_itrs for those frames.
    const bool cartesian = frame != geo::PositionFrame::GEODETIC;
    auto refWork = [&](unsigned w, std::size_t first, std::size_t b, std::size_t e) {
        geo::FrameTransformer& ft = transformers[w];
        field::FieldMagnitude fs;
        YearCache years;
        for (std::size_t k = b; k < e; ++k) {
            Row& row = res.data[first + k];
            const Eigen::Vector3d p(pos[k][0], pos[k][1], pos[k][2]);
            Eigen::Vector3d itrs;
            geo::GeodeticPoint point{};
            if (cartesian) {
                auto x = ft.toItrs(frame, row.t_unix_s, p);
                if (!x) {
                    row.reason = static_cast<std::uint8_t>(reasonOf(x.error()));
                    continue;
                }
                // The faults toGeodetic would add (same reason codes as before).
                if (!x->allFinite() || x->norm() < geo::MIN_GEODETIC_RADIUS_M) {
                    row.reason = static_cast<std::uint8_t>(calib::RejectReason::POSITION_MISSING);
                    continue;
                }
                itrs = *x;
                if (keepLat) {
                    lat[first + k] = itrs.z();
                }
            } else {
                auto g = ft.toGeodetic(frame, row.t_unix_s, p);
                if (!g) {
                    row.reason = static_cast<std::uint8_t>(reasonOf(g.error()));
                    continue;
                }
                point = *g;
                if (keepLat) {
                    lat[first + k] = g->lat_deg;
                }
            }
            double year = 0.0;
            if (!years.at(row.t_unix_s, year)) {
                row.reason = static_cast<std::uint8_t>(calib::RejectReason::TIME_OUTSIDE_MODEL);
                continue;
            }
            const field::FieldStatus st =
                cartesian ? models->magnitudeAtItrs(year, itrs, fs)
                          : models->magnitudeAt(field::FieldQuery{year, point}, fs);
            if (st != field::FieldStatus::OK) {
                row.reason = static_cast<std::uint8_t>(reasonOf(st));
                continue;
            }
            row.ref_nT = fs.F_nT;
            for (std::size_t m = 0; m < modelList.size(); ++m) {
                if (&modelList[m].info() == fs.model) {
                    row.model = static_cast<std::uint8_t>(m);
                }
            }
        }
    };

    for (bool eof = false; !eof;) {
        auto tb = Clock::now();
        const std::size_t first = res.data.size();
        std::size_t k = 0;
        for (; k < BLOCK; ++k) {
            auto got = reader->next(s);
            if (!got) {
                return tl::unexpected(got.error());
            }
            if (!*got) {
                eof = true;
                break;
            }
            if (s.line > std::numeric_limits<std::uint32_t>::max()) {
                return fail(ErrorCode::INVALID_ARGUMENT,
                            file + ":" + std::to_string(s.line) +
                                ": more lines than the replay supports (2^32 - 1)");
            }
            Row& row = res.data.emplace_back();
            row.t_unix_s = s.t_unix_s;
            row.line = static_cast<std::uint32_t>(s.line);
            if (existing) {
                // The downlink is B_C = M(B_M - o): B_M = M^-1 B_C + o.
                const Eigen::Vector3d bc(s.mag_nT[0], s.mag_nT[1], s.mag_nT[2]);
                const Eigen::Vector3d bm = existingInverse * bc + existing->offset_nT;
                row.mag_nT = {bm.x(), bm.y(), bm.z()};
            } else {
                row.mag_nT = s.mag_nT;
            }
            payload[k] = std::isnan(s.payloadCurrent_A) ? 0.0 : s.payloadCurrent_A;
            pos[k] = s.pos;
            for (std::size_t h = 0; h < hkSources->size(); ++h) {
                const auto& src = (*hkSources)[h];
                double v = 0.0;
                switch (src.kind) {
                    case HkSource::Kind::PAYLOAD:
                        v = s.payloadCurrent_A;
                        break;
                    case HkSource::Kind::TEMP:
                        v = s.temp_C;
                        break;
                    case HkSource::Kind::ECLIPSE:
                        v = s.eclipse < 0 ? std::nan("") : static_cast<double>(s.eclipse);
                        break;
                    case HkSource::Kind::HK:
                        v = s.hk[src.index];
                        break;
                }
                res.hkValues.push_back(v);
            }
        }
        if (keepLat) {
            lat.resize(res.data.size());  // filled by the reference of the block
        }
        auto tr = Clock::now();
        readS += std::chrono::duration<double>(tr - tb).count();
        if (k == 0) {
            break;
        }
        const unsigned parts = k < 1024 ? 1U : nThreads;
        if (parts == 1) {
            refWork(0, first, 0, k);
        } else {
            std::vector<std::thread> pool;
            pool.reserve(parts - 1);
            for (unsigned w = 1; w < parts; ++w) {
                pool.emplace_back(refWork, w, first, k * w / parts, k * (w + 1) / parts);
            }
            refWork(0, first, 0, k / parts);
            for (auto& th : pool) {
                th.join();
            }
        }
        auto tf = Clock::now();
        refS += std::chrono::duration<double>(tf - tr).count();
        // screen in time order (the robust scale is a running estimate)
        calib::ScreenInput in{};
        for (std::size_t j = 0; j < k; ++j) {
            const std::size_t i = first + j;
            Row& row = res.data[i];
            if (row.reason != 0) {
                ++res.rejects[row.reason];
                continue;
            }
            // makeObservation's fields written into one reused input (every other field keeps
            // its default): no 128-byte Observation to zero and copy per row.
            calib::Observation& o = in.obs;
            o.field_S_nT = row.mag_nT;
            o.refMagnitude_nT = row.ref_nT;
            o.refSigma_nT = res.refSigma_nT(row);
            o.sensorSigma_nT = opts.sensorSigma_nT;
            o.t_unix_s = row.t_unix_s;
            for (std::size_t h = 0; h < nHk; ++h) {
                o.hk[h] = res.hkValues[i * nHk + h];
            }
            o.hkCount = nHk;
            in.payloadCurrent_A = payload[j];
            const calib::RejectReason why = screen.check(in, screenSet);
            row.reason = static_cast<std::uint8_t>(why);
            ++res.rejects[row.reason];
            if (why == calib::RejectReason::ACCEPTED) {
                acceptedRow.push_back(i);
                sumRefVar += o.refSigma_nT * o.refSigma_nT;
            }
        }
        readS += secondsSince(tf);
        if (progress) {
            const std::uint64_t done = reader->bytesRead();
            const auto total = sizeErr ? 0 : static_cast<std::uint64_t>(fileBytes);
            progress("read+reference", res.data.size(),
                     done > 0 && total >= done
                         ? static_cast<std::uint64_t>(static_cast<double>(res.data.size()) *
                                                      static_cast<double>(total) /
                                                      static_cast<double>(done))
                         : 0);
        }
    }
    res.rows = res.data.size();
    res.skippedRows = reader->skippedRows();
    res.skippedMessages = reader->skippedMessages();
    res.readSeconds = readS;
    res.referenceSeconds = refS;
    if (res.data.empty()) {
        return fail(ErrorCode::INVALID_ARGUMENT, file + ": no data rows");
    }
    pos = {};
    payload = {};

    res.accepted = acceptedRow.size();
    res.sensorSigma_nT = opts.sensorSigma_nT;
    res.refSigmaRms_nT =
        acceptedRow.empty() ? 0.0 : std::sqrt(sumRefVar / static_cast<double>(acceptedRow.size()));
    res.floor_nT = std::sqrt(res.sensorSigma_nT * res.sensorSigma_nT +
                             res.refSigmaRms_nT * res.refSigmaRms_nT);
    if (acceptedRow.empty()) {
        std::string counts;
        for (std::size_t r = 0; r < res.rejects.size(); ++r) {
            if (res.rejects[r] > 0) {
                counts += (counts.empty() ? "" : ", ") +
                          std::string(calib::toString(static_cast<calib::RejectReason>(r))) + " " +
                          std::to_string(res.rejects[r]);
            }
        }
        return fail(ErrorCode::INVALID_ARGUMENT,
                    file + ": no sample passed screening (" + std::to_string(res.data.size()) +
                        " rows rejected: " + counts +
                        "; is the data calibrated onboard and --uncalibrate missing?)");
    }

    // ---- split: 0 train, 1 val, 2 test
    const std::size_t n = acceptedRow.size();
    std::vector<std::uint8_t> part(n, 0);
    auto randomAssign = [&](std::vector<std::size_t> order, double fa, double fb,
                            std::uint64_t seed, bool withTest) {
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
            randomAssign(std::move(all), split->a, split->b, split->seed, true);
            break;
        }
        case SplitSpec::Kind::DATE: {
            res.splitKind = "date";
            std::vector<std::size_t> before;
            for (std::size_t k = 0; k < n; ++k) {
                if (res.data[acceptedRow[k]].t_unix_s < split->date_unix_s) {
                    before.push_back(k);
                } else {
                    part[k] = 2;
                }
            }
            if (before.size() == n) {
                return fail(ErrorCode::INVALID_ARGUMENT,
                            "--split '" + opts.split + "': every accepted sample of " + file +
                                " is before the date, so the test set would be empty");
            }
            randomAssign(std::move(before), 1.0 - split->b, split->b, split->seed, false);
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
            // A leading partial orbit of under half an orbit (a file that starts just south
            // of an ascending crossing: one sample, say) joins the first whole one.
            if (cur >= 2) {
                const auto first = static_cast<std::size_t>(
                    std::count(orbit.begin(), orbit.end(), std::uint32_t{0}));
                const auto second = static_cast<std::size_t>(
                    std::count(orbit.begin(), orbit.end(), std::uint32_t{1}));
                if (2 * first < second) {
                    for (auto& o : orbit) {
                        o = o == 0 ? 0 : o - 1;
                    }
                    --cur;
                }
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
    {
        std::array<std::size_t, 4> count{};
        for (std::uint8_t p : part) {
            ++count[p];
        }
        res.trainValRows.reserve(count[0] + count[1]);
        res.testRows.reserve(count[2]);
    }
    for (std::size_t k = 0; k < n; ++k) {
        if (part[k] == 0) {
            res.trainValRows.push_back(acceptedRow[k]);
        }
    }
    res.trainCount = res.trainValRows.size();
    for (std::size_t k = 0; k < n; ++k) {
        if (part[k] == 1) {
            res.trainValRows.push_back(acceptedRow[k]);
        } else if (part[k] == 2) {
            res.testRows.push_back(acceptedRow[k]);
        }
    }
    part = {};
    acceptedRow = {};
    const calib::ModelSpec spec{*kind, nHk};
    if (res.trainCount < static_cast<std::size_t>(calib::paramCount(spec)) + 1) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    file + ": the split '" + opts.split + "' leaves " +
                        std::to_string(res.trainCount) + " training samples, too few for " +
                        std::to_string(calib::paramCount(spec)) + " parameters");
    }
    if (res.testRows.empty()) {
        res.warnings.push_back("the test split is empty: Table 2 uses no data");
    }

    // ---- second screening pass with a fitted set (ROBUST_OUTLIER above uses the existing set,
    // which is kilo-nT off on raw data, so its running scale is wide and spikes of a few µT
    // pass). Fit NLLS on the training split, then reject |r - median r| > k * 1.4826 MAD of the
    // residuals r = |B_C| - |B_ref| over every accepted sample (the scale floored at the
    // sample's sqrt(σ_ref² + σ_s²)), then every method fits the cleaned split.
    if (opts.residualScreen && opts.outlierK > 0.0) {
        // A strided subsample of at most 100k training samples: enough to place the residuals
        // (a spike is tens of sigmas out), at a fraction of a full fit's cost on 1M rows.
        const std::size_t stride = std::max<std::size_t>(1, res.trainCount / 100000);
        std::vector<std::size_t> subRows;
        subRows.reserve(res.trainCount / stride + 1);
        for (std::size_t i = 0; i < res.trainCount; i += stride) {
            subRows.push_back(res.trainValRows[i]);
        }
        const ObservationRows sub(res, subRows);
        auto first = calib::fitNlls(calib::SourceSplit{&sub, nullptr, nullptr}, spec);
        if (!first) {
            res.warnings.push_back("residual screen skipped: the first NLLS fit failed: " +
                                   first.error().message);
        } else {
            const auto removed =
                residualScreen(res, first->params, opts.outlierK, opts.sensorSigma_nT);
            res.residualOutliers = removed;
            res.accepted -= removed;
            if (res.trainCount < static_cast<std::size_t>(calib::paramCount(spec)) + 1) {
                return fail(ErrorCode::INVALID_ARGUMENT, file + ": the residual screen leaves " +
                                                             std::to_string(res.trainCount) +
                                                             " training samples");
            }
        }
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
    const auto t0 = Clock::now();
    std::vector<std::string> fitMethods;
    for (const auto& m : *methods) {
        if (m != "default") {
            fitMethods.push_back(m);
        }
    }
    // NLLS streams the rows in blocks (calib::ObservationSource); the other estimators take
    // spans, so the splits are materialised once, only when one of them is asked for.
    const ObservationRows trainRows = res.train(), valRows = res.val(), testRows = res.test();
    const calib::SourceSplit ssplit{&trainRows, &valRows, &testRows};
    std::vector<calib::Observation> trainObs, valObs, testObs;
    if (std::any_of(fitMethods.begin(), fitMethods.end(),
                    [](const std::string& m) { return m != "nlls"; })) {
        trainObs = trainRows.materialise();
        valObs = valRows.materialise();
        testObs = testRows.materialise();
    }
    const calib::DataSplit dsplit{trainObs, valObs, testObs};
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
            // The loss per epoch comes from the fit itself (SgdConfig::recordLoss), for the
            // loss plot only: it costs one extra pass over the training set per epoch.
            const bool record = !opts.plots.empty();
            auto preset = [&](calib::SgdConfig c) {
                c.recordLoss = record;
                return c;
            };
            if (m == "sgd-b25s0") {
                rep = calib::fitSgd(dsplit, spec, preset(calib::sgdPresetB25S0()), rng);
            } else if (m == "sgd-b1sb") {
                rep = calib::fitSgd(dsplit, spec, preset(calib::sgdPresetB1SB()), rng,
                                    warm != nullptr ? warm : &identity);
            } else if (m == "sgd-pre") {
                rep = calib::fitSgd(dsplit, spec, preset(calib::sgdPresetPre()), rng);
            } else if (m == "sgd") {
                auto g = calib::gridSearchSgd(dsplit, spec, preset(calib::sgdPresetB25S0()),
                                              calib::SgdGrid{}, rng);
                if (g) {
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
                rep = calib::fitNlls(ssplit, spec);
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
                sr.sigmaInflation = std::sqrt(correlationTime(trainRows, rep->params));
                rep->sigma *= sr.sigmaInflation;
                rep->covariance *= sr.sigmaInflation * sr.sigmaInflation;
            }
            sr.lossTrain = rep->lossTrain;
            sr.lossVal = rep->lossVal;
            sr.fit = std::move(*rep);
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
    for (std::size_t i = 0; i < res.trainCount; ++i) {
        meanField += res.data[res.trainValRows[i]].ref_nT;
    }
    meanField /= static_cast<double>(res.trainCount);
    for (auto& sr : res.sets) {
        if (!sr.error.empty()) {
            continue;
        }
        if (sr.fit) {
            // A fit's report already holds calib::magnitudeError's figures (the same
            // residualStats of the same params over the same sets): no second pass.
            sr.train = sr.fit->train;
            sr.val = sr.fit->val;
            sr.test = sr.fit->test;
            sr.observability = sr.fit->observability;
        } else {
            sr.val = statsOf(valRows, sr.params);
            sr.test = statsOf(testRows, sr.params);
            // The Fisher matrix Σ JᵀJ/σ² is NLLS's normal matrix with unit weights; its
            // fixed-size accumulation is several times cheaper than fisherInformation's
            // generic one (same sums, tests/unit/replay/nlls_fast_path_test.cpp), and the same
            // pass gives the training figures.
            const calib::ModelSpec ospec{spec.kind, 0};
            const Eigen::MatrixXd fisher =
                calib::normalEquations(trainRows, ospec, sr.params, calib::ResidualForm::MAGNITUDE,
                                       0.0, &sr.train)
                    .a;
            sr.observability = calib::observability(fisher, ospec, meanField);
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
    const ObservationRows angleData = testRows.empty() ? trainRows : testRows;
    for (const auto& sr : res.sets) {
        if (&sr == base || !sr.error.empty() || base == nullptr) {
            continue;
        }
        const auto st = anglesOf(angleData, base->params, sr.params);
        res.angles.push_back(
            AnglePair{base->name, sr.name, st.mean_deg, st.max_deg, st.std_deg, st.n});
    }
    if (const auto truth = truthFileFor(opts); !truth.empty()) {
        if (auto t = applyTruth(res, truth); !t) {
            return tl::unexpected(t.error());
        }
    }
    if (res.skippedRows > 0) {
        res.warnings.push_back(std::to_string(res.skippedRows) +
                               " malformed rows skipped (use --strict to make them fatal)");
    }
    return res;
}

}  // namespace magcal::replay
