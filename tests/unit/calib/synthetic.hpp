#pragma once
// Synthetic truth for lib/calib tests and benchmarks: random attitudes ("tumbling") through a
// dipole-like field of 24–48 µT, sensor noise, known bias, gains, soft iron and hk coefficients.

#include <cmath>
#include <random>
#include <vector>

#include <Eigen/Dense>

#include "calib/params.hpp"
#include "calib/types.hpp"

namespace magcal::calib::test {

struct SynthConfig {
    std::size_t n{2000};
    double sensorSigma_nT{15.0};
    double refSigma_nT{0.0};
    /// 0: directions uniform on the sphere. > 0: direction (1, ε·N(0,1), ε·N(0,1)) normalised
    /// (nearly constant along x: the degenerate geometry).
    double degenerateSpread{0.0};
    std::uint8_t hkCount{0};
    double t0_unix_s{1.7e9};
};

/// The standard truth for a model: bias only, diag, or sym (+ hk coefficients).
inline CalibrationParams standardTruth(ModelSpec spec) {
    CalibrationParams p;
    p.offset_nT = Eigen::Vector3d(1200.0, -800.0, 400.0);
    if (spec.kind == ModelKind::DIAG || spec.kind == ModelKind::SYM) {
        p.matrix = Eigen::Vector3d(1.05, 0.97, 1.02).asDiagonal();
    }
    if (spec.kind == ModelKind::SYM) {
        p.matrix(0, 1) = p.matrix(1, 0) = 0.012;
        p.matrix(0, 2) = p.matrix(2, 0) = -0.006;
        p.matrix(1, 2) = p.matrix(2, 1) = 0.009;
    }
    p.hkCount = spec.hkCount;
    for (int k = 0; k < spec.hkCount; ++k) {
        p.hk_nT_per_unit.col(k) = Eigen::Vector3d(150.0 + 20.0 * k, -90.0, 60.0 - 10.0 * k);
    }
    return p;
}

/// The true calibrated field of sample i: a dipole-like magnitude and a direction.
inline Eigen::Vector3d trueField(std::mt19937_64& rng, const SynthConfig& cfg) {
    std::normal_distribution<double> n01(0.0, 1.0);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    const double sinLat = u(rng);
    const double mag = 24000.0 * std::sqrt(1.0 + 3.0 * sinLat * sinLat);
    Eigen::Vector3d d;
    if (cfg.degenerateSpread > 0.0) {
        d = Eigen::Vector3d(1.0, cfg.degenerateSpread * n01(rng), cfg.degenerateSpread * n01(rng));
    } else {
        d = Eigen::Vector3d(n01(rng), n01(rng), n01(rng));
    }
    return mag * d.normalized();
}

/// Observations generated from truth: B_M = M⁻¹ B_true + o + Σ c_k h_k + ε.
inline std::vector<Observation> synthesize(const CalibrationParams& truth, const SynthConfig& cfg,
                                           std::mt19937_64& rng) {
    std::normal_distribution<double> n01(0.0, 1.0);
    std::uniform_real_distribution<double> hkDist(0.0, 2.0);
    const Eigen::Matrix3d minv = truth.matrix.inverse();
    std::vector<Observation> out;
    out.reserve(cfg.n);
    for (std::size_t i = 0; i < cfg.n; ++i) {
        const Eigen::Vector3d bt = trueField(rng, cfg);
        Observation o;
        o.hkCount = cfg.hkCount;
        Eigen::Vector3d raw = minv * bt + truth.offset_nT;
        for (int k = 0; k < cfg.hkCount; ++k) {
            // Half the samples with the channel off, as with a payload schedule.
            const double h = (n01(rng) > 0.0) ? hkDist(rng) : 0.0;
            o.hk[static_cast<std::size_t>(k)] = h;
            raw += truth.hk_nT_per_unit.col(k) * h;
        }
        for (int a = 0; a < 3; ++a) {
            o.field_S_nT[static_cast<std::size_t>(a)] = raw(a) + cfg.sensorSigma_nT * n01(rng);
        }
        o.refMagnitude_nT = bt.norm() + cfg.refSigma_nT * n01(rng);
        o.refSigma_nT = cfg.refSigma_nT;
        o.sensorSigma_nT = cfg.sensorSigma_nT;
        o.t_unix_s = cfg.t0_unix_s + static_cast<double>(i);
        out.push_back(o);
    }
    return out;
}

/// The BRMM-like case: truth is the paper's Table 3 NLLS column (paper form g∘(B_M + b)).
inline CalibrationParams brmmTruth() {
    return fromPaper(Eigen::Vector3d(0.8151, 0.8836, 0.8649),
                     Eigen::Vector3d(34616.5, -5968.1, -133.0));
}
/// The existing analytical set (Table 3 "Initial BRMM Values").
inline CalibrationParams brmmExisting() {
    return fromPaper(Eigen::Vector3d(0.84, 0.79, 0.81), Eigen::Vector3d(35766.7, -5601.3, 1037.5));
}

}  // namespace magcal::calib::test
