// SPDX-License-Identifier: MIT
// Exact checkpoint/restore of the streaming estimators (SgdStream, CentredAccumulator) for the
// daemon's persisted estimator state. Kept in its own file so sgd.cpp/twostep.cpp are untouched.
#include <cmath>

#include "calib/sgd.hpp"
#include "calib/twostep.hpp"
#include "calib/twostep_detail.hpp"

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
    return m_s;
}

bool CentredAccumulator::restore(const State& s) noexcept {
    // The kind's dimension (set by reset()).
    if (!detail::statisticsFit(s, m_s.mean.size())) {
        return false;
    }
    m_s = s;
    return true;
}

}  // namespace magcal::calib
