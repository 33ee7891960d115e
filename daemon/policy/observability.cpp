// SPDX-License-Identifier: Apache-2.0
#include "policy/observability.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Eigenvalues>

namespace magcal::policy {

calib::Observability gateObservability(const calib::Observability& o, double maxConditionNumber,
                                       double weakSigma_nT) {
    // lib/calib flags a direction weak when its eigenvalue is below λ_max/1e3; the policy's
    // own limit is policy.max_condition_number (default 1e4), so re-apply the ratio with it and
    // keep calib's absolute criterion (σ of the direction above weakSigma_nT).
    calib::Observability g;
    g.conditionNumber = o.conditionNumber;
    g.sigma_nT = o.sigma_nT;
    double sMin = std::numeric_limits<double>::infinity();
    for (double s : o.sigma_nT) {
        if (s > 0.0) {
            sMin = std::min(sMin, s);
        }
    }
    for (const calib::WeakDirection& w : o.weak) {
        const double ratio = (w.sigma_nT / sMin) * (w.sigma_nT / sMin);
        if (std::isfinite(w.sigma_nT) && w.sigma_nT <= weakSigma_nT &&
            ratio <= maxConditionNumber) {
            continue;
        }
        g.weak.push_back(w);
        // "M22 (0.97) + o_y (0.24)": the names before each " (".
        std::size_t pos = 0;
        while (pos < w.description.size()) {
            const std::size_t open = w.description.find(" (", pos);
            if (open == std::string::npos) {
                break;
            }
            const std::string name = w.description.substr(pos, open - pos);
            if (std::find(g.weakParameters.begin(), g.weakParameters.end(), name) ==
                g.weakParameters.end()) {
                g.weakParameters.push_back(name);
            }
            const std::size_t plus = w.description.find(" + ", open);
            pos = plus == std::string::npos ? w.description.size() : plus + 3;
        }
    }
    return g;
}

void addWeakHkTerms(std::size_t channels, std::uint64_t n, const Eigen::Vector4d& mean,
                    const Eigen::Matrix4d& scatter, std::vector<std::string>& weakParameters) {
    const auto c = static_cast<Eigen::Index>(std::min<std::size_t>(channels, 4));
    if (c == 0 || n < 2) {
        return;
    }
    const Eigen::MatrixXd cov = scatter.topLeftCorner(c, c) / static_cast<double>(n);
    // Pseudo-inverse through the eigen-decomposition: a singular covariance (a constant or two
    // proportional channels) gives an infinite (Cov⁻¹)_kk, i.e. no unexplained variation.
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(cov);
    const double lmax = std::max(es.eigenvalues().maxCoeff(), 0.0);
    for (Eigen::Index k = 0; k < c; ++k) {
        const double meanSquare = mean(k) * mean(k) + cov(k, k);
        if (!(meanSquare > 0.0)) {
            continue;  // always zero: no effect, not weak
        }
        double inv = 0.0;  // (Cov⁻¹)_kk
        for (Eigen::Index j = 0; j < c; ++j) {
            const double l = es.eigenvalues()(j);
            const double v = es.eigenvectors()(k, j);
            inv += l > 1e-12 * lmax && l > 0.0 ? v * v / l : (v * v > 1e-24 ? 1e300 : 0.0);
        }
        const double unexplained = inv > 0.0 ? 1.0 / inv : 0.0;
        if (unexplained < 1e-3 * meanSquare) {
            weakParameters.push_back("c" + std::to_string(k));
        }
    }
}

void HkMoments::add(const calib::Observation& obs) noexcept {
    const int k = std::min<int>(obs.hkCount, static_cast<int>(m_channels));
    if (k <= 0) {
        return;
    }
    Eigen::Vector4d h = Eigen::Vector4d::Zero();
    for (int i = 0; i < std::min(k, 4); ++i) {
        h(i) = obs.hk[static_cast<std::size_t>(i)];
    }
    ++m_n;
    const Eigen::Vector4d d = h - m_mean;
    m_mean += d / static_cast<double>(m_n);
    m_scatter += d * (h - m_mean).transpose();
}

void HkMoments::reset() noexcept {
    m_n = 0;
    m_mean.setZero();
    m_scatter.setZero();
}

void HkMoments::addWeak(std::vector<std::string>& weakParameters) const {
    addWeakHkTerms(std::min<std::size_t>(m_channels, 4), m_n, m_mean, m_scatter, weakParameters);
}

}  // namespace magcal::policy
