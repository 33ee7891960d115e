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
#include "calib/twostep_detail.hpp"

namespace magcal::calib {

namespace {
using detail::coreDim;
using detail::eOf;
using detail::SCALE_NT;

using Vec = CentredAccumulator::Vec;
using Mat = CentredAccumulator::Mat;

/// Pseudo-inverse solve of a symmetric system; null directions get no component.
Vec solveSym(const Mat& a, const Vec& b) noexcept {
    const Mat sym = 0.5 * (a + a.transpose());
    return detail::pseudoInverseSolve<Vec>(sym, b);
}
}  // namespace

CentredAccumulator::CentredAccumulator(ModelKind kind, const Eigen::Matrix3d& baseMatrix)
    : m_kind(kind), m_base(baseMatrix) {
    reset();
}

void CentredAccumulator::reset() noexcept {
    detail::resetStatistics(m_s, coreDim(m_kind));
}

bool CentredAccumulator::add(const Observation& obs) noexcept {
    detail::ScaledSample smp;
    if (!detail::scaledSample(obs, m_kind, m_base, smp)) {
        return false;
    }
    Vec l(coreDim(m_kind));
    detail::putCoreRegressors(m_kind, smp.b, l);
    detail::welfordAdd(m_s, l, smp.z, smp.w);
    return true;
}

CentredAccumulator::Mat CentredAccumulator::centredFisher() const noexcept {
    Mat f = m_s.scatter.selfadjointView<Eigen::Lower>();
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
    detail::putCoreRegressors(m_kind, o, g);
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
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
    if (!detail::sqrtOfIe(m_kind, ie, es, out.matrix)) {
        return false;
    }
    out.offset_nT = ie.ldlt().solve(c);
    return true;
}

CentredAccumulator::Vec CentredAccumulator::thetaPrime(const CalibrationParams& p) const noexcept {
    const int d = coreDim(m_kind);
    Vec t(d);
    if (m_kind == ModelKind::BIAS) {
        t.head<3>() = m_base * p.offset_nT / SCALE_NT;
        return t;
    }
    const Eigen::Matrix3d m = detail::projectMatrix(m_kind, p.matrix);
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
    const int d = coreDim(m_kind);
    if (m_s.count < static_cast<std::uint64_t>(d) + 1) {
        return false;
    }
    const Mat f = centredFisher();
    Vec t = solveSym(f, m_s.crossZ);
    // Centre correction: Gauss–Newton on Σw(z − Lθ + q)² = centred part + W(z̄ − L̄θ + q)².
    for (int it = 0; it < gnIterations; ++it) {
        const double e0 = m_s.meanZ - m_s.mean.dot(t) + qOf(t);
        const Vec de0 = -m_s.mean + qGradient(t);
        Mat a = f;
        a.selfadjointView<Eigen::Lower>().rankUpdate(de0, m_s.sumW);
        a = a.selfadjointView<Eigen::Lower>();
        const Vec grad = f * t - m_s.crossZ + m_s.sumW * e0 * de0;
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
    const int d = coreDim(m_kind);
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
    const Vec de0 = -m_s.mean + qGradient(t0);
    f.selfadjointView<Eigen::Lower>().rankUpdate(de0, m_s.sumW);
    const Eigen::MatrixXd fs = Mat(f.selfadjointView<Eigen::Lower>());
    Eigen::MatrixXd out = Eigen::MatrixXd::Zero(paramCount(spec), paramCount(spec));
    out.topLeftCorner(p, p) = g.transpose() * fs * g;
    return out;
}

double CentredAccumulator::reducedChi2(const CalibrationParams& at) const noexcept {
    const int d = coreDim(m_kind);
    if (m_s.count <= static_cast<std::uint64_t>(d)) {
        return 1.0;
    }
    const Vec t = thetaPrime(at);
    const Mat f = centredFisher();
    const double centred = m_s.scatterZ - 2.0 * t.dot(m_s.crossZ) + t.dot(f * t);
    const double e0 = m_s.meanZ - m_s.mean.dot(t) + qOf(t);
    const double chi2 = std::max(centred, 0.0) + m_s.sumW * e0 * e0;
    return chi2 / static_cast<double>(m_s.count - static_cast<std::uint64_t>(d));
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
    rep.steps = static_cast<std::uint64_t>(gn.iterations);
    rep.converged = gn.converged;
    rep.reason = gn.reason + note;
    return rep;
}

}  // namespace magcal::calib
