// SPDX-License-Identifier: MIT
#include "sim/orbit.hpp"

#include <cmath>
#include <string>

#include <Eigen/Geometry>

namespace magcal::sim {

namespace {
constexpr double TWO_PI = 2.0 * 3.14159265358979323846;

double wrap2pi(double x) noexcept {
    x = std::fmod(x, TWO_PI);
    return x < 0.0 ? x + TWO_PI : x;
}

Eigen::Matrix3d perifocalToGcrs(double raan, double inc, double argp) noexcept {
    return (Eigen::AngleAxisd(raan, Eigen::Vector3d::UnitZ()) *
            Eigen::AngleAxisd(inc, Eigen::Vector3d::UnitX()) *
            Eigen::AngleAxisd(argp, Eigen::Vector3d::UnitZ()))
        .toRotationMatrix();
}
}  // namespace

J2Rates j2Rates(const KeplerElements& el, bool withJ2) noexcept {
    const double a = el.semiMajorAxis_m;
    const double e = el.eccentricity;
    const double n = std::sqrt(EARTH_MU_M3_S2 / (a * a * a));
    J2Rates r;
    r.meanAnomaly_rad_s = n;
    if (!withJ2) {
        return r;
    }
    const double p = a * (1.0 - e * e);
    const double k = n * EARTH_J2 * (EARTH_RADIUS_M / p) * (EARTH_RADIUS_M / p);
    const double c = std::cos(el.inclination_rad);
    r.raan_rad_s = -1.5 * k * c;
    r.argPerigee_rad_s = 0.75 * k * (5.0 * c * c - 1.0);
    r.meanAnomaly_rad_s = n + 0.75 * k * std::sqrt(1.0 - e * e) * (3.0 * c * c - 1.0);
    return r;
}

Result<double> sunSynchronousInclination(double semiMajorAxis_m, double eccentricity) {
    KeplerElements el;
    el.semiMajorAxis_m = semiMajorAxis_m;
    el.eccentricity = eccentricity;
    el.inclination_rad = 0.0;
    const double k = -j2Rates(el, true).raan_rad_s;  // = 1.5·n·J2·(R/p)² at cos i = 1
    const double c = -SUN_SYNCHRONOUS_RATE_RAD_S / k;
    if (!(c >= -1.0 && c <= 1.0)) {
        return fail(ErrorCode::DEGENERATE,
                    "no sun-synchronous inclination for a = " + std::to_string(semiMajorAxis_m) +
                        " m (J2 too weak there)");
    }
    return std::acos(c);
}

Result<KeplerElements> elementsFromState(const OrbitState& s) {
    const Eigen::Vector3d& r = s.pos_gcrs_m;
    const Eigen::Vector3d& v = s.vel_gcrs_m_s;
    const double rn = r.norm();
    if (!r.allFinite() || !v.allFinite() || rn < EARTH_RADIUS_M * 0.9) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    "orbit state: position inside the Earth or not finite");
    }
    const Eigen::Vector3d h = r.cross(v);
    if (h.norm() < 1e-6 * rn * v.norm()) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    "orbit state: zero angular momentum (radial motion)");
    }
    const Eigen::Vector3d ecc = v.cross(h) / EARTH_MU_M3_S2 - r / rn;
    const double e = ecc.norm();
    const double energy = 0.5 * v.squaredNorm() - EARTH_MU_M3_S2 / rn;
    if (!(e < 1.0) || energy >= 0.0) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    "orbit state: not an ellipse (e = " + std::to_string(e) + ")");
    }
    KeplerElements el;
    el.semiMajorAxis_m = -EARTH_MU_M3_S2 / (2.0 * energy);
    el.eccentricity = e;
    el.inclination_rad = std::acos(std::clamp(h.z() / h.norm(), -1.0, 1.0));
    Eigen::Vector3d node = Eigen::Vector3d::UnitZ().cross(h);
    const bool equatorial = node.norm() < 1e-12 * h.norm();
    if (equatorial) {
        node = Eigen::Vector3d::UnitX();
        el.raan_rad = 0.0;
    } else {
        node.normalize();
        el.raan_rad = wrap2pi(std::atan2(node.y(), node.x()));
    }
    const Eigen::Vector3d hhat = h.normalized();
    // Angles measured in the orbit plane from the node line.
    auto planeAngle = [&](const Eigen::Vector3d& u) {
        return wrap2pi(std::atan2(hhat.dot(node.cross(u)), node.dot(u)));
    };
    const double u = planeAngle(r);  // argument of latitude
    double nu = 0.0;
    if (e < 1e-10) {
        el.argPerigee_rad = 0.0;
        nu = u;
    } else {
        el.argPerigee_rad = planeAngle(ecc);
        nu = wrap2pi(u - el.argPerigee_rad);
    }
    const double E = 2.0 * std::atan2(std::sqrt(1.0 - e) * std::sin(nu / 2.0),
                                      std::sqrt(1.0 + e) * std::cos(nu / 2.0));
    el.meanAnomaly_rad = wrap2pi(E - e * std::sin(E));
    return el;
}

KeplerJ2Orbit::KeplerJ2Orbit(const KeplerElements& el, double epoch_unix_s, bool withJ2) noexcept
    : m_el(el), m_epoch_unix_s(epoch_unix_s), m_rates(j2Rates(el, withJ2)) {}

double KeplerJ2Orbit::period_s() const noexcept {
    const double a = m_el.semiMajorAxis_m;
    return TWO_PI * std::sqrt(a * a * a / EARTH_MU_M3_S2);
}

OrbitState KeplerJ2Orbit::at(double t_unix_s) const noexcept {
    const double dt = t_unix_s - m_epoch_unix_s;
    const double e = m_el.eccentricity;
    const double a = m_el.semiMajorAxis_m;
    const double M = wrap2pi(m_el.meanAnomaly_rad + m_rates.meanAnomaly_rad_s * dt);
    const double raan = m_el.raan_rad + m_rates.raan_rad_s * dt;
    const double argp = m_el.argPerigee_rad + m_rates.argPerigee_rad_s * dt;
    double E = e < 0.8 ? M : 3.14159265358979323846;
    for (int i = 0; i < 30; ++i) {
        const double f = E - e * std::sin(E) - M;
        const double d = f / (1.0 - e * std::cos(E));
        E -= d;
        if (std::abs(d) < 1e-14) {
            break;
        }
    }
    const double cE = std::cos(E);
    const double sE = std::sin(E);
    const double sq = std::sqrt(1.0 - e * e);
    const double r = a * (1.0 - e * cE);
    // Perifocal position and velocity from the eccentric anomaly.
    const Eigen::Vector3d pPf(a * (cE - e), a * sq * sE, 0.0);
    const double k = std::sqrt(EARTH_MU_M3_S2 * a) / r;
    const Eigen::Vector3d vPf(-k * sE, k * sq * cE, 0.0);
    const Eigen::Matrix3d q = perifocalToGcrs(raan, m_el.inclination_rad, argp);
    return OrbitState{q * pPf, q * vPf};
}

}  // namespace magcal::sim
