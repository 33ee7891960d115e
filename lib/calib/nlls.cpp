// SPDX-License-Identifier: MIT
#include "calib/nlls.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include <Eigen/Eigenvalues>

#include "calib/fisher.hpp"
#include "calib/params.hpp"
#include "calib/twostep.hpp"

namespace magcal::calib {

namespace {

struct Normal {
    ParamMat a;
    ParamVec g;
    double cost{0.0};
    bool finite{true};
};

/// Accumulate the (robustly) weighted normal equations at params; returns the cost.
void accumulate(std::span<const Observation> data, ModelSpec spec, const CalibrationParams& params,
                ResidualForm form, double huberK, bool wantNormal, Normal& out) {
    const int p = paramCount(spec);
    if (wantNormal) {
        out.a.setZero(p, p);
        out.g.setZero(p);
    }
    out.cost = 0.0;
    out.finite = true;
    Linearisation lin;
    // Mean of the squared-magnitude noise: E|M ε|² − E δ² (TWOSTEP's μ_k).
    const double trMtM = params.matrix.squaredNorm();
    for (const Observation& o : data) {
        linearise(spec, params, o, lin);
        double r = lin.residual_nT;
        double var = lin.variance_nT2;
        if (form == ResidualForm::SQUARED) {
            const double mu =
                o.sensorSigma_nT * o.sensorSigma_nT * trMtM - o.refSigma_nT * o.refSigma_nT;
            r = lin.magnitude_nT * lin.magnitude_nT - o.refMagnitude_nT * o.refMagnitude_nT - mu;
            var = 4.0 * o.refMagnitude_nT * o.refMagnitude_nT * lin.variance_nT2;
            lin.jacobian *= 2.0 * lin.magnitude_nT;
        }
        if (!(var > 0.0)) {
            continue;
        }
        const double e = r / std::sqrt(var);
        double w = 1.0;
        if (huberK > 0.0 && std::abs(e) > huberK) {
            w = huberK / std::abs(e);
            out.cost += huberK * std::abs(e) - 0.5 * huberK * huberK;
        } else {
            out.cost += 0.5 * e * e;
        }
        if (wantNormal) {
            out.a.selfadjointView<Eigen::Lower>().rankUpdate(lin.jacobian, w / var);
            out.g += lin.jacobian * (w * r / var);
        }
    }
    if (!std::isfinite(out.cost)) {
        out.finite = false;
    }
    if (wantNormal) {
        out.a = out.a.selfadjointView<Eigen::Lower>();
    }
}

/// Solve (A + λ D) δ = −g by a symmetric eigen-decomposition; null directions get no step.
ParamVec dampedStep(const ParamMat& a, const ParamVec& g, double lambda) {
    ParamMat m = a;
    const double dmax = a.diagonal().cwiseAbs().maxCoeff();
    for (Eigen::Index i = 0; i < m.rows(); ++i) {
        m(i, i) += lambda * (a(i, i) + 1e-12 * dmax);
    }
    Eigen::SelfAdjointEigenSolver<ParamMat> es(m);
    const auto& lam = es.eigenvalues();
    const double lmax = std::max(lam.maxCoeff(), 0.0);
    ParamVec proj = es.eigenvectors().transpose() * g;
    for (Eigen::Index i = 0; i < proj.size(); ++i) {
        proj(i) = lam(i) > 1e-13 * lmax && lam(i) > 0.0 ? -proj(i) / lam(i) : 0.0;
    }
    return es.eigenvectors() * proj;
}

}  // namespace

GnOutcome gaussNewton(std::span<const Observation> data, ModelSpec spec,
                      const CalibrationParams& start, ResidualForm form, bool levenberg,
                      const NllsConfig& config) {
    GnOutcome out;
    out.params = project(start, spec);
    ParamVec theta = pack(out.params, spec);
    Normal cur;
    accumulate(data, spec, out.params, form, config.huberK, true, cur);
    if (!cur.finite) {
        out.reason = "non-finite cost at the start";
        return out;
    }
    double lambda = levenberg ? config.lambda0 : 0.0;
    Normal trial;
    for (int it = 1; it <= config.maxIterations; ++it) {
        out.iterations = it;
        bool accepted = false;
        ParamVec step;
        CalibrationParams candidate = out.params;
        for (int attempt = 0; attempt < 40 && !accepted; ++attempt) {
            step = dampedStep(cur.a, cur.g, lambda);
            if (!levenberg && attempt > 0) {
                step *= std::ldexp(1.0, -attempt);
            }
            ParamVec t2 = theta + step;
            unpack(t2, spec, candidate);
            accumulate(data, spec, candidate, form, config.huberK, false, trial);
            if (trial.finite && trial.cost <= cur.cost) {
                accepted = true;
                theta = t2;
            } else if (levenberg) {
                lambda = lambda == 0.0 ? 1e-6 : lambda * 10.0;
                if (lambda > 1e12) {
                    break;
                }
            } else if (attempt > 30) {
                break;
            }
        }
        const double mahal = step.dot(cur.a * step);
        if (!accepted) {
            // No decrease in any direction: at a minimum to numerical precision when the
            // proposed undamped step was already negligible.
            out.converged = mahal < 1e3 * config.stepTol || cur.g.norm() == 0.0;
            out.reason = out.converged ? "no further decrease (at minimum)"
                                       : "damping limit reached without decrease";
            return out;
        }
        const double decrease = cur.cost - trial.cost;
        out.params = candidate;
        accumulate(data, spec, out.params, form, config.huberK, true, cur);
        if (levenberg) {
            lambda = std::max(lambda / 10.0, 1e-12);
        }
        if (mahal < config.stepTol) {
            out.converged = true;
            out.reason = "step below tolerance";
            return out;
        }
        if (decrease <= config.costRelTol * std::max(cur.cost, 1.0)) {
            out.converged = true;
            out.reason = "cost decrease below tolerance";
            return out;
        }
    }
    out.reason = "iteration limit " + std::to_string(config.maxIterations) + " reached";
    return out;
}

Result<FitReport> fitNlls(const DataSplit& split, ModelSpec spec, const NllsConfig& config,
                          const CalibrationParams* start) {
    if (auto v = validateObservations(split.train, spec, "train"); !v) {
        return tl::unexpected(v.error());
    }
    CalibrationParams init;
    init.hkCount = spec.hkCount;
    if (start != nullptr) {
        init = project(*start, spec);
    } else if (auto lin = centredLinearEstimate(split.train, spec.kind); lin) {
        init = project(*lin, spec);
    }
    init.hkCount = spec.hkCount;
    GnOutcome gn = gaussNewton(split.train, spec, init, ResidualForm::MAGNITUDE, true, config);
    FitReport rep;
    rep.method = "nlls";
    finishReport(split, spec, gn.params, rep);
    rep.iterations = gn.iterations;
    rep.converged = gn.converged;
    rep.reason = gn.reason;
    return rep;
}

}  // namespace magcal::calib
