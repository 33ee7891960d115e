// SPDX-License-Identifier: MIT
// Exact checkpoint/restore of the streaming estimators (SgdStream, CentredAccumulator) for the
// daemon's persisted estimator state. Kept in its own file so sgd.cpp/twostep.cpp are untouched.
#include <cmath>

#include "calib/sgd.hpp"
#include "calib/twostep.hpp"

namespace magcal::calib {

SgdStreamState SgdStream::state() const noexcept {
    SgdStreamState s;
    s.gain = m_gain;
    s.bnn = m_bnn;
    s.d = m_d;
    s.baseGain = m_baseGain;
    s.gradSum = m_gradSum;
    s.fisherDiag = m_fisherDiag;
    s.fisher = m_fisher;
    s.inBatch = m_inBatch;
    s.samples = m_samples;
    s.steps = m_steps;
    s.fisherCount = m_fisherCount;
    return s;
}

bool SgdStream::restore(const SgdStreamState& s) noexcept {
    const int n = paramCount(m_spec);
    if (s.gradSum.size() != n || s.fisherDiag.size() != n || s.fisher.rows() != n ||
        s.fisher.cols() != n || s.inBatch >= m_cfg.batchSize) {
        return false;
    }
    if (!s.gain.allFinite() || !s.bnn.allFinite() || !s.d.allFinite() || !s.baseGain.allFinite() ||
        !s.gradSum.allFinite() || !s.fisherDiag.allFinite() || !s.fisher.allFinite()) {
        return false;
    }
    m_gain = s.gain;
    m_bnn = s.bnn;
    m_d = s.d;
    m_baseGain = s.baseGain;
    m_gradSum = s.gradSum;
    m_fisherDiag = s.fisherDiag;
    m_fisher = s.fisher;
    m_inBatch = s.inBatch;
    m_samples = s.samples;
    m_steps = s.steps;
    m_fisherCount = s.fisherCount;
    return true;
}

CentredAccumulator::State CentredAccumulator::state() const noexcept {
    State s;
    s.count = m_count;
    s.sumW = m_sumW;
    s.mean = m_mean;
    s.meanZ = m_meanZ;
    s.scatter = m_scatter;
    s.crossZ = m_crossZ;
    s.scatterZ = m_scatterZ;
    return s;
}

bool CentredAccumulator::restore(const State& s) noexcept {
    const Eigen::Index d = m_mean.size();  // the kind's dimension (set by reset())
    if (s.mean.size() != d || s.crossZ.size() != d || s.scatter.rows() != d ||
        s.scatter.cols() != d) {
        return false;
    }
    if (!std::isfinite(s.sumW) || !std::isfinite(s.meanZ) || !std::isfinite(s.scatterZ) ||
        !s.mean.allFinite() || !s.crossZ.allFinite() || !s.scatter.allFinite()) {
        return false;
    }
    m_count = s.count;
    m_sumW = s.sumW;
    m_mean = s.mean;
    m_meanZ = s.meanZ;
    m_scatter = s.scatter;
    m_crossZ = s.crossZ;
    m_scatterZ = s.scatterZ;
    return true;
}

}  // namespace magcal::calib
