// SPDX-License-Identifier: MIT
#include "calib/rls_hk.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Eigenvalues>
#include <Eigen/LU>

#include "calib/params.hpp"
#include "calib/twostep_detail.hpp"

namespace magcal::calib {

namespace {
using detail::coreDim;
using detail::eOf;
using detail::SCALE_NT;

int clampK(ModelSpec spec) noexcept {
    return std::min<int>(spec.hkCount, static_cast<int>(MAX_HK));
}

/// Pseudo-inverse solve of a symmetric positive semi-definite system after Jacobi scaling
/// (the regressors span many orders of magnitude: fields, currents, temperatures and their
/// products). A zero diagonal (a regressor that never varied) or a relative eigenvalue below
/// 1e-12 is a null direction: it gets no component.
template <class M, class V>
V solveScaled(const M& a, const V& b) noexcept {
    const Eigen::Index n = b.size();
    V d(n);
    for (Eigen::Index i = 0; i < n; ++i) {
        const double aii = a(i, i);
        d(i) = aii > 0.0 && std::isfinite(aii) ? 1.0 / std::sqrt(aii) : 0.0;
    }
    M s = d.asDiagonal() * a * d.asDiagonal();
    s = (0.5 * (s + s.transpose())).eval();
    const V x = detail::pseudoInverseSolve<V>(s, d.cwiseProduct(b));
    return d.cwiseProduct(x);
}

constexpr int MAXV = static_cast<int>(MAX_HK) + 1;
using VMat = Eigen::Matrix<double, 3, Eigen::Dynamic, 0, 3, MAXV>;
using PhiMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, MAXV, MAXV>;
}  // namespace

int rlsRegressorCount(ModelSpec spec) noexcept {
    const int k = clampK(spec);
    return coreDim(spec.kind) + 4 * k + k * (k + 1) / 2;
}

HkCentredAccumulator::HkCentredAccumulator(ModelSpec spec, const Eigen::Matrix3d& baseMatrix)
    : m_spec{spec.kind, static_cast<std::uint8_t>(clampK(spec))},
      m_k(clampK(spec)),
      m_p(coreDim(spec.kind)),
      m_n(coreDim(spec.kind) + 3 * clampK(spec)),
      m_nx(rlsRegressorCount(spec)),
      m_base(baseMatrix) {
    reset();
}

void HkCentredAccumulator::reset() noexcept {
    detail::resetStatistics(m_s, m_nx);
}

bool HkCentredAccumulator::add(const Observation& obs) noexcept {
    std::array<double, MAX_HK> h{};
    const int kObs = std::min<int>(m_k, obs.hkCount);
    for (int k = 0; k < kObs; ++k) {
        h[static_cast<std::size_t>(k)] = obs.hk[static_cast<std::size_t>(k)];
        if (!std::isfinite(h[static_cast<std::size_t>(k)])) {
            return false;
        }
    }
    detail::ScaledSample smp;
    if (!detail::scaledSample(obs, m_spec.kind, m_base, smp)) {
        return false;
    }
    const Eigen::Vector3d& b = smp.b;
    Vec x(m_nx);
    detail::putCoreRegressors(m_spec.kind, b, x);
    int i = m_p;
    for (int k = 0; k < m_k; ++k) {
        x.segment<3>(i) = 2.0 * h[static_cast<std::size_t>(k)] * b;
        i += 3;
    }
    for (int k = 0; k < m_k; ++k) {
        x(i++) = -h[static_cast<std::size_t>(k)];
    }
    for (int k = 0; k < m_k; ++k) {
        for (int j = k; j < m_k; ++j) {
            x(i++) = -h[static_cast<std::size_t>(k)] * h[static_cast<std::size_t>(j)];
        }
    }
    // Weighted Welford update, as CentredAccumulator::add.
    detail::welfordAdd(m_s, x, smp.z, smp.w);
    return true;
}

bool HkCentredAccumulator::restore(const RlsStatistics& s) noexcept {
    if (!detail::statisticsFit(s, m_nx)) {
        return false;
    }
    m_s = s;
    return true;
}

void HkCentredAccumulator::extend(const TVec& t, Vec& beta, JMat* jac, double& q0,
                                  TVec* gradQ0) const noexcept {
    const ModelKind kind = m_spec.kind;
    Eigen::Matrix3d pinv = Eigen::Matrix3d::Identity();
    if (kind != ModelKind::BIAS) {
        pinv = (Eigen::Matrix3d::Identity() + eOf(kind, t)).inverse();
    }
    const int nv = m_k + 1;
    VMat v(3, nv);
    v.col(0) = t.head<3>();
    for (int k = 0; k < m_k; ++k) {
        v.col(k + 1) = t.segment<3>(m_p + 3 * k);
    }
    const VMat u = pinv * v;
    const PhiMat phi = v.transpose() * u;
    beta.resize(m_nx);
    beta.head(m_n) = t.head(m_n);
    // Nuisance coefficients tied to θ: g_k = 2Φ_0k, Q_kk = Φ_kk, Q_kj = 2Φ_kj (k < j).
    auto fillNuisance = [this](const PhiMat& ph, auto&& put) noexcept {
        int i = m_n;
        for (int k = 1; k <= m_k; ++k) {
            put(i++, 2.0 * ph(0, k));
        }
        for (int k = 1; k <= m_k; ++k) {
            for (int j = k; j <= m_k; ++j) {
                put(i++, k == j ? ph(k, k) : 2.0 * ph(k, j));
            }
        }
    };
    fillNuisance(phi, [&beta](int i, double val) noexcept { beta(i) = val; });
    q0 = phi(0, 0);
    if (jac == nullptr && gradQ0 == nullptr) {
        return;
    }
    if (jac != nullptr) {
        jac->setZero(m_nx, m_n);
        jac->topLeftCorner(m_n, m_n).setIdentity();
    }
    if (gradQ0 != nullptr) {
        gradQ0->setZero(m_n);
    }
    PhiMat dphi(nv, nv);
    for (int col = 0; col < m_n; ++col) {
        dphi.setZero();
        if (col < 3 || col >= m_p) {  // an entry of V: column a, row i
            const int a = col < 3 ? 0 : (col - m_p) / 3 + 1;
            const int i = col < 3 ? col : (col - m_p) % 3;
            for (int s = 0; s < nv; ++s) {
                dphi(a, s) += u(i, s);
                dphi(s, a) += u(i, s);
            }
        } else {  // an entry of E: ∂Φ = −Uᵀ ∂E U
            static constexpr int ROW[] = {0, 1, 2, 0, 0, 1};
            static constexpr int COL[] = {0, 1, 2, 1, 2, 2};
            const int e = col - 3;
            const int i = ROW[e];
            const int j = COL[e];
            for (int r = 0; r < nv; ++r) {
                for (int s = 0; s < nv; ++s) {
                    dphi(r, s) =
                        i == j ? -u(i, r) * u(i, s) : -(u(i, r) * u(j, s) + u(j, r) * u(i, s));
                }
            }
        }
        if (jac != nullptr) {
            fillNuisance(dphi, [jac, col](int i, double val) noexcept { (*jac)(i, col) = val; });
        }
        if (gradQ0 != nullptr) {
            (*gradQ0)(col) = dphi(0, 0);
        }
    }
}

double HkCentredAccumulator::chi2Of(const TVec& t) const noexcept {
    Vec beta;
    double q0 = 0.0;
    extend(t, beta, nullptr, q0, nullptr);
    const Vec sb = m_s.scatter.selfadjointView<Eigen::Lower>() * beta;
    const double centred = m_s.scatterZ - 2.0 * beta.dot(m_s.crossZ) + beta.dot(sb);
    const double e0 = m_s.meanZ - m_s.mean.dot(beta) + q0;
    return std::max(centred, 0.0) + m_s.sumW * e0 * e0;
}

bool HkCentredAccumulator::estimate(CalibrationParams& out, int gnIterations) const noexcept {
    if (m_s.count < static_cast<std::uint64_t>(paramCount(m_spec)) + 1) {
        return false;
    }
    const Mat s = m_s.scatter.selfadjointView<Eigen::Lower>();
    // Step one: the linear centred solve with free nuisance coefficients.
    const Vec beta1 = solveScaled(s, m_s.crossZ);
    TVec t = beta1.head(m_n);
    double cost = chi2Of(t);
    // Step two: Gauss–Newton on the full likelihood (the nuisance tied to θ), step halving.
    Vec beta;
    JMat jac;
    TVec gq;
    for (int it = 0; it < gnIterations; ++it) {
        double q0 = 0.0;
        extend(t, beta, &jac, q0, &gq);
        const double e0 = m_s.meanZ - m_s.mean.dot(beta) + q0;
        const TVec de0 = -(jac.transpose() * m_s.mean) + gq;
        const JMat sj = s * jac;
        ParamMat a = jac.transpose() * sj;
        a.selfadjointView<Eigen::Lower>().rankUpdate(de0, m_s.sumW);
        a = ParamMat(a.selfadjointView<Eigen::Lower>());
        const Vec r = s * beta - m_s.crossZ;
        const TVec grad = jac.transpose() * r + m_s.sumW * e0 * de0;
        const TVec step = solveScaled(a, TVec(-grad));
        if (!step.allFinite()) {
            break;
        }
        double lambda = 1.0;
        bool taken = false;
        for (int h = 0; h < 12; ++h) {
            const TVec cand = t + lambda * step;
            const double c = chi2Of(cand);
            if (std::isfinite(c) && c <= cost) {
                t = cand;
                cost = c;
                taken = true;
                break;
            }
            lambda *= 0.5;
        }
        if (!taken || (lambda * step).squaredNorm() < 1e-28) {
            break;
        }
    }
    CalibrationParams p = out;
    if (!toParams(t, p)) {
        return false;
    }
    out = p;
    return true;
}

bool HkCentredAccumulator::toParams(const TVec& t, CalibrationParams& out) const noexcept {
    if (!t.head(m_n).allFinite()) {
        return false;
    }
    Eigen::Matrix3d m;
    Eigen::Matrix3d toO;  // maps c (and d_k) to o (and c_k)
    if (m_spec.kind == ModelKind::BIAS) {
        const Eigen::FullPivLU<Eigen::Matrix3d> lu(m_base);
        if (!lu.isInvertible()) {
            return false;
        }
        m = m_base;
        toO = lu.inverse();
    } else {
        const Eigen::Matrix3d ie = Eigen::Matrix3d::Identity() + eOf(m_spec.kind, t);
        Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
        if (!detail::sqrtOfIe(m_spec.kind, ie, es, m)) {
            return false;
        }
        toO = es.eigenvectors() * es.eigenvalues().cwiseInverse().asDiagonal() *
              es.eigenvectors().transpose();
    }
    out.matrix = m;
    out.offset_nT = toO * Eigen::Vector3d(t.head<3>()) * SCALE_NT;
    out.hk_nT_per_unit.setZero();
    for (int k = 0; k < m_k; ++k) {
        out.hk_nT_per_unit.col(k) = toO * Eigen::Vector3d(t.segment<3>(m_p + 3 * k)) * SCALE_NT;
    }
    out.hkCount = static_cast<std::uint8_t>(m_k);
    return true;
}

HkCentredAccumulator::TVec HkCentredAccumulator::thetaOf(
    const CalibrationParams& p) const noexcept {
    TVec t = TVec::Zero(m_n);
    Eigen::Matrix3d m2;
    if (m_spec.kind == ModelKind::BIAS) {
        m2 = m_base;
    } else {
        const Eigen::Matrix3d m = detail::projectMatrix(m_spec.kind, p.matrix);
        m2 = m * m;
        const Eigen::Matrix3d e = m2 - Eigen::Matrix3d::Identity();
        t(3) = e(0, 0);
        t(4) = e(1, 1);
        t(5) = e(2, 2);
        if (m_spec.kind == ModelKind::SYM) {
            t(6) = e(0, 1);
            t(7) = e(0, 2);
            t(8) = e(1, 2);
        }
    }
    t.head<3>() = m2 * p.offset_nT / SCALE_NT;
    const int kp = std::min<int>(m_k, p.hkCount);
    for (int k = 0; k < kp; ++k) {
        t.segment<3>(m_p + 3 * k) = m2 * p.hk_nT_per_unit.col(k) / SCALE_NT;
    }
    return t;
}

Eigen::MatrixXd HkCentredAccumulator::standardFisher(const CalibrationParams& at) const {
    const int n = m_n;  // = paramCount(m_spec)
    CalibrationParams base = project(at, m_spec);
    const ParamVec theta = pack(base, m_spec);
    const TVec t0 = thetaOf(base);
    // ∂θ/∂θ_std by central differences (exact for the linear o and c_k entries).
    Eigen::MatrixXd g(n, n);
    for (int j = 0; j < n; ++j) {
        const double h = std::max(1e-6 * std::abs(theta(j)), j < m_p - 3 ? 1e-7 : 1e-3);
        ParamVec tp = theta;
        ParamVec tm = theta;
        tp(j) += h;
        tm(j) -= h;
        CalibrationParams qp = base;
        CalibrationParams qm = base;
        unpack(tp, m_spec, qp);
        unpack(tm, m_spec, qm);
        g.col(j) = (thetaOf(qp) - thetaOf(qm)) / (2.0 * h);
    }
    Vec beta;
    JMat jac;
    TVec gq;
    double q0 = 0.0;
    extend(t0, beta, &jac, q0, &gq);
    const Mat s = m_s.scatter.selfadjointView<Eigen::Lower>();
    const TVec de0 = -(jac.transpose() * m_s.mean) + gq;
    Eigen::MatrixXd a = Eigen::MatrixXd(jac.transpose() * (s * jac));
    a += m_s.sumW * Eigen::VectorXd(de0) * Eigen::VectorXd(de0).transpose();
    a = 0.5 * (a + a.transpose()).eval();
    return g.transpose() * a * g;
}

double HkCentredAccumulator::reducedChi2(const CalibrationParams& at) const noexcept {
    const auto p = static_cast<std::uint64_t>(paramCount(m_spec));
    if (m_s.count <= p) {
        return 1.0;
    }
    return chi2Of(thetaOf(at)) / static_cast<double>(m_s.count - p);
}

}  // namespace magcal::calib
