// SPDX-License-Identifier: MIT
#include "calib/fisher.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>
#include <vector>

#include <Eigen/Eigenvalues>

#include "calib/params.hpp"

namespace magcal::calib {

bool linearise(ModelSpec spec, const CalibrationParams& params, const Observation& obs,
               Linearisation& out) noexcept {
    const int p = paramCount(spec);
    out.jacobian.setZero(p);
    Eigen::Vector3d u(obs.field_S_nT[0], obs.field_S_nT[1], obs.field_S_nT[2]);
    u -= params.offset_nT;
    const int k = std::min<int>(spec.hkCount, static_cast<int>(MAX_HK));
    for (int c = 0; c < k; ++c) {
        const double h = c < obs.hkCount ? obs.hk[static_cast<std::size_t>(c)] : 0.0;
        u -= params.hk_nT_per_unit.col(c) * h;
    }
    const Eigen::Vector3d y = params.matrix * u;
    const double s = y.norm();
    out.magnitude_nT = s;
    out.residual_nT = s - obs.refMagnitude_nT;
    const double sr2 = obs.refSigma_nT * obs.refSigma_nT;
    const double ss2 = obs.sensorSigma_nT * obs.sensorSigma_nT;
    if (!(s > 0.0) || !std::isfinite(s)) {
        out.variance_nT2 = sr2 + ss2;
        return false;
    }
    const Eigen::Vector3d yh = y / s;
    const Eigen::Vector3d mty = params.matrix.transpose() * yh;
    out.variance_nT2 = sr2 + ss2 * mty.squaredNorm();
    int i = 0;
    if (spec.kind != ModelKind::BIAS) {
        for (int a = 0; a < 3; ++a) {
            out.jacobian(i++) = yh(a) * u(a);
        }
    }
    if (spec.kind == ModelKind::SYM) {
        out.jacobian(i++) = yh(0) * u(1) + yh(1) * u(0);
        out.jacobian(i++) = yh(0) * u(2) + yh(2) * u(0);
        out.jacobian(i++) = yh(1) * u(2) + yh(2) * u(1);
    }
    out.jacobian.segment<3>(i) = -mty;
    i += 3;
    for (int c = 0; c < k; ++c) {
        const double h = c < obs.hkCount ? obs.hk[static_cast<std::size_t>(c)] : 0.0;
        out.jacobian.segment<3>(i) = -h * mty;
        i += 3;
    }
    return true;
}

ResidualStats residualStats(std::span<const Observation> data,
                            const CalibrationParams& params) noexcept {
    ResidualAccumulator acc;
    for (const Observation& o : data) {
        acc.add(apply(params, o).norm() - o.refMagnitude_nT);
    }
    return acc.stats();
}

Eigen::MatrixXd fisherInformation(std::span<const Observation> data, ModelSpec spec,
                                  const CalibrationParams& params) {
    const int p = paramCount(spec);
    ParamMat f = ParamMat::Zero(p, p);
    Linearisation lin;
    for (const Observation& o : data) {
        if (linearise(spec, params, o, lin) && lin.variance_nT2 > 0.0) {
            f.selfadjointView<Eigen::Lower>().rankUpdate(lin.jacobian, 1.0 / lin.variance_nT2);
        }
    }
    Eigen::MatrixXd out = f.selfadjointView<Eigen::Lower>();
    return out;
}

Eigen::MatrixXd safeInverse(const Eigen::MatrixXd& fisher, double relTol, double hugeVariance) {
    const Eigen::MatrixXd sym = 0.5 * (fisher + fisher.transpose());
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(sym);
    if (es.info() != Eigen::Success) {
        return Eigen::MatrixXd::Identity(fisher.rows(), fisher.cols()) * hugeVariance;
    }
    const Eigen::VectorXd& lam = es.eigenvalues();
    const double lmax = lam.size() > 0 ? std::max(lam.maxCoeff(), 0.0) : 0.0;
    Eigen::VectorXd inv(lam.size());
    for (Eigen::Index i = 0; i < lam.size(); ++i) {
        inv(i) = (lam(i) > relTol * lmax && lam(i) > 0.0) ? 1.0 / lam(i) : hugeVariance;
    }
    return es.eigenvectors() * inv.asDiagonal() * es.eigenvectors().transpose();
}

namespace {
Eigen::VectorXd effectScale(ModelSpec spec, double meanField_nT) {
    const int p = paramCount(spec);
    Eigen::VectorXd d = Eigen::VectorXd::Ones(p);
    const int nm = spec.kind == ModelKind::BIAS ? 0 : (spec.kind == ModelKind::DIAG ? 3 : 6);
    for (int i = 0; i < nm; ++i) {
        d(i) = meanField_nT > 0.0 ? meanField_nT : 1.0;
    }
    return d;
}
}  // namespace

Observability observability(const Eigen::MatrixXd& fisher, ModelSpec spec, double meanField_nT,
                            double weakSigma_nT, double weakRatio) {
    Observability ob;
    const int p = paramCount(spec);
    if (fisher.rows() != p || p == 0) {
        return ob;
    }
    const Eigen::VectorXd d = effectScale(spec, meanField_nT);
    // θ_effect = D θ, so F_effect = D⁻¹ F D⁻¹ (units 1/nT²).
    Eigen::MatrixXd fs = d.cwiseInverse().asDiagonal() * fisher * d.cwiseInverse().asDiagonal();
    fs = 0.5 * (fs + fs.transpose());
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(fs);
    if (es.info() != Eigen::Success) {
        ob.conditionNumber = std::numeric_limits<double>::infinity();
        ob.undetermined.assign(static_cast<std::size_t>(p), true);
        ob.undeterminedParameters = paramNames(spec);
        return ob;
    }
    const Eigen::VectorXd lam = es.eigenvalues();  // ascending
    const double lmax = std::max(lam.maxCoeff(), 0.0);
    const double lmin = lam.minCoeff();
    ob.conditionNumber = lmin > 0.0 ? lmax / lmin : std::numeric_limits<double>::infinity();
    const std::vector<std::string> names = paramNames(spec);
    std::vector<bool> flagged(static_cast<std::size_t>(p), false);
    ob.undetermined.assign(static_cast<std::size_t>(p), false);
    {
        // The weakest direction (smallest eigenvalue), sign fixed by its largest entry so
        // that two reports of the same data print the same vector.
        const Eigen::VectorXd v = es.eigenvectors().col(0);
        Eigen::Index big = 0;
        v.cwiseAbs().maxCoeff(&big);
        const double sign = v(big) < 0.0 ? -1.0 : 1.0;
        ob.weakestDirection.resize(static_cast<std::size_t>(p));
        for (int j = 0; j < p; ++j) {
            ob.weakestDirection[static_cast<std::size_t>(j)] = sign * v(j);
        }
        ob.weakestSigma_nT =
            lam(0) > 0.0 ? 1.0 / std::sqrt(lam(0)) : std::numeric_limits<double>::infinity();
    }
    for (int i = 0; i < p; ++i) {
        const double l = lam(i);
        const double sig = l > 0.0 ? 1.0 / std::sqrt(l) : std::numeric_limits<double>::infinity();
        ob.sigma_nT.push_back(sig);
        // Undetermined: no usable information (rank deficiency, a condition number past what
        // a double solve resolves, or a 1σ larger than a quarter of the field).
        if (!(l > 0.0) || !(lmax > 0.0) || l * UNDETERMINED_CONDITION < lmax ||
            sig > UNDETERMINED_SIGMA_NT) {
            const Eigen::VectorXd v = es.eigenvectors().col(i);
            WeakDirection u;
            u.sigma_nT = sig;
            std::vector<int> idx(static_cast<std::size_t>(p));
            std::iota(idx.begin(), idx.end(), 0);
            std::sort(idx.begin(), idx.end(),
                      [&](int a, int b) { return std::abs(v(a)) > std::abs(v(b)); });
            for (int j : idx) {
                const auto ju = static_cast<std::size_t>(j);
                if (std::abs(v(j)) >= UNDETERMINED_WEIGHT) {
                    ob.undetermined[ju] = true;
                }
                if (std::abs(v(j)) >= 0.3 || u.description.empty()) {
                    char buf[64];
                    std::snprintf(buf, sizeof buf, "%s%s (%.2f)",
                                  u.description.empty() ? "" : " + ", names[ju].c_str(),
                                  std::abs(v(j)));
                    u.description += buf;
                }
            }
            ob.undeterminedDirections.push_back(std::move(u));
        }
        if (sig > weakSigma_nT || l < lmax / weakRatio) {
            WeakDirection w;
            w.sigma_nT = sig;
            const Eigen::VectorXd v = es.eigenvectors().col(i);
            std::vector<int> idx(static_cast<std::size_t>(p));
            std::iota(idx.begin(), idx.end(), 0);
            std::sort(idx.begin(), idx.end(),
                      [&](int a, int b) { return std::abs(v(a)) > std::abs(v(b)); });
            for (int j : idx) {
                if (std::abs(v(j)) < 0.3 && !w.description.empty()) {
                    break;
                }
                char buf[64];
                std::snprintf(buf, sizeof buf, "%s%s (%.2f)", w.description.empty() ? "" : " + ",
                              names[static_cast<std::size_t>(j)].c_str(), std::abs(v(j)));
                w.description += buf;
                if (!flagged[static_cast<std::size_t>(j)]) {
                    flagged[static_cast<std::size_t>(j)] = true;
                    ob.weakParameters.push_back(names[static_cast<std::size_t>(j)]);
                }
            }
            ob.weak.push_back(std::move(w));
        }
    }
    for (int j = 0; j < p; ++j) {
        if (ob.undetermined[static_cast<std::size_t>(j)]) {
            ob.undeterminedParameters.push_back(names[static_cast<std::size_t>(j)]);
        }
    }
    return ob;
}

Result<void> validateObservations(std::span<const Observation> data, ModelSpec spec,
                                  const char* what) {
    const std::string set(what);
    if (data.empty()) {
        return fail(ErrorCode::INVALID_ARGUMENT, set + " set is empty");
    }
    const std::size_t need = static_cast<std::size_t>(paramCount(spec)) + 1;
    if (spec.hkCount > MAX_HK) {
        return fail(ErrorCode::INVALID_ARGUMENT, "model asks for " + std::to_string(spec.hkCount) +
                                                     " housekeeping channels; at most " +
                                                     std::to_string(MAX_HK));
    }
    for (std::size_t i = 0; i < data.size(); ++i) {
        const Observation& o = data[i];
        const std::string at = set + " observation " + std::to_string(i);
        for (int a = 0; a < 3; ++a) {
            if (!std::isfinite(o.field_S_nT[static_cast<std::size_t>(a)])) {
                return fail(ErrorCode::INVALID_ARGUMENT,
                            at + ": field_S_nT[" + std::to_string(a) + "] is not finite");
            }
        }
        if (!std::isfinite(o.refMagnitude_nT) || !(o.refMagnitude_nT > 0.0)) {
            return fail(ErrorCode::INVALID_ARGUMENT,
                        at + ": refMagnitude_nT = " + std::to_string(o.refMagnitude_nT) +
                            " (must be finite and > 0)");
        }
        if (!std::isfinite(o.refSigma_nT) || o.refSigma_nT < 0.0 ||
            !std::isfinite(o.sensorSigma_nT) || o.sensorSigma_nT < 0.0) {
            return fail(ErrorCode::INVALID_ARGUMENT, at + ": sigmas must be finite and >= 0 (ref " +
                                                         std::to_string(o.refSigma_nT) +
                                                         ", sensor " +
                                                         std::to_string(o.sensorSigma_nT) + ")");
        }
        if (o.refSigma_nT == 0.0 && o.sensorSigma_nT == 0.0) {
            return fail(ErrorCode::INVALID_ARGUMENT,
                        at + ": refSigma_nT and sensorSigma_nT are both 0 (no weight)");
        }
        if (!std::isfinite(o.t_unix_s)) {
            return fail(ErrorCode::INVALID_ARGUMENT, at + ": t_unix_s is not finite");
        }
        if (o.hkCount < spec.hkCount) {
            return fail(ErrorCode::INVALID_ARGUMENT,
                        at + ": has " + std::to_string(o.hkCount) +
                            " housekeeping channels, the model needs " +
                            std::to_string(spec.hkCount));
        }
        for (int c = 0; c < spec.hkCount; ++c) {
            if (!std::isfinite(o.hk[static_cast<std::size_t>(c)])) {
                return fail(ErrorCode::INVALID_ARGUMENT,
                            at + ": hk[" + std::to_string(c) + "] is not finite");
            }
        }
    }
    auto key = [&](std::size_t i) {
        const Observation& o = data[i];
        return std::array<double, 4>{o.t_unix_s, o.field_S_nT[0], o.field_S_nT[1], o.field_S_nT[2]};
    };
    // Fast path: data in strictly increasing (time, field) order, the usual case, has no
    // duplicate and needs no sort (the sort of 1M indices was ~3 % of a 1M-row replay).
    bool increasing = true;
    for (std::size_t j = 1; j < data.size() && increasing; ++j) {
        increasing = key(j - 1) < key(j);
    }
    std::vector<std::size_t> idx(increasing ? 0 : data.size());
    std::iota(idx.begin(), idx.end(), std::size_t{0});
    std::sort(idx.begin(), idx.end(), [&](std::size_t a, std::size_t b) {
        return key(a) < key(b) || (key(a) == key(b) && a < b);
    });
    for (std::size_t j = 1; j < idx.size(); ++j) {
        if (key(idx[j]) == key(idx[j - 1])) {
            return fail(ErrorCode::INVALID_ARGUMENT,
                        set + " observation " + std::to_string(idx[j]) +
                            " duplicates observation " + std::to_string(idx[j - 1]) +
                            " (same time and field)");
        }
    }
    if (data.size() < need) {
        return fail(ErrorCode::DEGENERATE, set + " set has " + std::to_string(data.size()) +
                                               " samples; model " + toString(spec.kind) +
                                               " needs at least " + std::to_string(need));
    }
    return {};
}

Result<Eigen::MatrixXd> cramerRaoBound(std::span<const Observation> data, ModelSpec spec,
                                       const CalibrationParams& truth, double sensorSigma_nT,
                                       double refSigma_nT) {
    if (!std::isfinite(sensorSigma_nT) || !std::isfinite(refSigma_nT) || sensorSigma_nT < 0.0 ||
        refSigma_nT < 0.0 || (sensorSigma_nT == 0.0 && refSigma_nT == 0.0)) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    "cramerRaoBound: sigmas must be finite, >= 0 and not both 0 (sensor " +
                        std::to_string(sensorSigma_nT) + ", ref " + std::to_string(refSigma_nT) +
                        ")");
    }
    if (auto v = validateObservations(data, spec, "CRLB"); !v) {
        return tl::unexpected(v.error());
    }
    std::vector<Observation> copy(data.begin(), data.end());
    for (Observation& o : copy) {
        o.sensorSigma_nT = sensorSigma_nT;
        o.refSigma_nT = refSigma_nT;
    }
    return safeInverse(fisherInformation(copy, spec, truth));
}

void finishReport(const DataSplit& split, ModelSpec spec, const CalibrationParams& params,
                  FitReport& report) {
    report.model = spec;
    report.params = project(params, spec);
    report.params.hkCount = spec.hkCount;
    report.names = paramNames(spec);
    const int p = paramCount(spec);
    const ParamVec theta = pack(report.params, spec);
    report.values = theta;
    const Eigen::MatrixXd f = fisherInformation(split.train, spec, report.params);
    double chi2 = 0.0;
    double meanField = 0.0;
    Linearisation lin;
    for (const Observation& o : split.train) {
        linearise(spec, report.params, o, lin);
        if (lin.variance_nT2 > 0.0) {
            chi2 += lin.residual_nT * lin.residual_nT / lin.variance_nT2;
        }
        meanField += o.refMagnitude_nT;
    }
    const double n = static_cast<double>(split.train.size());
    meanField = n > 0 ? meanField / n : 0.0;
    const double dof = n - p;
    report.residualVariance = dof > 0 ? chi2 / dof : 1.0;
    report.covariance = safeInverse(f) * report.residualVariance;
    report.sigma = report.covariance.diagonal().cwiseMax(0.0).cwiseSqrt();
    report.observability = observability(f, spec, meanField);
    report.train = residualStats(split.train, report.params);
    report.val = residualStats(split.val, report.params);
    report.test = residualStats(split.test, report.params);
}

}  // namespace magcal::calib
