// SPDX-License-Identifier: Apache-2.0
#pragma once
// Synthetic sample stream for the policy tests: a circular orbit (node counting), random reference
// field directions, a tumbling attitude, a sun vector, and the raw field of a BRMM-like truth.
#include <cmath>
#include <random>

#include <Eigen/Geometry>

#include "calib/calib.hpp"
#include "policy/policy.hpp"

namespace policy_test {

using magcal::calib::CalibrationParams;
using magcal::calib::Observation;
namespace calib = magcal::calib;
namespace pol = magcal::policy;

/// The BRMM-like truth (design.md): g = 0.84/0.79/0.81, b = 35766.7/-5601.3/1037.5 nT.
inline CalibrationParams truthSet() {
    return calib::fromPaper(Eigen::Vector3d(0.84, 0.79, 0.81),
                            Eigen::Vector3d(35766.7, -5601.3, 1037.5));
}
/// Wrong, but within the per-activation change bound of the truth (gain +0.11, offset 5 µT).
inline CalibrationParams wrongSet() {
    return calib::fromPaper(Eigen::Vector3d(0.95, 0.90, 0.92),
                            Eigen::Vector3d(30766.7, -1601.3, 4037.5));
}

inline Eigen::Vector3d randomUnit(std::mt19937_64& rng) {
    std::normal_distribution<double> n(0.0, 1.0);
    Eigen::Vector3d v(n(rng), n(rng), n(rng));
    return v.normalized();
}

/// Synthetic stream: a circular orbit (for node counting), a random reference field direction
/// per sample, a tumbling attitude, and the raw field the truth set maps back onto B_ref.
struct Generator {
    explicit Generator(std::uint64_t seed, CalibrationParams truthParams = truthSet())
        : rng(seed), truth(std::move(truthParams)) {}
    std::mt19937_64 rng;
    CalibrationParams truth;
    double noise_nT{15.0};
    bool degenerate{false};   ///< field always near the sensor x axis
    double period_s{6000.0};  ///< orbit period
    double dt_s{30.0};        ///< 200 samples per orbit
    double u0_rad{-0.3};      ///< argument of latitude at t = 0 (first node after 10 samples)
    double incl_rad{1.7};
    Eigen::Matrix3d dcmBodySensor{Eigen::Matrix3d::Identity()};
    Eigen::Vector3d sun_I{Eigen::Vector3d(0.3, -0.8, 0.52).normalized()};
    std::uint64_t k{0};

    pol::SampleInput next() {
        pol::SampleInput in;
        const double t = 1.8e9 + dt_s * static_cast<double>(k++);
        const double u = u0_rad + 2.0 * M_PI * (t - 1.8e9) / period_s;
        const double r = 6.9e6;
        in.orbit.valid = true;
        in.orbit.pos_m = {r * std::cos(u), r * std::sin(u) * std::cos(incl_rad),
                          r * std::sin(u) * std::sin(incl_rad)};
        std::uniform_real_distribution<double> mag(25000.0, 50000.0);
        const double F = mag(rng);
        Eigen::Vector3d b_S;
        Eigen::Vector3d b_I;
        Eigen::Matrix3d R;  // v_B = R v_I
        if (degenerate) {
            std::normal_distribution<double> small(0.0, 0.02);
            b_S = Eigen::Vector3d(1.0, small(rng), small(rng)).normalized() * F;
            R = Eigen::Matrix3d::Identity();
            b_I = dcmBodySensor * b_S;
        } else {
            b_I = randomUnit(rng) * F;
            const Eigen::Quaterniond q(Eigen::AngleAxisd(
                std::uniform_real_distribution<double>(0, 2 * M_PI)(rng), randomUnit(rng)));
            R = q.toRotationMatrix();
            b_S = dcmBodySensor.transpose() * (R * b_I);
        }
        std::normal_distribution<double> nz(0.0, noise_nT);
        const Eigen::Vector3d raw = truth.matrix.inverse() * b_S + truth.offset_nT +
                                    Eigen::Vector3d(nz(rng), nz(rng), nz(rng));
        in.obs.field_S_nT = {raw.x(), raw.y(), raw.z()};
        in.obs.refMagnitude_nT = F;
        in.obs.refSigma_nT = 5.0;
        in.obs.sensorSigma_nT = noise_nT;
        in.obs.t_unix_s = t;
        in.accepted = true;
        const Eigen::Vector3d sun_B = R * sun_I;
        in.sun.valid = true;
        in.sun.sun_B = {sun_B.x(), sun_B.y(), sun_B.z()};
        in.sun.refSunMagAngle_rad = pol::referenceSunMagAngle({sun_I.x(), sun_I.y(), sun_I.z()},
                                                              {b_I.x(), b_I.y(), b_I.z()});
        return in;
    }
};

}  // namespace policy_test
