// SPDX-License-Identifier: MIT
#include "calib/bootstrap.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Eigenvalues>

#include "calib/fisher.hpp"
#include "calib/params.hpp"
#include "calib/screening.hpp"
#include "calib/twostep.hpp"
#include "calib/uncertainty.hpp"

namespace magcal::calib {

const char* toString(StartPath path) noexcept {
    switch (path) {
        case StartPath::START_SET:
            return "start-set";
        case StartPath::BOOTSTRAP:
            return "bootstrap";
    }
    return "unknown";
}

namespace {

std::size_t minimumRowsFor(ModelSpec spec, const BootstrapConfig& cfg) noexcept {
    const int p = paramCount(spec);
    return static_cast<std::size_t>(std::max(cfg.minRowsPerParameter * p, p + 1));
}

[[gnu::format(printf, 1, 2)]] std::string fmt(const char* format, ...) {
    char buf[256];
    va_list ap;
    va_start(ap, format);
    std::vsnprintf(buf, sizeof buf, format, ap);
    va_end(ap);
    return buf;
}

bool beyondRule(const Observation& o, const CalibrationParams& set, double maxRel) noexcept {
    const double s = apply(set, o).norm();
    return !std::isfinite(s) || !(o.refMagnitude_nT > 0.0) ||
           std::abs(s - o.refMagnitude_nT) > maxRel * o.refMagnitude_nT;
}

double floorSigma(const Observation& o) noexcept {
    return std::sqrt(o.refSigma_nT * o.refSigma_nT + o.sensorSigma_nT * o.sensorSigma_nT);
}

double medianOf(std::vector<double>& v) {
    const std::size_t m = v.size() / 2;
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(m), v.end());
    return v[m];
}

/// Median and 1.4826·MAD of the residuals at `set`.
void robustScale(std::span<const Observation> rows, const CalibrationParams& set,
                 std::vector<double>& r, double& median, double& sigma) {
    r.resize(rows.size());
    for (std::size_t i = 0; i < rows.size(); ++i) {
        r[i] = apply(set, rows[i]).norm() - rows[i].refMagnitude_nT;
    }
    std::vector<double> tmp = r;
    median = medianOf(tmp);
    for (std::size_t i = 0; i < tmp.size(); ++i) {
        tmp[i] = std::abs(r[i] - median);
    }
    sigma = 1.4826 * medianOf(tmp);
}

std::vector<Observation> subset(std::span<const Observation> rows, const std::vector<bool>& keep) {
    std::vector<Observation> out;
    out.reserve(static_cast<std::size_t>(std::count(keep.begin(), keep.end(), true)));
    for (std::size_t i = 0; i < rows.size(); ++i) {
        if (keep[i]) {
            out.push_back(rows[i]);
        }
    }
    return out;
}

/// Hold the undetermined directions of `set` at the factory set (identity M, zero offsets and
/// hk terms): along them the data carry no usable information (observability(): condition
/// number past UNDETERMINED_CONDITION or 1σ past UNDETERMINED_SIGMA_NT, as field effect), so the
/// fit's value there is noise — a gain of 0.02 or 40 on an axis the field never excited — and a
/// first set must not carry it. Determined directions keep the fit's value: in field-effect
/// units, θ ← θ_f + (I − V_u V_uᵀ)(θ − θ_f). Returns the number of directions held.
int holdUndetermined(std::span<const Observation> rows, ModelSpec spec, CalibrationParams& set) {
    const int p = paramCount(spec);
    const Eigen::MatrixXd f = fisherInformation(rows, spec, set);
    double meanField = 0.0;
    for (const Observation& o : rows) {
        meanField += o.refMagnitude_nT;
    }
    meanField = rows.empty() ? 1.0 : meanField / static_cast<double>(rows.size());
    Eigen::VectorXd d = Eigen::VectorXd::Ones(p);
    const int nm = spec.kind == ModelKind::BIAS ? 0 : (spec.kind == ModelKind::DIAG ? 3 : 6);
    d.head(nm).setConstant(meanField > 0.0 ? meanField : 1.0);
    Eigen::MatrixXd fs = d.cwiseInverse().asDiagonal() * f * d.cwiseInverse().asDiagonal();
    fs = 0.5 * (fs + fs.transpose());
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(fs);
    if (es.info() != Eigen::Success) {
        return 0;
    }
    const Eigen::VectorXd& lam = es.eigenvalues();
    const double lmax = std::max(lam.maxCoeff(), 0.0);
    CalibrationParams factory;
    factory.hkCount = spec.hkCount;
    if (spec.kind == ModelKind::BIAS) {
        factory.matrix = set.matrix;  // the bias model holds M anyway
    }
    const Eigen::VectorXd thetaF = d.asDiagonal() * Eigen::VectorXd(pack(factory, spec));
    Eigen::VectorXd delta = d.asDiagonal() * Eigen::VectorXd(pack(set, spec)) - thetaF;
    int held = 0;
    for (int i = 0; i < p; ++i) {
        const double l = lam(i);
        const double sig = l > 0.0 ? 1.0 / std::sqrt(l) : std::numeric_limits<double>::infinity();
        if (!(l > 0.0) || !(lmax > 0.0) || l * UNDETERMINED_CONDITION < lmax ||
            sig > UNDETERMINED_SIGMA_NT) {
            const Eigen::VectorXd v = es.eigenvectors().col(i);
            delta -= v * v.dot(delta);
            ++held;
        }
    }
    if (held > 0) {
        const Eigen::VectorXd theta = d.cwiseInverse().asDiagonal() * (thetaF + delta);
        unpack(ParamVec(theta), spec, set);
    }
    return held;
}

void markHeld(FitReport& rep, const std::vector<bool>& held);

/// Levenberg–Marquardt on the magnitude residuals (the normal equations of nlls) with the
/// parameters flagged in `held` kept at their start values: rows and columns of a held
/// parameter are removed from the step.
CalibrationParams maskedFit(std::span<const Observation> rows, ModelSpec spec,
                            const CalibrationParams& start, const std::vector<bool>& held,
                            const NllsConfig& cfg, int& iterations) {
    const int p = paramCount(spec);
    CalibrationParams cur = start;
    NormalEquations ne = normalEquations(rows, spec, cur, ResidualForm::MAGNITUDE, cfg.huberK);
    double lambda = cfg.lambda0;
    iterations = 0;
    for (int it = 1; it <= cfg.maxIterations; ++it) {
        iterations = it;
        Eigen::MatrixXd a = ne.a;
        Eigen::VectorXd g = ne.g;
        for (int i = 0; i < p; ++i) {
            if (held[static_cast<std::size_t>(i)]) {
                a.row(i).setZero();
                a.col(i).setZero();
                a(i, i) = 1.0;
                g(i) = 0.0;
            }
        }
        bool accepted = false;
        Eigen::VectorXd step;
        for (int attempt = 0; attempt < 40 && !accepted; ++attempt) {
            Eigen::MatrixXd m = a;
            m.diagonal() += lambda * a.diagonal();
            step = -safeInverse(m, 1e-13, 0.0) * g;
            for (int i = 0; i < p; ++i) {
                if (held[static_cast<std::size_t>(i)]) {
                    step(i) = 0.0;  // exactly: the eigen solve mixes rounding into them
                }
            }
            CalibrationParams cand = cur;
            unpack(ParamVec(Eigen::VectorXd(pack(cur, spec)) + step), spec, cand);
            NormalEquations trial =
                normalEquations(rows, spec, cand, ResidualForm::MAGNITUDE, cfg.huberK);
            if (trial.finite && trial.cost <= ne.cost) {
                accepted = true;
                const double decrease = ne.cost - trial.cost;
                cur = cand;
                ne = std::move(trial);
                lambda = std::max(lambda / 10.0, 1e-12);
                if (step.dot(a * step) < cfg.stepTol ||
                    decrease <= cfg.costRelTol * std::max(ne.cost, 1.0)) {
                    return cur;
                }
            } else {
                lambda = lambda == 0.0 ? 1e-6 : lambda * 10.0;
                if (lambda > 1e12) {
                    return cur;
                }
            }
        }
        if (!accepted) {
            return cur;
        }
    }
    return cur;
}

/// The normal fit (nlls) from `start`; with held parameters the masked fit, reported at its
/// set like any estimator (reportAt).
Result<FitReport> fitRows(std::span<const Observation> rows, ModelSpec spec,
                          const CalibrationParams& start, const std::vector<bool>& held,
                          const BootstrapConfig& cfg) {
    if (std::find(held.begin(), held.end(), true) == held.end()) {
        return fitNlls(DataSplit{rows, {}, {}}, spec, cfg.nlls, &start);
    }
    int iterations = 0;
    const CalibrationParams set = maskedFit(rows, spec, start, held, cfg.nlls, iterations);
    FitReport rep = reportAt(DataSplit{rows, {}, {}}, spec, set, "nlls", iterations,
                             static_cast<std::uint64_t>(iterations), SigmaMode::WHITE);
    std::string names;
    const std::vector<std::string> all = paramNames(spec);
    for (std::size_t i = 0; i < held.size(); ++i) {
        if (held[i]) {
            names += (names.empty() ? "" : ", ") + all[i];
        }
    }
    rep.reason = "Levenberg-Marquardt with " + names + " held at the factory set";
    markHeld(rep, held);
    return rep;
}

/// Held parameters were not estimated: they are undetermined whatever the Fisher matrix at the
/// held value says.
void markHeld(FitReport& rep, const std::vector<bool>& held) {
    const std::vector<std::string>& all = rep.names;
    Observability& ob = rep.observability;
    ob.undetermined.resize(held.size(), false);
    for (std::size_t i = 0; i < held.size(); ++i) {
        if (held[i] && !ob.undetermined[i]) {
            ob.undetermined[i] = true;
            ob.undeterminedParameters.push_back(all[i]);
            ob.undeterminedDirections.push_back(
                WeakDirection{std::numeric_limits<double>::infinity(),
                              all[i] + " (1.00), held at the factory set"});
        }
    }
}

/// Common checks of both entry points: rows present, enough of them, valid.
Result<void> checkRows(std::span<const Observation> rows, ModelSpec spec,
                       const BootstrapConfig& cfg) {
    if (rows.empty()) {
        return fail(ErrorCode::DEGENERATE,
                    "bootstrap: no rows passed the physical checks (every row beyond a physical "
                    "limit: saturated, non-finite, no position, outside the reference model?)");
    }
    const std::size_t need = minimumRowsFor(spec, cfg);
    if (rows.size() < need) {
        return fail(ErrorCode::DEGENERATE,
                    "bootstrap: " + std::to_string(rows.size()) +
                        " rows passed the physical checks; model " + toString(spec.kind) +
                        " needs at least " + std::to_string(need) + " (" +
                        std::to_string(cfg.minRowsPerParameter) + " per parameter)");
    }
    if (auto v = validateObservations(rows, spec, "bootstrap"); !v) {
        return tl::unexpected(v.error());
    }
    return {};
}

}  // namespace

StartSetCheck checkStartSet(std::span<const Observation> rows, const CalibrationParams& start,
                            const BootstrapConfig& config) noexcept {
    StartSetCheck c;
    c.rows = rows.size();
    for (const Observation& o : rows) {
        c.beyond += beyondRule(o, start, config.maxRelativeMismatch) ? 1U : 0U;
    }
    c.explains = c.rows > 0 && static_cast<double>(c.beyond) <=
                                   config.maxMismatchFraction * static_cast<double>(c.rows);
    return c;
}

Result<FirstSet> bootstrapFirstSet(std::span<const Observation> rows, ModelSpec spec,
                                   const BootstrapConfig& config) {
    if (auto v = checkRows(rows, spec, config); !v) {
        return tl::unexpected(v.error());
    }
    FirstSet out;
    bool planar = false;  // one raw direction barely excited: its gain is undetermined
    // No attitude variation: the raw vectors B_M = M⁻¹B + o then move only with |B| and lie on
    // one line; no magnitude fit can separate offset from gain across it.
    {
        Eigen::Vector3d mean = Eigen::Vector3d::Zero();
        for (const Observation& o : rows) {
            mean += Eigen::Vector3d(o.field_S_nT[0], o.field_S_nT[1], o.field_S_nT[2]);
        }
        mean /= static_cast<double>(rows.size());
        Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
        for (const Observation& o : rows) {
            const Eigen::Vector3d d =
                Eigen::Vector3d(o.field_S_nT[0], o.field_S_nT[1], o.field_S_nT[2]) - mean;
            scatter += d * d.transpose();
        }
        scatter /= static_cast<double>(rows.size());
        const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(scatter);
        const Eigen::Vector3d lam = es.eigenvalues().cwiseMax(0.0).cwiseSqrt();  // ascending
        if (!(lam(1) >= config.minSecondSpread_nT)) {
            return fail(ErrorCode::DEGENERATE,
                        fmt("bootstrap: no attitude variation: the raw field stays along one "
                            "line (principal spreads %.0f, %.0f, %.0f nT; at least %.0f nT "
                            "needed across it)",
                            lam(2), lam(1), lam(0), config.minSecondSpread_nT));
        }
        if (!(lam(0) >= config.minSecondSpread_nT) && spec.kind != ModelKind::BIAS) {
            // The closed form's E along that direction is then noise (it can reach I + E ≈ 0,
            // a gain of 0.03): start from the bias-only closed form (M = I) instead, and hold
            // the gains along the direction there.
            planar = true;
            const Eigen::Vector3d v = es.eigenvectors().col(0);
            out.held.assign(static_cast<std::size_t>(paramCount(spec)), false);
            std::string names;
            const std::vector<std::string> all = paramNames(spec);
            for (int a = 0; a < 3; ++a) {
                if (std::abs(v(a)) < 0.3) {
                    continue;
                }
                // M_aa, and for sym the soft iron coupling axis a to the others.
                out.held[static_cast<std::size_t>(a)] = true;
                if (spec.kind == ModelKind::SYM) {
                    for (int j : a == 0   ? std::array{3, 4}
                                 : a == 1 ? std::array{3, 5}
                                          : std::array{4, 5}) {
                        out.held[static_cast<std::size_t>(j)] = true;
                    }
                }
            }
            for (std::size_t i = 0; i < out.held.size(); ++i) {
                if (out.held[i]) {
                    names += (names.empty() ? "" : ", ") + all[i];
                }
            }
            out.warnings.push_back(
                fmt("weakly excited raw direction (%.2f, %.2f, %.2f): spread %.0f nT (< %.0f "
                    "nT); ",
                    v(0), v(1), v(2), lam(0), config.minSecondSpread_nT) +
                names + " undetermined, held at the factory set");
        }
    }
    // Step 1: the closed form, no initial guess.
    CentredAccumulator acc(planar ? ModelKind::BIAS : spec.kind);
    for (const Observation& o : rows) {
        acc.add(o);
    }
    CalibrationParams cf;
    if (!acc.estimate(cf, 5)) {
        CentredAccumulator bias(ModelKind::BIAS);
        for (const Observation& o : rows) {
            bias.add(o);
        }
        if (spec.kind == ModelKind::BIAS || !bias.estimate(cf, 5)) {
            return fail(ErrorCode::DEGENERATE,
                        std::string("bootstrap: the closed-form (centred) estimate failed for "
                                    "model ") +
                            toString(spec.kind) + " on " + std::to_string(rows.size()) +
                            " rows (I + E not positive definite)");
        }
        out.warnings.push_back(std::string("closed-form ") + toString(spec.kind) +
                               " estimate not positive definite; started from the bias-only "
                               "estimate");
    }
    cf.hkCount = spec.hkCount;
    cf = project(cf, spec);
    out.closedForm = cf;
    // Step 2: trim on the MAD of r, refit, until the kept rows stop changing. With a barely
    // excited raw direction the refit holds the gains of the axes along it at the factory set
    // (1, no soft iron): gain and offset along it trade off exactly in |B| (M_zz·(B_z − o_z) → 0
    // either way), and a free gain slides to ~0 or beyond.
    CalibrationParams cur = cf;
    std::vector<double> r;
    std::vector<bool> keep(rows.size(), true), prev;
    const std::size_t need = minimumRowsFor(spec, config);
    for (int it = 0; it <= config.maxRobustIterations; ++it) {
        double median = 0.0, sigma = 0.0;
        robustScale(rows, cur, r, median, sigma);
        std::size_t kept = 0;
        for (std::size_t i = 0; i < rows.size(); ++i) {
            keep[i] =
                std::isfinite(r[i]) &&
                std::abs(r[i] - median) <= config.trimK * std::max(sigma, floorSigma(rows[i]));
            kept += keep[i] ? 1U : 0U;
        }
        out.robustKept = kept;
        out.robustSigma_nT = sigma;
        if (kept < need) {
            return fail(ErrorCode::DEGENERATE,
                        "bootstrap: the robust iteration kept " + std::to_string(kept) + " of " +
                            std::to_string(rows.size()) + " rows; at least " +
                            std::to_string(need) + " needed");
        }
        if (keep == prev || it == config.maxRobustIterations) {
            break;
        }
        const std::vector<Observation> sub = subset(rows, keep);
        if (planar) {
            int iters = 0;
            cur = maskedFit(sub, spec, cur, out.held, config.nlls, iters);
        } else {
            cur = gaussNewton(sub, spec, cur, ResidualForm::MAGNITUDE, true, config.nlls).params;
        }
        out.robustIterations = it + 1;
        prev = keep;
    }
    if (const int held = holdUndetermined(rows, spec, cur); held > 0) {
        out.warnings.push_back("first set: " + std::to_string(held) +
                               " undetermined direction(s) held at the factory set");
    }
    out.params = cur;
    // A first set has no parent to bound its change against: absolute bounds.
    if (spec.kind != ModelKind::BIAS) {
        const Eigen::Matrix3d m = 0.5 * (cur.matrix + cur.matrix.transpose());
        const Eigen::Vector3d ev = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(m).eigenvalues();
        for (int a = 0; a < 3; ++a) {
            if (!(ev(a) >= config.minGain && ev(a) <= config.maxGain)) {
                return fail(ErrorCode::DEGENERATE,
                            fmt("bootstrap: the first set is not plausible: gain (eigenvalue of "
                                "M) %.4g outside [%.3g, %.3g]",
                                ev(a), config.minGain, config.maxGain));
            }
        }
    }
    for (int a = 0; a < 3; ++a) {
        if (!(std::abs(cur.offset_nT(a)) <= config.maxOffset_nT)) {
            const char axis[] = {'x', 'y', 'z'};
            return fail(ErrorCode::DEGENERATE,
                        std::string("bootstrap: the first set is not plausible: offset o_") +
                            axis[a] +
                            fmt(" = %.6g nT beyond the sensor range %.6g nT", cur.offset_nT(a),
                                config.maxOffset_nT));
        }
    }
    return out;
}

Result<ColdStartResult> calibrateFromRows(std::span<const Observation> rows, ModelSpec spec,
                                          const CalibrationParams* start,
                                          const BootstrapConfig& config) {
    if (auto v = checkRows(rows, spec, config); !v) {
        return tl::unexpected(v.error());
    }
    ColdStartResult res;
    res.rows = rows.size();
    res.hadStartSet = start != nullptr;
    CalibrationParams screenSet;
    if (start != nullptr) {
        const StartSetCheck c = checkStartSet(rows, *start, config);
        res.rejectedByStartSet = c.beyond;
        if (c.explains) {
            res.path = StartPath::START_SET;
            screenSet = *start;
        }
    } else {
        CalibrationParams identity;
        identity.hkCount = spec.hkCount;
        res.rejectedByStartSet = checkStartSet(rows, identity, config).beyond;
    }
    if (res.path == StartPath::BOOTSTRAP) {
        auto first = bootstrapFirstSet(rows, spec, config);
        if (!first) {
            return tl::unexpected(first.error());
        }
        res.first = std::move(*first);
        screenSet = res.first.params;
        res.warnings = res.first.warnings;
    }
    // The paper's 25 % rule against the set, then the normal fit.
    std::vector<bool> keep(rows.size());
    for (std::size_t i = 0; i < rows.size(); ++i) {
        keep[i] = !beyondRule(rows[i], screenSet, config.maxRelativeMismatch);
    }
    res.keptByFirstSet = static_cast<std::size_t>(std::count(keep.begin(), keep.end(), true));
    const std::size_t need = minimumRowsFor(spec, config);
    if (res.keptByFirstSet < need) {
        return fail(ErrorCode::DEGENERATE,
                    std::string("bootstrap: the 25 % rule against the ") +
                        (res.path == StartPath::BOOTSTRAP ? "first" : "start") + " set keeps " +
                        std::to_string(res.keptByFirstSet) + " of " + std::to_string(rows.size()) +
                        " rows; at least " + std::to_string(need) + " needed");
    }
    if (static_cast<double>(res.keptByFirstSet) <
        (1.0 - config.maxMismatchFraction) * static_cast<double>(rows.size())) {
        res.warnings.push_back("the " + std::string(toString(res.path)) + " set explains only " +
                               std::to_string(res.keptByFirstSet) + " of " +
                               std::to_string(rows.size()) + " rows (25 % rule)");
    }
    const std::vector<Observation> a = subset(rows, keep);
    const CalibrationParams startFit = project(screenSet, spec);
    std::vector<bool> held = res.first.held;
    held.resize(static_cast<std::size_t>(paramCount(spec)), false);
    auto fit = fitRows(a, spec, startFit, held, config);
    if (!fit) {
        return tl::unexpected(fit.error());
    }
    // The second screening pass: robust outliers under the fitted set, then the final fit.
    if (config.outlierK > 0.0) {
        const std::vector<bool> out = robustOutliers(a, fit->params, config.outlierK);
        std::size_t j = 0;
        for (std::size_t i = 0; i < rows.size(); ++i) {
            if (keep[i]) {
                keep[i] = !out[j];
                ++j;
            }
        }
        const std::vector<Observation> b = subset(rows, keep);
        if (b.size() < need) {
            return fail(ErrorCode::DEGENERATE, "bootstrap: the second screening pass keeps " +
                                                   std::to_string(b.size()) + " rows; at least " +
                                                   std::to_string(need) + " needed");
        }
        const CalibrationParams s2 = fit->params;
        auto fit2 = fitRows(b, spec, s2, held, config);
        if (!fit2) {
            return tl::unexpected(fit2.error());
        }
        fit = std::move(fit2);
    }
    res.kept = keep;
    res.keptFinal = static_cast<std::size_t>(std::count(keep.begin(), keep.end(), true));
    const std::vector<Observation> used = subset(rows, keep);
    if (fit->anyUndetermined()) {
        // The same rule as the first set: the final set holds its undetermined directions at
        // the factory set, and its report (σ, statistics) is taken there.
        CalibrationParams atFactory = fit->params;
        holdUndetermined(used, spec, atFactory);
        if (holdUndetermined(used, spec, atFactory) > 0) {
            const FitReport at = reportAt(DataSplit{used, {}, {}}, spec, atFactory, fit->method,
                                          fit->iterations, fit->steps, SigmaMode::WHITE);
            const std::string reason =
                fit->reason + "; undetermined directions held at the factory set";
            *fit = at;
            fit->reason = reason;
            markHeld(*fit, held);
        }
    }
    if (config.correlatedSigma) {
        inflateForCorrelation(*fit, used);
    }
    res.fit = std::move(*fit);
    res.fit.reason += std::string("; cold start: ") + toString(res.path) + " path";
    for (const WeakDirection& w : res.fit.observability.weak) {
        res.warnings.push_back(fmt("weak direction (1 sigma %.3g nT): ", w.sigma_nT) +
                               w.description);
    }
    for (const WeakDirection& w : res.fit.observability.undeterminedDirections) {
        res.warnings.push_back("undetermined direction: " + w.description);
    }
    return res;
}

BootstrapWindow::BootstrapWindow(std::size_t capacity, ModelSpec spec,
                                 const BootstrapConfig& config)
    : m_spec(spec), m_cfg(config), m_rows(std::max<std::size_t>(capacity, 1)) {}

std::size_t BootstrapWindow::minimumRows() const noexcept {
    return minimumRowsFor(m_spec, m_cfg);
}

bool BootstrapWindow::add(const Observation& obs) noexcept {
    if (m_size == m_rows.size()) {
        return false;
    }
    bool finite = std::isfinite(obs.refMagnitude_nT) && std::isfinite(obs.refSigma_nT) &&
                  std::isfinite(obs.sensorSigma_nT) && std::isfinite(obs.t_unix_s);
    for (double v : obs.field_S_nT) {
        finite = finite && std::isfinite(v);
    }
    if (!finite) {
        return false;
    }
    m_rows[m_size++] = obs;
    return true;
}

Result<ColdStartResult> BootstrapWindow::run(const CalibrationParams* start) const {
    return calibrateFromRows(rows(), m_spec, start, m_cfg);
}

}  // namespace magcal::calib
