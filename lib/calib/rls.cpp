// SPDX-License-Identifier: MIT
#include "calib/rls.hpp"

#include <cmath>
#include <string>

#include "calib/fisher.hpp"
#include "calib/params.hpp"

namespace magcal::calib {

RlsEstimator::RlsEstimator(ModelSpec spec, const Eigen::Matrix3d& baseMatrix)
    : m_spec{spec.kind, 0}, m_acc(spec.kind, baseMatrix) {}

UpdateCode RlsEstimator::update(const Observation& obs) noexcept {
    if (!std::isfinite(obs.field_S_nT[0]) || !std::isfinite(obs.field_S_nT[1]) ||
        !std::isfinite(obs.field_S_nT[2]) || !std::isfinite(obs.refMagnitude_nT) ||
        !std::isfinite(obs.refSigma_nT) || !std::isfinite(obs.sensorSigma_nT)) {
        return UpdateCode::NON_FINITE;
    }
    if (!m_acc.add(obs)) {
        return UpdateCode::BAD_REFERENCE;
    }
    return UpdateCode::ACCEPTED;
}

bool RlsEstimator::estimate(CalibrationParams& out) const noexcept {
    return m_acc.estimate(out, 5);
}

Observability RlsEstimator::observabilityNow(double meanField_nT) const {
    CalibrationParams p;
    if (!estimate(p)) {
        Observability ob;
        ob.conditionNumber = std::numeric_limits<double>::infinity();
        return ob;
    }
    return observability(m_acc.standardFisher(p, m_spec), m_spec, meanField_nT);
}

Eigen::MatrixXd RlsEstimator::covariance() const {
    CalibrationParams p;
    if (!estimate(p)) {
        return {};
    }
    return safeInverse(m_acc.standardFisher(p, m_spec)) * m_acc.reducedChi2(p);
}

Result<FitReport> fitRls(const DataSplit& split, ModelSpec spec) {
    if (spec.hkCount != 0) {
        return fail(ErrorCode::UNSUPPORTED,
                    "rls does not estimate housekeeping terms (+hk); use nlls or sgd");
    }
    if (auto v = validateObservations(split.train, spec, "train"); !v) {
        return tl::unexpected(v.error());
    }
    RlsEstimator rls(spec);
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
    return rep;
}

}  // namespace magcal::calib
