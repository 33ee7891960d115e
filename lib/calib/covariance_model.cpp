#include "calib/covariance_model.hpp"

#include <algorithm>

#include "calib/uncertainty.hpp"

namespace magcal::calib {

void CalibratedCovarianceModel::set(ModelSpec spec, const CalibrationParams& params,
                                    const Eigen::MatrixXd& covariance) noexcept {
    m_mmt = params.matrix * params.matrix.transpose();
    const int p = paramCount(spec);
    const int k = std::min<int>(spec.hkCount, static_cast<int>(MAX_HK));
    m_x = 4 + k;
    m_valid = p > 0 && covariance.rows() == p && covariance.cols() == p;
    if (!m_valid) {
        return;
    }
    using Jac = Eigen::Matrix<double, 3, Eigen::Dynamic, 0, 3, MAX_PARAMS>;
    // J at the basis points: J_0 = J(B_M = 0, h = 0); J_i = J(e_i) − J_0 (affine in x).
    Observation o;
    o.hkCount = static_cast<std::uint8_t>(k);
    std::array<Jac, MAX_X> j;
    j[0] = calibratedJacobian(spec, params, o);
    for (int i = 1; i < m_x; ++i) {
        Observation e = o;
        if (i <= 3) {
            e.field_S_nT[static_cast<std::size_t>(i - 1)] = 1.0;
        } else {
            e.hk[static_cast<std::size_t>(i - 4)] = 1.0;
        }
        j[static_cast<std::size_t>(i)] = calibratedJacobian(spec, params, e) - j[0];
    }
    const ParamMat c = covariance;
    std::size_t n = 0;
    for (int a = 0; a < m_x; ++a) {
        const Jac jc = j[static_cast<std::size_t>(a)].lazyProduct(c);
        for (int b = a; b < m_x; ++b) {
            Eigen::Matrix3d kab = jc.lazyProduct(j[static_cast<std::size_t>(b)].transpose());
            m_k[n++] = a == b ? kab : Eigen::Matrix3d(kab + kab.transpose());
        }
    }
}

Eigen::Matrix3d CalibratedCovarianceModel::at(const Observation& obs) const noexcept {
    const double ss2 = obs.sensorSigma_nT * obs.sensorSigma_nT;
    Eigen::Matrix3d out = ss2 * m_mmt;
    if (!m_valid) {
        return out;
    }
    std::array<double, MAX_X> x{};
    x[0] = 1.0;
    for (int i = 0; i < 3; ++i) {
        x[static_cast<std::size_t>(i + 1)] = obs.field_S_nT[static_cast<std::size_t>(i)];
    }
    for (int i = 4; i < m_x; ++i) {
        const auto h = static_cast<std::size_t>(i - 4);
        x[static_cast<std::size_t>(i)] = h < obs.hkCount ? obs.hk[h] : 0.0;
    }
    std::size_t n = 0;
    for (int a = 0; a < m_x; ++a) {
        const double xa = x[static_cast<std::size_t>(a)];
        for (int b = a; b < m_x; ++b) {
            out.noalias() += (xa * x[static_cast<std::size_t>(b)]) * m_k[n++];
        }
    }
    return 0.5 * (out + out.transpose());
}

}  // namespace magcal::calib
