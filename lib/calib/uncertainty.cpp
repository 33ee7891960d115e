// SPDX-License-Identifier: MIT
#include "calib/uncertainty.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

#include "calib/fisher.hpp"
#include "calib/params.hpp"

namespace magcal::calib {

double correlationTime(std::span<const Observation> timeOrdered, const CalibrationParams& params,
                       std::size_t maxLag) {
    const std::size_t n = timeOrdered.size();
    if (n < 20) {
        return 1.0;
    }
    std::vector<double> r(n);
    double mean = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
        r[i] = apply(params, timeOrdered[i]).norm() - timeOrdered[i].refMagnitude_nT;
        mean += r[i];
    }
    mean /= static_cast<double>(n);
    double var = 0.0;
    for (double& v : r) {
        v -= mean;
        var += v * v;
    }
    if (!(var > 0.0) || !std::isfinite(var)) {
        return 1.0;
    }
    double tau = 1.0;
    const std::size_t lags = std::min(maxLag, n / 4);
    for (std::size_t k = 1; k <= lags; ++k) {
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

double inflateForCorrelation(FitReport& report, std::span<const Observation> trainTimeOrdered,
                             std::size_t maxLag) {
    const double tau = correlationTime(trainTimeOrdered, report.params, maxLag);
    report.covariance *= tau;
    report.sigma *= std::sqrt(tau);
    report.sigmaInflation *= std::sqrt(tau);
    return tau;
}

FitReport reportAt(const DataSplit& split, ModelSpec spec, const CalibrationParams& params,
                   const std::string& method, int iterations, std::uint64_t steps, SigmaMode mode) {
    FitReport rep;
    rep.method = method;
    finishReport(split, spec, params, rep);
    rep.iterations = iterations;
    rep.steps = steps;
    rep.converged = true;
    rep.reason = "σ at the given set: inverse Fisher × reduced χ² over " +
                 std::to_string(split.train.size()) + " samples";
    if (mode == SigmaMode::CORRELATED) {
        const double tau = inflateForCorrelation(rep, split.train);
        char buf[64];
        std::snprintf(buf, sizeof buf, ", × τ = %.3g (correlated residuals)", tau);
        rep.reason += buf;
    }
    return rep;
}

Eigen::Matrix<double, 3, Eigen::Dynamic, 0, 3, MAX_PARAMS> calibratedJacobian(
    ModelSpec spec, const CalibrationParams& params, const Observation& obs) noexcept {
    const int p = paramCount(spec);
    Eigen::Matrix<double, 3, Eigen::Dynamic, 0, 3, MAX_PARAMS> j(3, p);
    j.setZero();
    Eigen::Vector3d u(obs.field_S_nT[0], obs.field_S_nT[1], obs.field_S_nT[2]);
    u -= params.offset_nT;
    const int k = std::min<int>(spec.hkCount, static_cast<int>(MAX_HK));
    for (int c = 0; c < k; ++c) {
        const double h = c < obs.hkCount ? obs.hk[static_cast<std::size_t>(c)] : 0.0;
        u -= params.hk_nT_per_unit.col(c) * h;
    }
    int i = 0;
    if (spec.kind != ModelKind::BIAS) {
        for (int a = 0; a < 3; ++a) {
            j(a, i++) = u(a);  // ∂(M u)/∂M_aa = e_a u_a
        }
    }
    if (spec.kind == ModelKind::SYM) {
        // M symmetric: one parameter moves M_ab and M_ba together.
        constexpr int PAIRS[3][2] = {{0, 1}, {0, 2}, {1, 2}};
        for (const auto& ab : PAIRS) {
            j(ab[0], i) = u(ab[1]);
            j(ab[1], i) = u(ab[0]);
            ++i;
        }
    }
    j.middleCols<3>(i) = -params.matrix;
    i += 3;
    for (int c = 0; c < k; ++c) {
        const double h = c < obs.hkCount ? obs.hk[static_cast<std::size_t>(c)] : 0.0;
        j.middleCols<3>(i) = -h * params.matrix;
        i += 3;
    }
    return j;
}

Eigen::Matrix3d calibratedCovariance(ModelSpec spec, const CalibrationParams& params,
                                     const Eigen::MatrixXd& covariance,
                                     const Observation& obs) noexcept {
    const double ss2 = obs.sensorSigma_nT * obs.sensorSigma_nT;
    Eigen::Matrix3d out = ss2 * (params.matrix * params.matrix.transpose());
    const int p = paramCount(spec);
    if (covariance.rows() != p || covariance.cols() != p || p == 0) {
        return out;
    }
    const auto j = calibratedJacobian(spec, params, obs);
    // Fixed-maximum copies and coefficient-based products: no heap, whatever the size.
    const ParamMat c = covariance;
    const Eigen::Matrix<double, 3, Eigen::Dynamic, 0, 3, MAX_PARAMS> jc = j.lazyProduct(c);
    out += jc.lazyProduct(j.transpose());
    return 0.5 * (out + out.transpose());
}

}  // namespace magcal::calib
