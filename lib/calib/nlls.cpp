// SPDX-License-Identifier: MIT
#include "calib/nlls.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Eigenvalues>

#include "calib/fisher.hpp"
#include "calib/params.hpp"
#include "calib/twostep.hpp"

namespace magcal::calib {

namespace {

/// finishReport's training sums at the pass's point (χ², Σ|B_ref|, residualStats' sums), filled
/// by the fixed-size path's magnitude passes so the report can reuse the LM's last pass.
struct ReportSums {
    bool valid{false};
    double chi2{0.0}, sumRef{0.0}, sum{0.0}, sumAbs{0.0}, sumSq{0.0}, maxAbs{0.0};
};

struct Normal {
    ParamMat a;
    ParamVec g;
    double cost{0.0};
    bool finite{true};
    ReportSums report;
};

/// Observations per block when a fit reads an ObservationSource: 256 KB of Observations,
/// resident in L2 while a pass works on them.
constexpr std::size_t SOURCE_BLOCK = 2048;

/// The data of a fit: one span, or an ObservationSource read in blocks through a buffer that
/// is allocated once per fit. Every pass visits the observations in the same order either way,
/// so sums over a source have the bits of the same sums over the materialised span.
class Data {
public:
    explicit Data(std::span<const Observation> s) noexcept : m_span(s) {}
    explicit Data(const ObservationSource& src) : m_src(&src) {}

    [[nodiscard]] std::size_t size() const noexcept {
        return m_src != nullptr ? m_src->size() : m_span.size();
    }

    template <class F>
    void forEachBlock(F&& f) const {
        if (m_src == nullptr) {
            f(m_span);
            return;
        }
        const std::size_t n = m_src->size();
        if (m_buf.size() < std::min(n, SOURCE_BLOCK)) {
            m_buf.resize(std::min(n, SOURCE_BLOCK));
        }
        for (std::size_t first = 0; first < n; first += SOURCE_BLOCK) {
            const std::size_t k = std::min(SOURCE_BLOCK, n - first);
            m_src->fill(first, std::span<Observation>(m_buf.data(), k));
            f(std::span<const Observation>(m_buf.data(), k));
        }
    }

private:
    std::span<const Observation> m_span;
    const ObservationSource* m_src{nullptr};
    mutable std::vector<Observation> m_buf;
};

/// Running sums of one pass. The report sums (chi2 .. maxAbs) are filled only by report passes.
template <int P>
struct FixedSums {
    Eigen::Matrix<double, P, P> a{Eigen::Matrix<double, P, P>::Zero()};
    Eigen::Matrix<double, P, 1> g{Eigen::Matrix<double, P, 1>::Zero()};
    double cost{0.0};
    double chi2{0.0}, sumRef{0.0}, sum{0.0}, sumAbs{0.0}, sumSq{0.0}, maxAbs{0.0};
};

/// The per-sample work of `accumulate` for models without housekeeping terms, with the
/// Jacobian and the normal matrix in fixed-size storage (P = 3, 6, 9): the same arithmetic as
/// `linearise` (fisher.cpp) and the same rank-one terms as Eigen's rank update (tested against
/// the generic path), without the dynamic-size vector of up to 33 entries per sample. REPORT also
/// sums what finishReport needs (χ² = Σ r²/σ², Σ|B_ref| and residualStats' sums), in
/// fisher.cpp's expressions.
template <int P, ModelKind KIND, bool REPORT>
void addBlockFixed(std::span<const Observation> data, const CalibrationParams& params,
                   ResidualForm form, double huberK, bool wantNormal, FixedSums<P>& acc) {
    Eigen::Matrix<double, P, P>& a = acc.a;
    Eigen::Matrix<double, P, 1>& g = acc.g;
    Eigen::Matrix<double, P, 1> jac;
    constexpr int CHUNK = 32;
    Eigen::Matrix<double, P, CHUNK> jb, fb;  // J and alpha J of the pending samples
    int nb = 0;
    double cost = acc.cost;
    const Eigen::Matrix3d& m = params.matrix;
    const double trMtM = m.squaredNorm();
    for (const Observation& o : data) {
        // linearise(), no hk: u = B - o, y = M u, r = |y| - |B_ref|
        Eigen::Vector3d u(o.field_S_nT[0], o.field_S_nT[1], o.field_S_nT[2]);
        u -= params.offset_nT;
        const Eigen::Vector3d y = m * u;
        const double s = y.norm();
        double r = s - o.refMagnitude_nT;
        const double sr2 = o.refSigma_nT * o.refSigma_nT;
        const double ss2 = o.sensorSigma_nT * o.sensorSigma_nT;
        double var = 0.0;
        if (!(s > 0.0) || !std::isfinite(s)) {
            var = sr2 + ss2;
            jac.setZero();
        } else {
            const Eigen::Vector3d yh = y / s;
            const Eigen::Vector3d mty = m.transpose() * yh;
            var = sr2 + ss2 * mty.squaredNorm();
            int i = 0;
            if constexpr (KIND != ModelKind::BIAS) {
                for (int c = 0; c < 3; ++c) {
                    jac(i++) = yh(c) * u(c);
                }
            }
            if constexpr (KIND == ModelKind::SYM) {
                jac(i++) = yh(0) * u(1) + yh(1) * u(0);
                jac(i++) = yh(0) * u(2) + yh(2) * u(0);
                jac(i++) = yh(1) * u(2) + yh(2) * u(1);
            }
            jac.template segment<3>(i) = -mty;
        }
        if constexpr (REPORT) {
            // finishReport: χ² over var > 0 and Σ|B_ref| over all; residualStats over all.
            if (var > 0.0) {
                acc.chi2 += r * r / var;
            }
            acc.sumRef += o.refMagnitude_nT;
            acc.sum += r;
            acc.sumAbs += std::abs(r);
            acc.sumSq += r * r;
            acc.maxAbs = std::max(acc.maxAbs, std::abs(r));
        }
        if (form == ResidualForm::SQUARED) {
            const double mu = ss2 * trMtM - sr2;
            r = s * s - o.refMagnitude_nT * o.refMagnitude_nT - mu;
            var = 4.0 * o.refMagnitude_nT * o.refMagnitude_nT * var;
            jac *= 2.0 * s;
        }
        if (!(var > 0.0)) {
            continue;
        }
        const double e = r / std::sqrt(var);
        double w = 1.0;
        if (huberK > 0.0 && std::abs(e) > huberK) {
            w = huberK / std::abs(e);
            cost += huberK * std::abs(e) - 0.5 * huberK * huberK;
        } else {
            cost += 0.5 * e * e;
        }
        if (wantNormal) {
            // The rank-one terms (alpha J)(J)ᵀ, alpha = w/σ², are summed CHUNK samples at a
            // time as one small matrix product (vectorised) instead of 45 scalar
            // read-modify-writes of A per sample; each term is the same product, only the
            // grouping of the sum differs (rounding, tests/unit/replay/nlls_fast_path_test.cpp).
            const double alpha = w / var;
            jb.col(nb) = jac;
            fb.col(nb) = alpha * jac;
            if (++nb == CHUNK) {
                a.noalias() += fb * jb.transpose();
                nb = 0;
            }
            g += jac * (w * r / var);
        }
    }
    if (nb > 0) {
        a.noalias() += fb.leftCols(nb) * jb.leftCols(nb).transpose();
    }
    acc.cost = cost;
}

template <int P, ModelKind KIND, bool REPORT>
void accumulateFixed(const Data& data, const CalibrationParams& params, ResidualForm form,
                     double huberK, bool wantNormal, Normal& out, FixedSums<P>* report = nullptr) {
    FixedSums<P> acc;
    data.forEachBlock([&](std::span<const Observation> block) {
        addBlockFixed<P, KIND, REPORT>(block, params, form, huberK, wantNormal, acc);
    });
    out.cost = acc.cost;
    out.finite = std::isfinite(acc.cost);
    if (wantNormal) {
        out.a = acc.a.template selfadjointView<Eigen::Lower>();
        out.g = acc.g;
    }
    out.report = ReportSums{};
    if constexpr (REPORT) {
        out.report =
            ReportSums{true, acc.chi2, acc.sumRef, acc.sum, acc.sumAbs, acc.sumSq, acc.maxAbs};
    }
    if (report != nullptr) {
        *report = acc;
    }
}

/// Accumulate the (robustly) weighted normal equations at params; returns the cost. Any model
/// (housekeeping terms too), through linearise().
void accumulateGeneric(const Data& data, ModelSpec spec, const CalibrationParams& params,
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
    data.forEachBlock([&](std::span<const Observation> block) {
        for (const Observation& o : block) {
            linearise(spec, params, o, lin);
            double r = lin.residual_nT;
            double var = lin.variance_nT2;
            if (form == ResidualForm::SQUARED) {
                const double mu =
                    o.sensorSigma_nT * o.sensorSigma_nT * trMtM - o.refSigma_nT * o.refSigma_nT;
                r = lin.magnitude_nT * lin.magnitude_nT - o.refMagnitude_nT * o.refMagnitude_nT -
                    mu;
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
    });
    if (!std::isfinite(out.cost)) {
        out.finite = false;
    }
    if (wantNormal) {
        out.a = out.a.selfadjointView<Eigen::Lower>();
    }
}

/// Accumulate the (robustly) weighted normal equations at params; returns the cost.
void accumulate(const Data& data, ModelSpec spec, const CalibrationParams& params,
                ResidualForm form, double huberK, bool wantNormal, Normal& out) {
    if (spec.hkCount == 0) {
        // Magnitude passes also sum finishReport's training figures (a few flops per sample):
        // the fit's report then takes them from the LM's last pass instead of one more pass.
        const bool report = form == ResidualForm::MAGNITUDE;
        switch (spec.kind) {
            case ModelKind::BIAS:
                return report ? accumulateFixed<3, ModelKind::BIAS, true>(data, params, form,
                                                                          huberK, wantNormal, out)
                              : accumulateFixed<3, ModelKind::BIAS, false>(data, params, form,
                                                                           huberK, wantNormal, out);
            case ModelKind::DIAG:
                return report ? accumulateFixed<6, ModelKind::DIAG, true>(data, params, form,
                                                                          huberK, wantNormal, out)
                              : accumulateFixed<6, ModelKind::DIAG, false>(data, params, form,
                                                                           huberK, wantNormal, out);
            case ModelKind::SYM:
                return report ? accumulateFixed<9, ModelKind::SYM, true>(data, params, form, huberK,
                                                                         wantNormal, out)
                              : accumulateFixed<9, ModelKind::SYM, false>(data, params, form,
                                                                          huberK, wantNormal, out);
        }
    }
    out.report = ReportSums{};
    accumulateGeneric(data, spec, params, form, huberK, wantNormal, out);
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

namespace {
GnOutcome gaussNewtonLoop(const Data& data, ModelSpec spec, const CalibrationParams& start,
                          ResidualForm form, bool levenberg, const NllsConfig& config,
                          Normal& cur) {
    GnOutcome out;
    out.params = project(start, spec);
    ParamVec theta = pack(out.params, spec);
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
            // The trial pass also accumulates the normal equations: an accepted step (the
            // usual case) then needs no second pass over the data at the new point. The cost
            // is computed the same way either way, so the iterates are unchanged.
            accumulate(data, spec, candidate, form, config.huberK, true, trial);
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
        std::swap(cur, trial);  // the normal equations at the accepted point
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
/// `last`, when given, receives the normal equations (and report sums) at the returned params:
/// every exit leaves `cur` at out.params (an accepted step swaps the trial pass in).
GnOutcome gaussNewtonImpl(const Data& data, ModelSpec spec, const CalibrationParams& start,
                          ResidualForm form, bool levenberg, const NllsConfig& config,
                          Normal* last = nullptr) {
    GnOutcome out;
    Normal cur;
    out = gaussNewtonLoop(data, spec, start, form, levenberg, config, cur);
    if (last != nullptr) {
        *last = std::move(cur);
    }
    return out;
}
}  // namespace

GnOutcome gaussNewton(std::span<const Observation> data, ModelSpec spec,
                      const CalibrationParams& start, ResidualForm form, bool levenberg,
                      const NllsConfig& config) {
    return gaussNewtonImpl(Data(data), spec, start, form, levenberg, config);
}

NormalEquations normalEquations(std::span<const Observation> data, ModelSpec spec,
                                const CalibrationParams& params, ResidualForm form, double huberK,
                                bool generic) {
    Normal n;
    if (generic) {
        accumulateGeneric(Data(data), spec, params, form, huberK, true, n);
    } else {
        accumulate(Data(data), spec, params, form, huberK, true, n);
    }
    return NormalEquations{n.a, n.g, n.cost, n.finite};
}

namespace {
ResidualStats statsOf(const ObservationSource* src, const CalibrationParams& params);
template <int P>
ResidualStats statsFromSums(const FixedSums<P>& sums, std::size_t n) {
    ResidualStats st;
    st.n = n;
    if (n > 0) {
        const double nn = static_cast<double>(n);
        st.mean_nT = sums.sum / nn;
        st.mean_abs_nT = sums.sumAbs / nn;
        st.rms_nT = std::sqrt(sums.sumSq / nn);
        st.max_nT = sums.maxAbs;
    }
    return st;
}
template <int P, ModelKind KIND>
void normalWithStats(const Data& data, const CalibrationParams& params, ResidualForm form,
                     double huberK, Normal& n, ResidualStats& st) {
    FixedSums<P> sums;
    accumulateFixed<P, KIND, true>(data, params, form, huberK, true, n, &sums);
    st = statsFromSums(sums, data.size());
}
}  // namespace

NormalEquations normalEquations(const ObservationSource& data, ModelSpec spec,
                                const CalibrationParams& params, ResidualForm form, double huberK,
                                ResidualStats* stats) {
    Normal n;
    const Data d(data);
    if (stats != nullptr && spec.hkCount == 0) {
        // One pass for both: the report sums of the fixed-size path are residualStats' sums.
        switch (spec.kind) {
            case ModelKind::BIAS:
                normalWithStats<3, ModelKind::BIAS>(d, params, form, huberK, n, *stats);
                break;
            case ModelKind::DIAG:
                normalWithStats<6, ModelKind::DIAG>(d, params, form, huberK, n, *stats);
                break;
            case ModelKind::SYM:
                normalWithStats<9, ModelKind::SYM>(d, params, form, huberK, n, *stats);
                break;
        }
        return NormalEquations{n.a, n.g, n.cost, n.finite};
    }
    accumulate(d, spec, params, form, huberK, true, n);
    if (stats != nullptr) {
        *stats = statsOf(&data, params);
    }
    return NormalEquations{n.a, n.g, n.cost, n.finite};
}

namespace {

/// validateObservations for a source: its per-sample checks and its fast path (strictly
/// increasing (time, field): no duplicates) while streaming; anything else (a failure, data
/// out of order, too few samples) materialises the set once and asks validateObservations
/// itself, so the message is the span version's.
Result<void> validateSource(const ObservationSource& src, ModelSpec spec, const char* what,
                            CentredAccumulator* centred, bool& centredComplete) {
    centredComplete = false;
    const std::size_t n = src.size();
    bool simple = n >= static_cast<std::size_t>(paramCount(spec)) + 1 && spec.hkCount <= MAX_HK;
    std::array<double, 4> last{};
    bool haveLast = false;
    Data(src).forEachBlock([&](std::span<const Observation> block) {
        for (const Observation& o : block) {
            if (!simple) {
                return;
            }
            const std::array<double, 4> key{o.t_unix_s, o.field_S_nT[0], o.field_S_nT[1],
                                            o.field_S_nT[2]};
            bool ok =
                std::isfinite(o.field_S_nT[0]) && std::isfinite(o.field_S_nT[1]) &&
                std::isfinite(o.field_S_nT[2]) && std::isfinite(o.refMagnitude_nT) &&
                o.refMagnitude_nT > 0.0 && std::isfinite(o.refSigma_nT) && o.refSigma_nT >= 0.0 &&
                std::isfinite(o.sensorSigma_nT) && o.sensorSigma_nT >= 0.0 &&
                !(o.refSigma_nT == 0.0 && o.sensorSigma_nT == 0.0) && std::isfinite(o.t_unix_s) &&
                o.hkCount >= spec.hkCount && (!haveLast || last < key);
            for (int c = 0; c < spec.hkCount && ok; ++c) {
                ok = std::isfinite(o.hk[static_cast<std::size_t>(c)]);
            }
            simple = ok;
            last = key;
            haveLast = true;
            if (centred != nullptr && ok) {
                centred->add(o);  // the start's pass, fused with this one
            }
        }
    });
    if (simple) {
        centredComplete = centred != nullptr;
        return {};
    }
    std::vector<Observation> all(n);
    if (n > 0) {
        src.fill(0, all);
    }
    return validateObservations(all, spec, what);
}

/// residualStats over a source, summed in the same order.
ResidualStats statsOf(const ObservationSource* src, const CalibrationParams& params) {
    if (src == nullptr) {
        return ResidualStats{};
    }
    ResidualAccumulator acc;
    Data(*src).forEachBlock([&](std::span<const Observation> block) {
        for (const Observation& o : block) {
            acc.add(apply(params, o).norm() - o.refMagnitude_nT);
        }
    });
    return acc.stats();
}

/// finishReport (fisher.cpp) over sources. Models without hk terms get the Fisher matrix, χ²,
/// Σ|B_ref| and the training statistics from one fixed-size pass.
template <int P, ModelKind KIND>
bool reportPassFixed(const Data& train, const CalibrationParams& params, Eigen::MatrixXd& f,
                     double& chi2, double& sumRef, ResidualStats& st) {
    Normal n;
    FixedSums<P> sums;
    accumulateFixed<P, KIND, true>(train, params, ResidualForm::MAGNITUDE, 0.0, true, n, &sums);
    f = n.a;
    chi2 = sums.chi2;
    sumRef = sums.sumRef;
    st = statsFromSums(sums, train.size());
    return true;
}

/// `last`: the LM's final pass at `params` when it used plain (non-Huber) magnitude weights;
/// its Fisher matrix and report sums are then the report pass's own (the same sums in the same
/// order over the same data), so that pass is skipped.
void finishReportSource(const SourceSplit& split, ModelSpec spec, const CalibrationParams& params,
                        FitReport& report, const Normal* last = nullptr) {
    report.model = spec;
    report.params = project(params, spec);
    report.params.hkCount = spec.hkCount;
    report.names = paramNames(spec);
    const int p = paramCount(spec);
    report.values = pack(report.params, spec);
    const Data train(*split.train);
    Eigen::MatrixXd f;
    double chi2 = 0.0, sumRef = 0.0;
    bool done = false;
    if (spec.hkCount == 0 && last != nullptr && last->report.valid) {
        f = last->a;
        chi2 = last->report.chi2;
        sumRef = last->report.sumRef;
        FixedSums<1> sums;
        sums.sum = last->report.sum;
        sums.sumAbs = last->report.sumAbs;
        sums.sumSq = last->report.sumSq;
        sums.maxAbs = last->report.maxAbs;
        report.train = statsFromSums(sums, train.size());
        done = true;
    }
    if (!done && spec.hkCount == 0) {
        switch (spec.kind) {
            case ModelKind::BIAS:
                done = reportPassFixed<3, ModelKind::BIAS>(train, report.params, f, chi2, sumRef,
                                                           report.train);
                break;
            case ModelKind::DIAG:
                done = reportPassFixed<6, ModelKind::DIAG>(train, report.params, f, chi2, sumRef,
                                                           report.train);
                break;
            case ModelKind::SYM:
                done = reportPassFixed<9, ModelKind::SYM>(train, report.params, f, chi2, sumRef,
                                                          report.train);
                break;
        }
    }
    if (!done) {
        Normal n;
        accumulateGeneric(train, spec, report.params, ResidualForm::MAGNITUDE, 0.0, true, n);
        f = n.a;
        Linearisation lin;
        train.forEachBlock([&](std::span<const Observation> block) {
            for (const Observation& o : block) {
                linearise(spec, report.params, o, lin);
                if (lin.variance_nT2 > 0.0) {
                    chi2 += lin.residual_nT * lin.residual_nT / lin.variance_nT2;
                }
                sumRef += o.refMagnitude_nT;
            }
        });
        report.train = statsOf(split.train, report.params);
    }
    const double n = static_cast<double>(split.train->size());
    const double meanField = n > 0 ? sumRef / n : 0.0;
    const double dof = n - p;
    report.residualVariance = dof > 0 ? chi2 / dof : 1.0;
    report.covariance = safeInverse(f) * report.residualVariance;
    report.sigma = report.covariance.diagonal().cwiseMax(0.0).cwiseSqrt();
    report.observability = observability(f, spec, meanField);
    report.val = statsOf(split.val, report.params);
    report.test = statsOf(split.test, report.params);
}

}  // namespace

Result<FitReport> fitNlls(const SourceSplit& split, ModelSpec spec, const NllsConfig& config,
                          const CalibrationParams* start) {
    if (split.train == nullptr) {
        return fail(ErrorCode::INVALID_ARGUMENT, "train set is missing");
    }
    CentredAccumulator acc(spec.kind);
    bool accumulated = false;
    if (auto v = validateSource(*split.train, spec, "train", start == nullptr ? &acc : nullptr,
                                accumulated);
        !v) {
        return tl::unexpected(v.error());
    }
    CalibrationParams init;
    init.hkCount = spec.hkCount;
    if (start != nullptr) {
        init = project(*start, spec);
    } else {
        // centredLinearEstimate (twostep.cpp) over the blocks, summed during validation
        if (!accumulated) {
            acc.reset();
            Data(*split.train).forEachBlock([&](std::span<const Observation> block) {
                for (const Observation& o : block) {
                    acc.add(o);
                }
            });
        }
        CalibrationParams lin;
        if (acc.estimate(lin, 5)) {
            init = project(lin, spec);
        }
    }
    init.hkCount = spec.hkCount;
    Normal last;
    GnOutcome gn = gaussNewtonImpl(Data(*split.train), spec, init, ResidualForm::MAGNITUDE, true,
                                   config, &last);
    FitReport rep;
    rep.method = "nlls";
    finishReportSource(split, spec, gn.params, rep, config.huberK == 0.0 ? &last : nullptr);
    rep.iterations = gn.iterations;
    rep.steps = static_cast<std::uint64_t>(gn.iterations);
    rep.converged = gn.converged;
    rep.reason = gn.reason;
    return rep;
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
    rep.steps = static_cast<std::uint64_t>(gn.iterations);
    rep.converged = gn.converged;
    rep.reason = gn.reason;
    return rep;
}

}  // namespace magcal::calib
