#pragma once
/// @file twostep_detail.hpp
/// @brief Internal to lib/calib (included only by its .cpp files): what the centred
/// squared-magnitude accumulators share, CentredAccumulator (twostep.cpp, stream_state.cpp) and
/// HkCentredAccumulator (rls_hk.cpp): the scaled sample, the core regressors L, the weighted
/// Welford update, the statistics check of a restore, E(θ′), M = sqrtm(I + E) and the
/// pseudo-inverse solve. Header-only templates so that each caller keeps its own fixed-size
/// types (no allocation) and the operations stay those of the original code, in its order.

#include <algorithm>
#include <cmath>
#include <cstdint>

#include <Eigen/Eigenvalues>

#include "calib/types.hpp"

namespace magcal::calib::detail {

/// Field scale of the statistics: nT -> units of 10 µT, so L entries are O(1..30).
inline constexpr double SCALE_NT = 1.0e4;

/// p′: the length of θ′ (bias: c; diag: c, E11..E33; sym: c, E11..E33, E12, E13, E23).
inline int coreDim(ModelKind kind) noexcept {
    return kind == ModelKind::BIAS ? 3 : (kind == ModelKind::DIAG ? 6 : 9);
}

/// One sample of z = |b|² − |h|² − μ in scaled units, with its weight.
struct ScaledSample {
    Eigen::Vector3d b;  ///< the field (bias model: M_base · B_M), scaled
    double z{0.0};
    double w{0.0};  ///< 1 / var(z)
};

/// The scaled sample of obs (hk channels are not looked at). False when the field, the
/// reference or a sigma is non-finite, the reference magnitude is not positive or var(z) is not
/// positive and finite.
inline bool scaledSample(const Observation& obs, ModelKind kind, const Eigen::Matrix3d& base,
                         ScaledSample& out) noexcept {
    const Eigen::Vector3d braw(obs.field_S_nT[0], obs.field_S_nT[1], obs.field_S_nT[2]);
    if (!braw.allFinite() || !std::isfinite(obs.refMagnitude_nT) ||
        !std::isfinite(obs.refSigma_nT) || !std::isfinite(obs.sensorSigma_nT) ||
        !(obs.refMagnitude_nT > 0.0)) {
        return false;
    }
    const Eigen::Vector3d b =
        (kind == ModelKind::BIAS ? base : Eigen::Matrix3d::Identity()) * braw / SCALE_NT;
    const double h = obs.refMagnitude_nT / SCALE_NT;
    const double ss2 = obs.sensorSigma_nT * obs.sensorSigma_nT / (SCALE_NT * SCALE_NT);
    const double sr2 = obs.refSigma_nT * obs.refSigma_nT / (SCALE_NT * SCALE_NT);
    const double trBase = kind == ModelKind::BIAS ? base.squaredNorm() : 3.0;
    const double mu = ss2 * trBase - sr2;
    const double var = 4.0 * h * h * (ss2 + sr2) + 6.0 * ss2 * ss2;
    if (!(var > 0.0) || !std::isfinite(var)) {
        return false;
    }
    out.b = b;
    out.z = b.squaredNorm() - h * h - mu;
    out.w = 1.0 / var;
    return true;
}

/// The first coreDim(kind) entries of x: L(b) = [2b; −b_i²; −2 b_i b_j] (also ∂q/∂θ′ at o).
template <class V>
void putCoreRegressors(ModelKind kind, const Eigen::Vector3d& b, V& x) noexcept {
    x.template head<3>() = 2.0 * b;
    if (kind != ModelKind::BIAS) {
        x(3) = -b(0) * b(0);
        x(4) = -b(1) * b(1);
        x(5) = -b(2) * b(2);
    }
    if (kind == ModelKind::SYM) {
        x(6) = -2.0 * b(0) * b(1);
        x(7) = -2.0 * b(0) * b(2);
        x(8) = -2.0 * b(1) * b(2);
    }
}

/// Empty statistics s of dimension d.
template <class S>
void resetStatistics(S& s, Eigen::Index d) noexcept {
    s.count = 0;
    s.sumW = 0.0;
    s.mean.setZero(d);
    s.meanZ = 0.0;
    s.scatter.setZero(d, d);
    s.crossZ.setZero(d);
    s.scatterZ = 0.0;
}

/// Weighted Welford update of statistics s (count, sumW, mean, meanZ, scatter (lower),
/// crossZ, scatterZ) by regressors x, value z and weight w: stable against the large means of
/// the quadratic entries.
template <class S, class V>
void welfordAdd(S& s, const V& x, double z, double w) noexcept {
    const double wNew = s.sumW + w;
    const V dx = x - s.mean;
    const double dz = z - s.meanZ;
    const double f = w * s.sumW / wNew;
    s.scatter.template selfadjointView<Eigen::Lower>().rankUpdate(dx, f);
    s.crossZ += f * dz * dx;
    s.scatterZ += f * dz * dz;
    s.mean += (w / wNew) * dx;
    s.meanZ += (w / wNew) * dz;
    s.sumW = wNew;
    ++s.count;
}

/// Whether statistics s have dimension d and finite values (the check of a restore).
template <class S>
bool statisticsFit(const S& s, Eigen::Index d) noexcept {
    if (s.mean.size() != d || s.crossZ.size() != d || s.scatter.rows() != d ||
        s.scatter.cols() != d) {
        return false;
    }
    return std::isfinite(s.sumW) && std::isfinite(s.meanZ) && std::isfinite(s.scatterZ) &&
           s.mean.allFinite() && s.crossZ.allFinite() && s.scatter.allFinite();
}

/// E (3×3 symmetric) from θ′ (entries 3..8).
template <class V>
Eigen::Matrix3d eOf(ModelKind kind, const V& t) noexcept {
    Eigen::Matrix3d e = Eigen::Matrix3d::Zero();
    if (kind != ModelKind::BIAS) {
        e(0, 0) = t(3);
        e(1, 1) = t(4);
        e(2, 2) = t(5);
    }
    if (kind == ModelKind::SYM) {
        e(0, 1) = e(1, 0) = t(6);
        e(0, 2) = e(2, 0) = t(7);
        e(1, 2) = e(2, 1) = t(8);
    }
    return e;
}

/// The matrix of the model: its diagonal (diag), else symmetrised.
inline Eigen::Matrix3d projectMatrix(ModelKind kind, const Eigen::Matrix3d& m) noexcept {
    if (kind == ModelKind::DIAG) {
        return Eigen::Matrix3d(m.diagonal().asDiagonal());
    }
    return 0.5 * (m + m.transpose()).eval();
}

/// M = sqrtm(I + E) (projectMatrix'd), leaving the eigen-decomposition of ie = I + E in es.
/// False when I + E is not positive definite (eigenvalue ≤ 1e-9); m is then unchanged.
inline bool sqrtOfIe(ModelKind kind, const Eigen::Matrix3d& ie,
                     Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>& es,
                     Eigen::Matrix3d& m) noexcept {
    es.compute(ie);
    if (es.info() != Eigen::Success || !(es.eigenvalues().minCoeff() > 1e-9)) {
        return false;
    }
    // Assigned (not constructed) as in the original code: Eigen evaluates the two differently,
    // and the last bits of the off-diagonal entries differ.
    Eigen::Matrix3d r;
    r = es.eigenvectors() * es.eigenvalues().cwiseSqrt().asDiagonal() *
        es.eigenvectors().transpose();
    m = projectMatrix(kind, r);
    return true;
}

/// Pseudo-inverse solve of the symmetric positive semi-definite system sym · x = b (sym
/// already symmetrised): a relative eigenvalue below 1e-12 (or ≤ 0) is a null direction and
/// gets no component. Zero when the eigen-decomposition fails.
template <class V, class M, class B>
V pseudoInverseSolve(const M& sym, const B& b) noexcept {
    Eigen::SelfAdjointEigenSolver<M> es(sym);
    if (es.info() != Eigen::Success) {
        return V::Zero(b.size());
    }
    const auto& lam = es.eigenvalues();
    const double lmax = std::max(lam.maxCoeff(), 0.0);
    V proj = es.eigenvectors().transpose() * b;
    for (Eigen::Index i = 0; i < proj.size(); ++i) {
        proj(i) = lam(i) > 1e-12 * lmax && lam(i) > 0.0 ? proj(i) / lam(i) : 0.0;
    }
    V x = es.eigenvectors() * proj;
    return x;
}

}  // namespace magcal::calib::detail
