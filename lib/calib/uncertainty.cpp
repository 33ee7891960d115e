// SPDX-License-Identifier: MIT
#include "calib/uncertainty.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <vector>

#include "calib/fisher.hpp"
#include "calib/params.hpp"

namespace magcal::calib {

double integratedCorrelationTime(std::span<double> r, std::size_t maxLag) {
    const std::size_t n = r.size();
    if (n < 20) {
        return 1.0;
    }
    double mean = 0.0;
    for (const double v : r) {
        mean += v;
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
    for (std::size_t k0 = 1; k0 <= lags; k0 += LAGS) {
        const std::size_t nk = std::min(LAGS, lags - k0 + 1);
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

double correlationTime(std::span<const Observation> timeOrdered, const CalibrationParams& params,
                       std::size_t maxLag) {
    std::vector<double> r(timeOrdered.size());
    for (std::size_t i = 0; i < r.size(); ++i) {
        r[i] = apply(params, timeOrdered[i]).norm() - timeOrdered[i].refMagnitude_nT;
    }
    return integratedCorrelationTime(r, maxLag);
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
