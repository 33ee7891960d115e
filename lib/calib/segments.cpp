// SPDX-License-Identifier: MIT
#include "calib/segments.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include <Eigen/Cholesky>

#include "calib/fisher.hpp"

namespace magcal::calib {

namespace {

/// Block prefix sums of the linearised normal equations over rows [a, b) at one set:
/// per boundary i (block i starts at edges[i]) the sums over [a, edges[i]) of
/// JᵀJ/σ² (lower triangle, packed), Jᵀr/σ² and r²/σ².
class Prefix {
public:
    Prefix(std::span<const Observation> rows, std::size_t a, std::size_t b, std::size_t block,
           ModelSpec spec, const CalibrationParams& at)
        : m_p(paramCount(spec)), m_tri(m_p * (m_p + 1) / 2), m_stride(m_tri + m_p + 1) {
        for (std::size_t e = a; e < b; e += block) {
            m_edges.push_back(e);
        }
        m_edges.push_back(b);
        m_data.assign(m_edges.size() * m_stride, 0.0);
        Linearisation lin;
        std::vector<double> acc(m_stride, 0.0);
        for (std::size_t i = 0; i + 1 < m_edges.size(); ++i) {
            for (std::size_t k = m_edges[i]; k < m_edges[i + 1]; ++k) {
                if (!linearise(spec, at, rows[k], lin) || !(lin.variance_nT2 > 0.0)) {
                    continue;
                }
                const double w = 1.0 / lin.variance_nT2;
                std::size_t t = 0;
                for (int c = 0; c < m_p; ++c) {
                    const double jc = lin.jacobian(c) * w;
                    for (int r = c; r < m_p; ++r) {
                        acc[t++] += jc * lin.jacobian(r);
                    }
                }
                for (int c = 0; c < m_p; ++c) {
                    acc[m_tri + static_cast<std::size_t>(c)] +=
                        lin.jacobian(c) * lin.residual_nT * w;
                }
                acc[m_stride - 1] += lin.residual_nT * lin.residual_nT * w;
            }
            std::copy(acc.begin(), acc.end(), m_data.begin() + (i + 1) * m_stride);
        }
    }

    std::size_t blocks() const noexcept { return m_edges.size() - 1; }
    std::size_t edge(std::size_t i) const noexcept { return m_edges[i]; }

    /// χ² of the best linearised fit over blocks [i0, i1): Σr²/σ² − gᵀA⁻¹g, Jacobi-scaled.
    double chi2(std::size_t i0, std::size_t i1) const {
        const double* lo = &m_data[i0 * m_stride];
        const double* hi = &m_data[i1 * m_stride];
        ParamMat a(m_p, m_p);
        ParamVec g(m_p);
        std::size_t t = 0;
        for (int c = 0; c < m_p; ++c) {
            for (int r = c; r < m_p; ++r, ++t) {
                a(r, c) = a(c, r) = hi[t] - lo[t];
            }
        }
        for (int c = 0; c < m_p; ++c) {
            g(c) =
                hi[m_tri + static_cast<std::size_t>(c)] - lo[m_tri + static_cast<std::size_t>(c)];
        }
        const double rr = hi[m_stride - 1] - lo[m_stride - 1];
        ParamVec d(m_p);
        for (int c = 0; c < m_p; ++c) {
            d(c) = a(c, c) > 0.0 ? 1.0 / std::sqrt(a(c, c)) : 0.0;
        }
        const ParamMat as = d.asDiagonal() * a * d.asDiagonal();
        const ParamVec gs = d.cwiseProduct(g);
        const Eigen::LDLT<ParamMat> ldlt(as);
        if (ldlt.info() != Eigen::Success) {
            return rr;
        }
        const ParamVec x = ldlt.solve(gs);
        return std::max(0.0, rr - gs.dot(x));
    }

private:
    int m_p;
    std::size_t m_tri, m_stride;
    std::vector<std::size_t> m_edges;
    std::vector<double> m_data;
};

struct Split {
    std::size_t block{0};
    double gain{-1.0};
    double chiLeft{0.0}, chiRight{0.0};
};

/// The best split of [0, blocks) scored with `left` for [0, i) and `right` for [i, blocks).
Split bestSplit(const Prefix& left, const Prefix& right, double chiWhole, std::size_t minRows) {
    Split best;
    const std::size_t nb = left.blocks();
    const std::size_t a = left.edge(0);
    const std::size_t b = left.edge(nb);
    for (std::size_t i = 1; i < nb; ++i) {
        const std::size_t t = left.edge(i);
        if (t - a < minRows || b - t < minRows) {
            continue;
        }
        const double cl = left.chi2(0, i);
        const double cr = right.chi2(i, nb);
        const double g = chiWhole - cl - cr;
        if (g > best.gain) {
            best = Split{i, g, cl, cr};
        }
    }
    return best;
}

/// N/N_eff of the normalised residuals u = r/σ over rows [a, b) at `at`: B·var(block mean)/
/// var(u) with blocks of B samples (1 for white residuals; the reference error's correlation
/// along the orbit makes it larger). At least 1.
double correlationInflation(std::span<const Observation> rows, std::size_t a, std::size_t b,
                            std::size_t blockRows, ModelSpec spec, const CalibrationParams& at) {
    const std::size_t len = b - a;
    const std::size_t bsz = blockRows > 0 ? blockRows : std::max<std::size_t>(16U, len / 100);
    if (len < 4 * bsz) {
        return 1.0;
    }
    Linearisation lin;
    double sum = 0.0, sumSq = 0.0;
    double bSum = 0.0, bSumSq = 0.0;
    std::size_t n = 0, nb = 0, inBlock = 0;
    double blockSum = 0.0;
    for (std::size_t k = a; k < b; ++k) {
        double u = 0.0;
        if (linearise(spec, at, rows[k], lin) && lin.variance_nT2 > 0.0) {
            u = lin.residual_nT / std::sqrt(lin.variance_nT2);
        }
        sum += u;
        sumSq += u * u;
        ++n;
        blockSum += u;
        if (++inBlock == bsz) {
            const double m = blockSum / static_cast<double>(bsz);
            bSum += m;
            bSumSq += m * m;
            ++nb;
            inBlock = 0;
            blockSum = 0.0;
        }
    }
    const double mean = sum / static_cast<double>(n);
    const double var = sumSq / static_cast<double>(n) - mean * mean;
    const double bMean = bSum / static_cast<double>(nb);
    const double bVar = bSumSq / static_cast<double>(nb) - bMean * bMean;
    if (!(var > 0.0)) {
        return 1.0;
    }
    return std::max(1.0, static_cast<double>(bsz) * bVar / var);
}

Result<FitReport> fitRows(std::span<const Observation> rows, std::size_t a, std::size_t b,
                          const SegmentationConfig& cfg) {
    return fitNlls(DataSplit{rows.subspan(a, b - a), {}, {}}, cfg.spec, cfg.nlls);
}

}  // namespace

Result<Segmentation> segmentRecording(std::span<const Observation> rows,
                                      const SegmentationConfig& cfg) {
    if (auto v = validateObservations(rows, cfg.spec, "rows"); !v) {
        return tl::unexpected(v.error());
    }
    const std::size_t n = rows.size();
    const int p = paramCount(cfg.spec);
    const std::size_t minRows =
        cfg.minSegmentSamples > 0
            ? cfg.minSegmentSamples
            : std::max<std::size_t>(20U * static_cast<std::size_t>(p), n / 50);
    const std::size_t block =
        std::max<std::size_t>(1U, (n + std::max<std::size_t>(cfg.maxBlocks, 1U) - 1) /
                                      std::max<std::size_t>(cfg.maxBlocks, 1U));

    struct Work {
        std::size_t a, b;
    };
    std::vector<Work> todo{{0, n}};
    std::vector<ChangePoint> changes;
    while (!todo.empty() && static_cast<int>(changes.size()) < cfg.maxChanges) {
        const Work w = todo.back();
        todo.pop_back();
        const std::size_t len = w.b - w.a;
        if (len < 2 * minRows) {
            continue;
        }
        auto whole = fitRows(rows, w.a, w.b, cfg);
        if (!whole) {
            return tl::unexpected(whole.error());
        }
        const Prefix pw(rows, w.a, w.b, block, cfg.spec, whole->params);
        const double chiWhole = pw.chi2(0, pw.blocks());
        Split s = bestSplit(pw, pw, chiWhole, minRows);
        if (s.gain < 0.0) {
            continue;
        }
        CalibrationParams leftSet = whole->params;
        CalibrationParams rightSet = whole->params;
        // Refine: each side linearised at its own fit, then scan again.
        for (int it = 0; it < 2; ++it) {
            const std::size_t t = pw.edge(s.block);
            auto left = fitRows(rows, w.a, t, cfg);
            auto right = fitRows(rows, t, w.b, cfg);
            if (!left || !right) {
                return tl::unexpected(left ? right.error() : left.error());
            }
            leftSet = left->params;
            rightSet = right->params;
            const Prefix pl(rows, w.a, w.b, block, cfg.spec, leftSet);
            const Prefix pr(rows, w.a, w.b, block, cfg.spec, rightSet);
            const Split r = bestSplit(pl, pr, chiWhole, minRows);
            if (r.gain < 0.0) {
                break;
            }
            const bool same = r.block == s.block;
            s = r;
            if (same) {
                break;
            }
        }
        const double dof = static_cast<double>(len) - 2.0 * p;
        const double s2 = dof > 0.0 ? (s.chiLeft + s.chiRight) / dof : 1.0;
        // Correlated residuals carry less information than their count: the gain is in units
        // of the within-part variance times N/N_eff, both of the residuals at the two parts'
        // fits (at the whole segment's fit a real change would read as correlation).
        const std::size_t cut = pw.edge(s.block);
        const double kl =
            correlationInflation(rows, w.a, cut, cfg.correlationBlockSamples, cfg.spec, leftSet);
        const double kr =
            correlationInflation(rows, cut, w.b, cfg.correlationBlockSamples, cfg.spec, rightSet);
        const double kappa =
            (kl * static_cast<double>(cut - w.a) + kr * static_cast<double>(w.b - cut)) /
            static_cast<double>(len);
        const double gain = s.gain / std::max(s2 * kappa, 1e-300);
        const double penalty =
            cfg.penaltyScale * static_cast<double>(p + 1) * std::log(static_cast<double>(len));
        if (!(gain > penalty)) {
            continue;
        }
        const std::size_t t = pw.edge(s.block);
        changes.push_back(ChangePoint{t, rows[t].t_unix_s, gain, penalty});
        todo.push_back({w.a, t});
        todo.push_back({t, w.b});
    }
    std::sort(changes.begin(), changes.end(),
              [](const ChangePoint& x, const ChangePoint& y) { return x.index < y.index; });

    Segmentation out;
    out.changes = changes;
    std::size_t a = 0;
    for (std::size_t i = 0; i <= changes.size(); ++i) {
        const std::size_t b = i < changes.size() ? changes[i].index : n;
        auto fit = fitRows(rows, a, b, cfg);
        if (!fit) {
            return tl::unexpected(fit.error());
        }
        Segment seg;
        seg.correlationInflation =
            correlationInflation(rows, a, b, cfg.correlationBlockSamples, cfg.spec, fit->params);
        fit->covariance *= seg.correlationInflation;
        fit->sigma *= std::sqrt(seg.correlationInflation);
        seg.begin = a;
        seg.end = b;
        seg.tBegin_unix_s = rows[a].t_unix_s;
        seg.tEnd_unix_s = rows[b - 1].t_unix_s;
        seg.fit = std::move(*fit);
        out.segments.push_back(std::move(seg));
        a = b;
    }
    return out;
}

}  // namespace magcal::calib
