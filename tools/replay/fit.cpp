/// @file fit.cpp
/// @brief The second, fitted-set screening pass and the fits of --methods on threads, each
/// fit's σ inflated by the autocorrelation time of its training residuals.

#include "replay/fit.hpp"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>
#include <string_view>
#include <thread>

#include "calib/calib.hpp"
#include "calib/ekf.hpp"
#include "replay/rows.hpp"

namespace magcal::replay {

namespace {

std::uint64_t nameHash(std::string_view s) {
    std::uint64_t h = 1469598103934665603ULL;
    for (char c : s) {
        h = (h ^ static_cast<unsigned char>(c)) * 1099511628211ULL;
    }
    return h;
}

/// The splits as the estimators take them: NLLS streams the rows in blocks
/// (calib::ObservationSource); the others take spans, so the splits are materialised once,
/// only when one of them is asked for.
struct Splits {
    ObservationRows train, val, test;
    calib::SourceSplit source;
    std::vector<calib::Observation> trainObs, valObs, testObs;
    calib::DataSplit data;

    Splits(const ReplayResult& res, const std::vector<std::string>& methods)
        : train(res.train()), val(res.val()), test(res.test()), source{&train, &val, &test} {
        if (std::any_of(methods.begin(), methods.end(),
                        [](const std::string& m) { return m != "nlls"; })) {
            trainObs = train.materialise();
            valObs = val.materialise();
            testObs = test.materialise();
        }
        data = calib::DataSplit{trainObs, valObs, testObs};
    }
};

/// One method's fit. The loss per epoch comes from the fit itself (SgdConfig::recordLoss),
/// for the loss plot only: it costs one extra pass over the training set per epoch.
Result<calib::FitReport> runMethod(const std::string& m, const Splits& s, const FitContext& ctx,
                                   std::mt19937_64& rng) {
    static const calib::CalibrationParams IDENTITY{};
    auto preset = [&](calib::SgdConfig c) {
        c.recordLoss = ctx.recordLoss;
        return c;
    };
    if (m == "sgd-b25s0") {
        return calib::fitSgd(s.data, ctx.spec, preset(calib::sgdPresetB25S0()), rng);
    }
    if (m == "sgd-b1sb") {
        return calib::fitSgd(s.data, ctx.spec, preset(calib::sgdPresetB1SB()), rng,
                             ctx.warm != nullptr ? ctx.warm : &IDENTITY);
    }
    if (m == "sgd-pre") {
        return calib::fitSgd(s.data, ctx.spec, preset(calib::sgdPresetPre()), rng);
    }
    if (m == "sgd") {
        auto g = calib::gridSearchSgd(s.data, ctx.spec, preset(calib::sgdPresetB25S0()),
                                      calib::SgdGrid{}, rng);
        if (!g) {
            return tl::unexpected(g.error());
        }
        Result<calib::FitReport> rep = std::move(g->report);
        rep->method = "sgd";
        char buf[160];
        std::snprintf(buf, sizeof buf, "grid of %zu: gain LR %.3g, bias LR %.3g, batch %u; ",
                      g->combinations, g->best.stream.gainLearningRate,
                      g->best.stream.biasLearningRate, g->best.stream.batchSize);
        rep->reason = buf + rep->reason;
        return rep;
    }
    if (m == "nlls") {
        return calib::fitNlls(s.source, ctx.spec);
    }
    if (m == "twostep") {
        return calib::fitTwoStep(s.data, ctx.spec);
    }
    if (m == "rls") {
        return calib::fitRls(s.data, ctx.spec);
    }
    if (m == "ekf") {
        // The library's default process noise: a recording may hold a slowly changing
        // calibration; the report's set is the filter's at the end of the training rows.
        return calib::fitEkf(s.data, ctx.spec);
    }
    return fail(ErrorCode::INTERNAL, "not run");
}

/// Fits method `m` into `sr`, with its own generator (seed ^ hash(name)).
void fitOne(const std::string& m, const Splits& s, const FitContext& ctx, SetResult& sr) {
    sr.name = m;
    sr.origin = "fit";
    sr.model = ctx.spec;
    std::mt19937_64 rng(ctx.seed ^ nameHash(m));
    Result<calib::FitReport> rep = runMethod(m, s, ctx, rng);
    if (!rep) {
        sr.error = rep.error().message;
        return;
    }
    sr.params = rep->params;
    sr.hasSigma = rep->sigma.size() > 0;
    if (sr.hasSigma && ctx.correlatedSigma) {
        sr.sigmaInflation = std::sqrt(correlationTime(s.train, rep->params));
        rep->sigma *= sr.sigmaInflation;
        rep->covariance *= sr.sigmaInflation * sr.sigmaInflation;
    }
    sr.lossTrain = rep->lossTrain;
    sr.lossVal = rep->lossVal;
    sr.fit = std::move(*rep);
}

}  // namespace

const std::vector<std::string>& knownMethods() {
    static const std::vector<std::string> m{"default", "sgd-b25s0", "sgd-b1sb", "sgd", "sgd-pre",
                                            "nlls",    "twostep",   "rls",      "ekf"};
    return m;
}

/// The reference error along an orbit is correlated (external fields, model error), so N
/// samples carry only N/τ independent ones (calibration-notes.md §4.2, N_eff) and the
/// white-noise covariance is inflated by τ (see fit.hpp).
double correlationTime(const ObservationRows& data, const calib::CalibrationParams& p) {
    const std::size_t n = data.size();
    std::vector<double> r(n);
    const ReplayResult& res = data.result();
    const std::span<const std::size_t> rows = data.rows();
    for (std::size_t i = 0; i < n; ++i) {
        r[i] = residualOf(res, rows[i], p);
    }
    return calib::integratedCorrelationTime(r, 2000);
}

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

Result<void> screenResiduals(ReplayResult& res, const ReplayOptions& opts,
                             const calib::ModelSpec& spec) {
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
        const auto removed = residualScreen(res, first->params, opts.outlierK, opts.sensorSigma_nT);
        res.residualOutliers = removed;
        res.accepted -= removed;
        if (res.trainCount < static_cast<std::size_t>(calib::paramCount(spec)) + 1) {
            return fail(ErrorCode::INVALID_ARGUMENT,
                        opts.file.string() + ": the residual screen leaves " +
                            std::to_string(res.trainCount) + " training samples");
        }
    }
    return {};
}

std::vector<SetResult> fitMethods(const ReplayResult& res, const std::vector<std::string>& methods,
                                  const FitContext& ctx) {
    const Splits splits(res, methods);
    std::vector<SetResult> fitted(methods.size());
    std::atomic<std::size_t> nextJob{0};
    auto work = [&] {
        for (std::size_t j = nextJob++; j < methods.size(); j = nextJob++) {
            fitOne(methods[j], splits, ctx, fitted[j]);
        }
    };
    const unsigned workers =
        std::min<unsigned>(ctx.threads, std::max<std::size_t>(methods.size(), 1));
    std::vector<std::thread> pool;
    for (unsigned k = 1; k < workers; ++k) {
        pool.emplace_back(work);
    }
    work();
    for (auto& th : pool) {
        th.join();
    }
    return fitted;
}

}  // namespace magcal::replay
