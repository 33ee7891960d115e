// SPDX-License-Identifier: MIT
#include "calib/twostep.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include <Eigen/Eigenvalues>
#include <Eigen/LU>

#include "calib/fisher.hpp"
#include "calib/nlls.hpp"
#include "calib/params.hpp"

namespace magcal::calib {

namespace {
/// Field scale of the accumulator: nT -> units of 10 µT, so L entries are O(1..30).
constexpr double SCALE_NT = 1.0e4;

int dimOf(ModelKind kind) noexcept {
    return kind == ModelKind::BIAS ? 3 : (kind == ModelKind::DIAG ? 6 : 9);
}

using Vec = CentredAccumulator::Vec;
using Mat = CentredAccumulator::Mat;

/// Pseudo-inverse solve of a symmetric system; null directions get no component.
Vec solveSym(const Mat& a, const Vec& b) noexcept {
    const Mat sym = 0.5 * (a + a.transpose());
    Eigen::SelfAdjointEigenSolver<Mat> es(sym);
    if (es.info() != Eigen::Success) {
        return Vec::Zero(b.size());
    }
    const auto& lam = es.eigenvalues();
    const double lmax = std::max(lam.maxCoeff(), 0.0);
    Vec proj = es.eigenvectors().transpose() * b;
    for (Eigen::Index i = 0; i < proj.size(); ++i) {
        proj(i) = lam(i) > 1e-12 * lmax && lam(i) > 0.0 ? proj(i) / lam(i) : 0.0;
    }
    return es.eigenvectors() * proj;
}

/// E (3×3 symmetric) from θ′.
Eigen::Matrix3d eOf(ModelKind kind, const Vec& t) noexcept {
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
}  // namespace

CentredAccumulator::CentredAccumulator(ModelKind kind, const Eigen::Matrix3d& baseMatrix)
    : m_kind(kind), m_base(baseMatrix) {
    reset();
}

void CentredAccumulator::reset() noexcept {
    const int d = dimOf(m_kind);
    m_count = 0;
    m_sumW = 0.0;
    m_mean.setZero(d);
    m_meanZ = 0.0;
    m_scatter.setZero(d, d);
    m_crossZ.setZero(d);
    m_scatterZ = 0.0;
}

bool CentredAccumulator::add(const Observation& obs) noexcept {
    Eigen::Vector3d braw(obs.field_S_nT[0], obs.field_S_nT[1], obs.field_S_nT[2]);
    if (!braw.allFinite() || !std::isfinite(obs.refMagnitude_nT) ||
        !std::isfinite(obs.refSigma_nT) || !std::isfinite(obs.sensorSigma_nT) ||
        !(obs.refMagnitude_nT > 0.0)) {
        return false;
    }
    const Eigen::Vector3d b =
        (m_kind == ModelKind::BIAS ? m_base : Eigen::Matrix3d::Identity()) * braw / SCALE_NT;
    const double h = obs.refMagnitude_nT / SCALE_NT;
    const double ss2 = obs.sensorSigma_nT * obs.sensorSigma_nT / (SCALE_NT * SCALE_NT);
    const double sr2 = obs.refSigma_nT * obs.refSigma_nT / (SCALE_NT * SCALE_NT);
    const double trBase = m_kind == ModelKind::BIAS ? m_base.squaredNorm() : 3.0;
    const double mu = ss2 * trBase - sr2;
    const double var = 4.0 * h * h * (ss2 + sr2) + 6.0 * ss2 * ss2;
    if (!(var > 0.0) || !std::isfinite(var)) {
        return false;
    }
    const double w = 1.0 / var;
    const int d = dimOf(m_kind);
    Vec l(d);
    l.head<3>() = 2.0 * b;
    if (m_kind != ModelKind::BIAS) {
        l(3) = -b(0) * b(0);
        l(4) = -b(1) * b(1);
        l(5) = -b(2) * b(2);
    }
    if (m_kind == ModelKind::SYM) {
        l(6) = -2.0 * b(0) * b(1);
        l(7) = -2.0 * b(0) * b(2);
        l(8) = -2.0 * b(1) * b(2);
    }
    const double z = b.squaredNorm() - h * h - mu;
    // Weighted Welford update: stable against the large means of the quadratic entries.
    const double wNew = m_sumW + w;
    const Vec dl = l - m_mean;
    const double dz = z - m_meanZ;
    const double f = w * m_sumW / wNew;
    m_scatter.selfadjointView<Eigen::Lower>().rankUpdate(dl, f);
    m_crossZ += f * dz * dl;
    m_scatterZ += f * dz * dz;
    m_mean += (w / wNew) * dl;
    m_meanZ += (w / wNew) * dz;
    m_sumW = wNew;
    ++m_count;
    return true;
}

CentredAccumulator::Mat CentredAccumulator::centredFisher() const noexcept {
    Mat f = m_scatter.selfadjointView<Eigen::Lower>();
    return f;
}

double CentredAccumulator::qOf(const Vec& t) const noexcept {
    const Eigen::Matrix3d ie = Eigen::Matrix3d::Identity() + eOf(m_kind, t);
    const Eigen::Vector3d c = t.head<3>();
    return c.dot(ie.ldlt().solve(c));
}

CentredAccumulator::Vec CentredAccumulator::qGradient(const Vec& t) const noexcept {
    const Eigen::Matrix3d ie = Eigen::Matrix3d::Identity() + eOf(m_kind, t);
    const Eigen::Vector3d o = ie.ldlt().solve(Eigen::Vector3d(t.head<3>()));
    Vec g(t.size());
    g.head<3>() = 2.0 * o;
    if (m_kind != ModelKind::BIAS) {
        g(3) = -o(0) * o(0);
        g(4) = -o(1) * o(1);
        g(5) = -o(2) * o(2);
    }
    if (m_kind == ModelKind::SYM) {
        g(6) = -2.0 * o(0) * o(1);
        g(7) = -2.0 * o(0) * o(2);
        g(8) = -2.0 * o(1) * o(2);
    }
    return g;
}

bool CentredAccumulator::toParams(const Vec& t, CalibrationParams& out) const noexcept {
    if (!t.allFinite()) {
        return false;
    }
    const Eigen::Vector3d c = t.head<3>() * SCALE_NT;
    if (m_kind == ModelKind::BIAS) {
        const Eigen::FullPivLU<Eigen::Matrix3d> lu(m_base);
        if (!lu.isInvertible()) {
            return false;
        }
        out.matrix = m_base;
        out.offset_nT = lu.solve(c);
        return true;
    }
    const Eigen::Matrix3d ie = Eigen::Matrix3d::Identity() + eOf(m_kind, t);
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(ie);
    if (es.info() != Eigen::Success || !(es.eigenvalues().minCoeff() > 1e-9)) {
        return false;
    }
    out.matrix = es.eigenvectors() * es.eigenvalues().cwiseSqrt().asDiagonal() *
                 es.eigenvectors().transpose();
    if (m_kind == ModelKind::DIAG) {
        out.matrix = Eigen::Matrix3d(out.matrix.diagonal().asDiagonal());
    } else {
        out.matrix = 0.5 * (out.matrix + out.matrix.transpose()).eval();
    }
    out.offset_nT = ie.ldlt().solve(c);
    return true;
}

CentredAccumulator::Vec CentredAccumulator::thetaPrime(const CalibrationParams& p) const noexcept {
    const int d = dimOf(m_kind);
    Vec t(d);
    if (m_kind == ModelKind::BIAS) {
        t.head<3>() = m_base * p.offset_nT / SCALE_NT;
        return t;
    }
    Eigen::Matrix3d m = p.matrix;
    if (m_kind == ModelKind::DIAG) {
        m = Eigen::Matrix3d(m.diagonal().asDiagonal());
    } else {
        m = 0.5 * (m + m.transpose()).eval();
    }
    const Eigen::Matrix3d m2 = m * m;
    t.head<3>() = m2 * p.offset_nT / SCALE_NT;
    const Eigen::Matrix3d e = m2 - Eigen::Matrix3d::Identity();
    t(3) = e(0, 0);
    t(4) = e(1, 1);
    t(5) = e(2, 2);
    if (m_kind == ModelKind::SYM) {
        t(6) = e(0, 1);
        t(7) = e(0, 2);
        t(8) = e(1, 2);
    }
    return t;
}

bool CentredAccumulator::estimate(CalibrationParams& out, int gnIterations) const noexcept {
    const int d = dimOf(m_kind);
    if (m_count < static_cast<std::uint64_t>(d) + 1) {
        return false;
    }
    const Mat f = centredFisher();
    Vec t = solveSym(f, m_crossZ);
    // Centre correction: Gauss–Newton on Σw(z − Lθ + q)² = centred part + W(z̄ − L̄θ + q)².
    for (int it = 0; it < gnIterations; ++it) {
        const double e0 = m_meanZ - m_mean.dot(t) + qOf(t);
        const Vec de0 = -m_mean + qGradient(t);
        Mat a = f;
        a.selfadjointView<Eigen::Lower>().rankUpdate(de0, m_sumW);
        a = a.selfadjointView<Eigen::Lower>();
        const Vec grad = f * t - m_crossZ + m_sumW * e0 * de0;
        const Vec step = solveSym(a, -grad);
        if (!step.allFinite()) {
            break;
        }
        t += step;
        if (step.squaredNorm() < 1e-28) {
            break;
        }
    }
    CalibrationParams p = out;
    if (!toParams(t, p)) {
        return false;
    }
    p.hkCount = 0;
    p.hk_nT_per_unit.setZero();
    out = p;
    return true;
}

Eigen::MatrixXd CentredAccumulator::standardFisher(const CalibrationParams& at,
                                                   ModelSpec spec) const {
    const ModelSpec core{m_kind, 0};
    const int p = paramCount(core);
    const int d = dimOf(m_kind);
    CalibrationParams base = project(at, core);
    const ParamVec theta = pack(base, core);
    const Vec t0 = thetaPrime(base);
    Eigen::MatrixXd g(d, p);
    for (int j = 0; j < p; ++j) {
        const double h = std::max(1e-6 * std::abs(theta(j)), j < p - 3 ? 1e-8 : 1e-4);
        ParamVec tp = theta;
        tp(j) += h;
        CalibrationParams q = base;
        unpack(tp, core, q);
        g.col(j) = (thetaPrime(q) - t0) / h;
    }
    Mat f = centredFisher();
    const Vec de0 = -m_mean + qGradient(t0);
    f.selfadjointView<Eigen::Lower>().rankUpdate(de0, m_sumW);
    const Eigen::MatrixXd fs = Mat(f.selfadjointView<Eigen::Lower>());
    Eigen::MatrixXd out = Eigen::MatrixXd::Zero(paramCount(spec), paramCount(spec));
    out.topLeftCorner(p, p) = g.transpose() * fs * g;
    return out;
}

double CentredAccumulator::reducedChi2(const CalibrationParams& at) const noexcept {
    const int d = dimOf(m_kind);
    if (m_count <= static_cast<std::uint64_t>(d)) {
        return 1.0;
    }
    const Vec t = thetaPrime(at);
    const Mat f = centredFisher();
    const double centred = m_scatterZ - 2.0 * t.dot(m_crossZ) + t.dot(f * t);
    const double e0 = m_meanZ - m_mean.dot(t) + qOf(t);
    const double chi2 = std::max(centred, 0.0) + m_sumW * e0 * e0;
    return chi2 / static_cast<double>(m_count - static_cast<std::uint64_t>(d));
}

Result<CalibrationParams> centredLinearEstimate(std::span<const Observation> data, ModelKind kind) {
    CentredAccumulator acc(kind);
    for (const Observation& o : data) {
        acc.add(o);
    }
    CalibrationParams p;
    if (!acc.estimate(p, 5)) {
        return fail(ErrorCode::DEGENERATE,
                    std::string("centred linear estimate failed for model ") + toString(kind) +
                        " (too few samples, or I + E not positive definite)");
    }
    return p;
}

Result<FitReport> fitTwoStep(const DataSplit& split, ModelSpec spec, const TwoStepConfig& config) {
    if (spec.hkCount != 0) {
        return fail(ErrorCode::UNSUPPORTED,
                    "twostep does not estimate housekeeping terms (+hk); use nlls or sgd");
    }
    if (auto v = validateObservations(split.train, spec, "train"); !v) {
        return tl::unexpected(v.error());
    }
    FitReport rep;
    rep.method = "twostep";
    CalibrationParams start;
    std::string note;
    CentredAccumulator acc(spec.kind);
    for (const Observation& o : split.train) {
        acc.add(o);
    }
    if (!acc.estimate(start, 0)) {
        note = "; step one failed (I + E not positive definite), step two started at identity";
        start = CalibrationParams{};
    }
    NllsConfig gnCfg;
    gnCfg.maxIterations = config.maxIterations;
    gnCfg.stepTol = config.stepTol;
    GnOutcome gn = gaussNewton(split.train, spec, start, ResidualForm::SQUARED, false, gnCfg);
    finishReport(split, spec, gn.params, rep);
    rep.iterations = gn.iterations;
    rep.converged = gn.converged;
    rep.reason = gn.reason + note;
    return rep;
}

}  // namespace magcal::calib
