// SPDX-License-Identifier: MIT
#include "calib/sgd.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <string>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/LU>

#include "calib/fisher.hpp"
#include "calib/params.hpp"

namespace magcal::calib {

namespace {
int gainCount(ModelKind kind) noexcept {
    return kind == ModelKind::BIAS ? 0 : (kind == ModelKind::DIAG ? 3 : 6);
}
}  // namespace

SgdStream::SgdStream(ModelSpec spec, const SgdStreamConfig& config, const CalibrationParams& start)
    : m_spec(spec), m_cfg(config) {
    if (m_cfg.batchSize == 0) {
        m_cfg.batchSize = 1;
    }
    m_spec.hkCount = std::min<std::uint8_t>(spec.hkCount, static_cast<std::uint8_t>(MAX_HK));
    reset(start);
}

void SgdStream::reset(const CalibrationParams& start) noexcept {
    const CalibrationParams p = project(start, m_spec);
    m_gain = p.matrix;
    m_baseGain = p.matrix;
    m_bnn = -(p.matrix * p.offset_nT);
    m_d.setZero();
    for (int k = 0; k < m_spec.hkCount; ++k) {
        m_d.col(k) = -(p.matrix * p.hk_nT_per_unit.col(k));
    }
    const int n = paramCount(m_spec);
    m_gradSum.setZero(n);
    m_fisherDiag.setZero(n);
    m_fisher.setZero(n, n);
    m_inBatch = 0;
    m_samples = 0;
    m_steps = 0;
    m_fisherCount = 0;
}

void SgdStream::setLearningRates(double gainLr, double biasLr, double hkLr) noexcept {
    m_cfg.gainLearningRate = gainLr;
    m_cfg.biasLearningRate = biasLr;
    m_cfg.hkLearningRate = hkLr;
}

UpdateCode SgdStream::update(const Observation& obs) noexcept {
    const Eigen::Vector3d b(obs.field_S_nT[0], obs.field_S_nT[1], obs.field_S_nT[2]);
    if (!b.allFinite() || !std::isfinite(obs.refMagnitude_nT)) {
        return UpdateCode::NON_FINITE;
    }
    if (!(obs.refMagnitude_nT > 0.0)) {
        return UpdateCode::BAD_REFERENCE;
    }
    const int k = std::min<int>(m_spec.hkCount, obs.hkCount);
    for (int c = 0; c < k; ++c) {
        if (!std::isfinite(obs.hk[static_cast<std::size_t>(c)])) {
            return UpdateCode::NON_FINITE;
        }
    }
    Eigen::Vector3d y = m_gain * b + m_bnn;
    for (int c = 0; c < k; ++c) {
        y += m_d.col(c) * obs.hk[static_cast<std::size_t>(c)];
    }
    const double s = y.norm();
    if (!(s > 0.0) || !std::isfinite(s)) {
        return UpdateCode::DEGENERATE;
    }
    const Eigen::Vector3d yh = y / s;
    // True gradient of L = 0.5 (S_WMM − S_C)²: dL/dθ = (S_C − S_WMM) ∂S_C/∂θ.
    const double dl = s - obs.refMagnitude_nT;
    const int n = paramCount(m_spec);
    ParamVec j(n);
    int i = 0;
    if (m_spec.kind != ModelKind::BIAS) {
        for (int a = 0; a < 3; ++a) {
            j(i++) = yh(a) * b(a);
        }
    }
    if (m_spec.kind == ModelKind::SYM) {
        j(i++) = yh(0) * b(1) + yh(1) * b(0);
        j(i++) = yh(0) * b(2) + yh(2) * b(0);
        j(i++) = yh(1) * b(2) + yh(2) * b(1);
    }
    j.segment<3>(i) = yh;
    i += 3;
    for (int c = 0; c < m_spec.hkCount; ++c) {
        const double h = c < k ? obs.hk[static_cast<std::size_t>(c)] : 0.0;
        j.segment<3>(i) = yh * h;
        i += 3;
    }
    m_gradSum += dl * j;
    if (m_cfg.preconditioned) {
        ++m_fisherCount;
        const double alpha =
            std::max(1.0 - m_cfg.fisherDecay, 1.0 / static_cast<double>(m_fisherCount));
        m_fisherDiag = (1.0 - alpha) * m_fisherDiag + alpha * j.cwiseAbs2();
        if (m_cfg.fullFisher) {
            m_fisher.triangularView<Eigen::Lower>() *= (1.0 - alpha);
            m_fisher.selfadjointView<Eigen::Lower>().rankUpdate(j, alpha);
        }
    }
    ++m_samples;
    if (++m_inBatch >= m_cfg.batchSize) {
        applyStep();
        return UpdateCode::APPLIED;
    }
    return UpdateCode::ACCEPTED;
}

bool SgdStream::flush() noexcept {
    if (m_inBatch == 0) {
        return false;
    }
    applyStep();
    return true;
}

void SgdStream::applyStep() noexcept {
    const int n = paramCount(m_spec);
    const int ng = gainCount(m_spec.kind);
    ParamVec step = m_gradSum / static_cast<double>(m_inBatch);
    if (m_cfg.preconditioned && m_cfg.fullFisher) {
        // Damped natural-gradient step: (F + 1e-3·diag F) Δ = lr·g. Fixed-max types: no heap.
        ParamMat a = m_fisher.selfadjointView<Eigen::Lower>();
        const double dmax = a.diagonal().maxCoeff();
        for (int i = 0; i < n; ++i) {
            a(i, i) += 1e-3 * a(i, i) + 1e-12 * dmax + 1e-300;
        }
        const Eigen::LDLT<ParamMat> ldlt(a);
        step = ldlt.solve(step) * m_cfg.biasLearningRate;
    } else if (m_cfg.preconditioned) {
        // Levenberg-like floor per parameter group (gains, biases, hk): a direction whose
        // sensitivity is tiny (degenerate geometry) must not get a huge, noise-driven step.
        double gmax[3] = {0.0, 0.0, 0.0};
        auto group = [ng](int i) { return i < ng ? 0 : (i < ng + 3 ? 1 : 2); };
        for (int i = 0; i < n; ++i) {
            gmax[group(i)] = std::max(gmax[group(i)], m_fisherDiag(i));
        }
        for (int i = 0; i < n; ++i) {
            const double f = std::max(m_fisherDiag(i), 1e-3 * gmax[group(i)]);
            step(i) = f > 0.0 ? step(i) * m_cfg.biasLearningRate / f : 0.0;
        }
    } else {
        for (int i = 0; i < n; ++i) {
            const double lr = i < ng ? m_cfg.gainLearningRate
                                     : (i < ng + 3 ? m_cfg.biasLearningRate : m_cfg.hkLearningRate);
            step(i) *= lr;
        }
    }
    for (int i = 0; i < n; ++i) {
        const double lim = i < ng ? m_cfg.maxGainStep : m_cfg.maxBiasStep_nT;
        step(i) = std::clamp(step(i), -lim, lim);
    }
    if (step.allFinite()) {
        int i = 0;
        if (m_spec.kind != ModelKind::BIAS) {
            for (int a = 0; a < 3; ++a) {
                m_gain(a, a) -= step(i++);
            }
        }
        if (m_spec.kind == ModelKind::SYM) {
            m_gain(0, 1) -= step(i);
            m_gain(1, 0) = m_gain(0, 1);
            ++i;
            m_gain(0, 2) -= step(i);
            m_gain(2, 0) = m_gain(0, 2);
            ++i;
            m_gain(1, 2) -= step(i);
            m_gain(2, 1) = m_gain(1, 2);
            ++i;
        }
        m_bnn -= step.segment<3>(i);
        i += 3;
        for (int c = 0; c < m_spec.hkCount; ++c) {
            m_d.col(c) -= step.segment<3>(i);
            i += 3;
        }
        ++m_steps;
    }
    m_gradSum.setZero(n);
    m_inBatch = 0;
}

CalibrationParams SgdStream::params() const noexcept {
    CalibrationParams p;
    p.matrix = m_gain;
    p.hkCount = m_spec.hkCount;
    const Eigen::FullPivLU<Eigen::Matrix3d> lu(m_gain);
    if (!lu.isInvertible()) {
        p.offset_nT.setConstant(std::numeric_limits<double>::quiet_NaN());
        return p;
    }
    p.offset_nT = -lu.solve(m_bnn);
    for (int c = 0; c < m_spec.hkCount; ++c) {
        p.hk_nT_per_unit.col(c) = -lu.solve(Eigen::Vector3d(m_d.col(c)));
    }
    return p;
}

SgdConfig sgdPresetB25S0() noexcept {
    SgdConfig c;
    c.stream.gainLearningRate = 1e-12;
    c.stream.biasLearningRate = 1e-2;
    c.stream.batchSize = 25;
    c.start = SgdStart::DEFAULT;
    c.epochs = 100;
    c.name = "sgd-b25s0";
    return c;
}

SgdConfig sgdPresetB1SB() noexcept {
    SgdConfig c;
    c.stream.gainLearningRate = 1e-11;
    c.stream.biasLearningRate = 1e-2;
    c.stream.batchSize = 1;
    c.start = SgdStart::WARM;
    c.epochs = 100;
    c.name = "sgd-b1sb";
    return c;
}

SgdConfig sgdPresetPre() noexcept {
    SgdConfig c;
    c.stream.preconditioned = true;
    c.stream.fullFisher = true;
    c.stream.biasLearningRate = 0.05;
    c.stream.batchSize = 25;
    c.epochs = 80;
    c.lrDecay = 0.2;
    c.averageEpochs = 70;
    c.start = SgdStart::DEFAULT;
    c.name = "sgd-pre";
    return c;
}

double sgdLoss(std::span<const Observation> data, const CalibrationParams& params) noexcept {
    if (data.empty()) {
        return 0.0;
    }
    double sum = 0.0;
    for (const Observation& o : data) {
        const double r = o.refMagnitude_nT - apply(params, o).norm();
        sum += 0.5 * r * r;
    }
    return sum / static_cast<double>(data.size());
}

namespace {
bool finiteParams(const CalibrationParams& p) {
    return p.matrix.allFinite() && p.offset_nT.allFinite() && p.hk_nT_per_unit.allFinite();
}
}  // namespace

Result<FitReport> fitSgd(const DataSplit& split, ModelSpec spec, const SgdConfig& config,
                         std::mt19937_64& rng, const CalibrationParams* start) {
    if (auto v = validateObservations(split.train, spec, "train"); !v) {
        return tl::unexpected(v.error());
    }
    if (!split.val.empty()) {
        if (auto v = validateObservations(split.val, ModelSpec{ModelKind::BIAS, spec.hkCount},
                                          "validation");
            !v && v.error().code != ErrorCode::DEGENERATE) {
            return tl::unexpected(v.error());
        }
    }
    if (config.start == SgdStart::WARM && start == nullptr) {
        return fail(ErrorCode::INVALID_ARGUMENT, "sgd warm start needs a start set");
    }
    CalibrationParams startSet;
    if (config.start == SgdStart::WARM) {
        startSet = project(*start, spec);
    } else if (spec.kind == ModelKind::BIAS && start != nullptr) {
        startSet.matrix = start->matrix;  // bias model: the gains stay those given
    }
    startSet.hkCount = spec.hkCount;
    SgdStream stream(spec, config.stream, startSet);
    const std::span<const Observation> valSet = split.val.empty() ? split.train : split.val;
    CalibrationParams best = startSet;
    const double startLoss = sgdLoss(valSet, startSet);
    std::vector<double> lossTrain, lossVal;
    if (config.recordLoss) {
        lossTrain.reserve(config.epochs + 1);
        lossVal.reserve(config.epochs + 1);
        lossTrain.push_back(sgdLoss(split.train, startSet));
        lossVal.push_back(startLoss);
    }
    double bestLoss = startLoss;
    std::uint32_t bestEpoch = 0;
    std::vector<std::size_t> idx(split.train.size());
    std::iota(idx.begin(), idx.end(), std::size_t{0});
    const int p = paramCount(spec);
    ParamVec avgSum = ParamVec::Zero(p);
    std::uint64_t avgCount = 0;
    bool diverged = false;
    std::uint32_t epoch = 0;
    for (epoch = 1; epoch <= config.epochs; ++epoch) {
        const double f = 1.0 / (1.0 + config.lrDecay * static_cast<double>(epoch - 1));
        stream.setLearningRates(config.stream.gainLearningRate * f,
                                config.stream.biasLearningRate * f,
                                config.stream.hkLearningRate * f);
        if (config.shuffle) {
            std::shuffle(idx.begin(), idx.end(), rng);
        }
        const bool averaging =
            config.averageEpochs > 0 && epoch + config.averageEpochs > config.epochs;
        for (std::size_t i : idx) {
            const UpdateCode c = stream.update(split.train[i]);
            if (averaging && c == UpdateCode::APPLIED) {
                avgSum += pack(stream.params(), spec);
                ++avgCount;
            }
        }
        if (stream.flush() && averaging) {
            avgSum += pack(stream.params(), spec);
            ++avgCount;
        }
        const CalibrationParams cur = stream.params();
        if (!finiteParams(cur)) {
            if (config.recordLoss) {
                lossTrain.push_back(std::numeric_limits<double>::infinity());
                lossVal.push_back(std::numeric_limits<double>::infinity());
            }
            diverged = true;
            break;
        }
        const double loss = sgdLoss(valSet, cur);
        if (config.recordLoss) {
            lossTrain.push_back(sgdLoss(split.train, cur));
            lossVal.push_back(loss);
        }
        if (!std::isfinite(loss) || loss > 1e6 * std::max(startLoss, 1.0)) {
            diverged = true;
            break;
        }
        if (loss < bestLoss) {
            bestLoss = loss;
            best = cur;
            bestEpoch = epoch;
        }
        if (averaging && avgCount > 0) {
            CalibrationParams avg = startSet;
            unpack(ParamVec(avgSum / static_cast<double>(avgCount)), spec, avg);
            const double la = sgdLoss(valSet, avg);
            if (std::isfinite(la) && la < bestLoss) {
                bestLoss = la;
                best = avg;
                bestEpoch = epoch;
            }
        }
    }
    FitReport rep;
    rep.method = config.name;
    finishReport(split, spec, best, rep);
    const std::uint32_t ran = diverged ? epoch : config.epochs;
    rep.iterations = static_cast<int>(ran);
    rep.steps = stream.steps();
    rep.converged = !diverged;
    char buf[200];
    std::snprintf(buf, sizeof buf,
                  "%s%u epochs; best validation loss %.6g nT^2 at epoch %u (start %.6g)",
                  diverged ? "diverged after " : "", ran, bestLoss, bestEpoch, startLoss);
    rep.reason = buf;
    rep.lossTrain = std::move(lossTrain);
    rep.lossVal = std::move(lossVal);
    return rep;
}

Result<SgdGridResult> gridSearchSgd(const DataSplit& split, ModelSpec spec, const SgdConfig& base,
                                    const SgdGrid& grid, std::mt19937_64& rng,
                                    const CalibrationParams* start) {
    SgdGridResult out;
    bool have = false;
    const std::span<const Observation> valSet = split.val.empty() ? split.train : split.val;
    for (double glr : grid.gainLearningRates) {
        for (double blr : grid.biasLearningRates) {
            for (std::uint32_t bs : grid.batchSizes) {
                SgdConfig c = base;
                c.stream.gainLearningRate = glr;
                c.stream.biasLearningRate = blr;
                c.stream.batchSize = bs;
                auto r = fitSgd(split, spec, c, rng, start);
                if (!r) {
                    return tl::unexpected(r.error());
                }
                ++out.combinations;
                const double loss = sgdLoss(valSet, r->params);
                if (!have || loss < out.bestValidationLoss) {
                    have = true;
                    out.bestValidationLoss = loss;
                    out.best = c;
                    out.report = std::move(*r);
                }
            }
        }
    }
    if (!have) {
        return fail(ErrorCode::INVALID_ARGUMENT, "sgd grid search: the grid is empty");
    }
    return out;
}

}  // namespace magcal::calib
