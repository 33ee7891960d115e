// SPDX-License-Identifier: MIT
#include "calib/rls.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "calib/fisher.hpp"
#include "calib/params.hpp"

namespace magcal::calib {

namespace {
ModelSpec estimatedSpec(ModelSpec spec, RlsHk hk) noexcept {
    const auto k = std::min<std::size_t>(spec.hkCount, MAX_HK);
    return ModelSpec{spec.kind,
                     hk == RlsHk::ESTIMATE ? static_cast<std::uint8_t>(k) : std::uint8_t{0}};
}

/// The same statistics in the other form (CentredAccumulator::State <-> RlsStatistics).
template <class To, class From>
To copyStatistics(const From& a) noexcept {
    To s;
    s.count = a.count;
    s.sumW = a.sumW;
    s.mean = a.mean;
    s.meanZ = a.meanZ;
    s.scatter = a.scatter;
    s.crossZ = a.crossZ;
    s.scatterZ = a.scatterZ;
    return s;
}
}  // namespace

RlsEstimator::RlsEstimator(ModelSpec spec, const Eigen::Matrix3d& baseMatrix, RlsHk hk)
    : m_spec(estimatedSpec(spec, hk)),
      m_useHk(m_spec.hkCount > 0),
      m_acc(spec.kind, baseMatrix),
      // Unused without hk terms: kept at its smallest (K = 0) dimension.
      m_hk(m_spec, baseMatrix) {}

UpdateCode RlsEstimator::update(const Observation& obs) noexcept {
    if (!std::isfinite(obs.field_S_nT[0]) || !std::isfinite(obs.field_S_nT[1]) ||
        !std::isfinite(obs.field_S_nT[2]) || !std::isfinite(obs.refMagnitude_nT) ||
        !std::isfinite(obs.refSigma_nT) || !std::isfinite(obs.sensorSigma_nT)) {
        return UpdateCode::NON_FINITE;
    }
    if (m_useHk) {
        const std::size_t k = std::min<std::size_t>(m_spec.hkCount, obs.hkCount);
        for (std::size_t i = 0; i < k; ++i) {
            if (!std::isfinite(obs.hk[i])) {
                return UpdateCode::NON_FINITE;
            }
        }
        return m_hk.add(obs) ? UpdateCode::ACCEPTED : UpdateCode::BAD_REFERENCE;
    }
    if (!m_acc.add(obs)) {
        return UpdateCode::BAD_REFERENCE;
    }
    return UpdateCode::ACCEPTED;
}

std::uint64_t RlsEstimator::count() const noexcept {
    return m_useHk ? m_hk.count() : m_acc.count();
}

void RlsEstimator::reset() noexcept {
    m_acc.reset();
    m_hk.reset();
}

RlsStatistics RlsEstimator::state() const noexcept {
    if (m_useHk) {
        return m_hk.state();
    }
    return copyStatistics<RlsStatistics>(m_acc.state());
}

bool RlsEstimator::restore(const RlsStatistics& s) noexcept {
    if (m_useHk) {
        return m_hk.restore(s);
    }
    if (s.mean.size() > 9 || s.scatter.rows() > 9 || s.scatter.cols() > 9 || s.crossZ.size() > 9) {
        return false;
    }
    return m_acc.restore(copyStatistics<CentredAccumulator::State>(s));
}

bool RlsEstimator::estimate(CalibrationParams& out) const noexcept {
    return m_useHk ? m_hk.estimate(out) : m_acc.estimate(out, 5);
}

Observability RlsEstimator::observabilityNow(double meanField_nT) const {
    CalibrationParams p;
    if (!estimate(p)) {
        Observability ob;
        ob.conditionNumber = std::numeric_limits<double>::infinity();
        return ob;
    }
    return observability(m_useHk ? m_hk.standardFisher(p) : m_acc.standardFisher(p, m_spec), m_spec,
                         meanField_nT);
}

Eigen::MatrixXd RlsEstimator::covariance() const {
    CalibrationParams p;
    if (!estimate(p)) {
        return {};
    }
    if (m_useHk) {
        return safeInverse(m_hk.standardFisher(p)) * m_hk.reducedChi2(p);
    }
    return safeInverse(m_acc.standardFisher(p, m_spec)) * m_acc.reducedChi2(p);
}

Result<FitReport> fitRls(const DataSplit& split, ModelSpec spec) {
    if (auto v = validateObservations(split.train, spec, "train"); !v) {
        return tl::unexpected(v.error());
    }
    RlsEstimator rls(spec, Eigen::Matrix3d::Identity(), RlsHk::ESTIMATE);
    std::size_t used = 0;
    for (const Observation& o : split.train) {
        used += rls.update(o) == UpdateCode::ACCEPTED ? 1U : 0U;
    }
    CalibrationParams p;
    FitReport rep;
    rep.method = "rls";
    rep.iterations = 1;
    if (!rls.estimate(p)) {
        p = CalibrationParams{};
        rep.converged = false;
        rep.reason = "estimate failed (I + E not positive definite); identity returned";
    } else {
        rep.converged = true;
        rep.reason = "one sequential pass over " + std::to_string(used) +
                     " samples, centred estimate with centre correction";
    }
    finishReport(split, spec, p, rep);
    rep.steps = used;  // one sequential update per accepted sample
    return rep;
}

}  // namespace magcal::calib
