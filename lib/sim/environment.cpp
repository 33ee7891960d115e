// SPDX-License-Identifier: MIT
#include "sim/environment.hpp"

#include <algorithm>
#include <cmath>

#include "sim/orbit.hpp"

namespace magcal::sim {

namespace {
constexpr double PI = 3.14159265358979323846;
constexpr double DEG = PI / 180.0;
}  // namespace

bool inCylindricalShadow(const Eigen::Vector3d& pos_gcrs_m,
                         const Eigen::Vector3d& sun_gcrs_m) noexcept {
    const Eigen::Vector3d s = sun_gcrs_m.normalized();
    const double along = pos_gcrs_m.dot(s);
    if (along >= 0.0) {
        return false;
    }
    return (pos_gcrs_m - along * s).norm() < EARTH_RADIUS_M;
}

Eigen::Vector3d geomagneticNorthItrs(double poleLat_deg, double poleLon_deg) noexcept {
    const double la = poleLat_deg * DEG;
    const double lo = poleLon_deg * DEG;
    return Eigen::Vector3d(std::cos(la) * std::cos(lo), std::cos(la) * std::sin(lo), std::sin(la));
}

Eigen::Vector3d dipoleFieldItrs_nT(const Eigen::Vector3d& pos_itrs_m,
                                   const Eigen::Vector3d& north_itrs, double b0_nT) noexcept {
    const double r = pos_itrs_m.norm();
    const Eigen::Vector3d rh = pos_itrs_m / r;
    const Eigen::Vector3d m = -north_itrs;
    const double k = b0_nT * std::pow(EARTH_RADIUS_M / r, 3);
    return k * (3.0 * m.dot(rh) * rh - m);
}

DstSeries::DstSeries(double quiet_nT, std::vector<std::pair<double, double>> knots_h_nT)
    : m_quiet_nT(quiet_nT), m_knots(std::move(knots_h_nT)) {
    std::sort(m_knots.begin(), m_knots.end());
}

double DstSeries::at(double dt_s) const noexcept {
    if (m_knots.empty()) {
        return m_quiet_nT;
    }
    const double h = dt_s / 3600.0;
    if (h <= m_knots.front().first) {
        return m_knots.front().second;
    }
    if (h >= m_knots.back().first) {
        return m_knots.back().second;
    }
    const auto it =
        std::upper_bound(m_knots.begin(), m_knots.end(), h,
                         [](double v, const std::pair<double, double>& k) { return v < k.first; });
    const auto& b = *it;
    const auto& a = *(it - 1);
    const double f = (h - a.first) / (b.first - a.first);
    return a.second + f * (b.second - a.second);
}

double auroralWeight(double absMlat_deg, double min_deg, double max_deg, double edge_deg) noexcept {
    if (absMlat_deg >= min_deg && absMlat_deg <= max_deg) {
        return 1.0;
    }
    const double d = absMlat_deg < min_deg ? min_deg - absMlat_deg : absMlat_deg - max_deg;
    if (edge_deg <= 0.0 || d >= edge_deg) {
        return 0.0;
    }
    const double c = std::cos(0.5 * PI * d / edge_deg);
    return c * c;
}

}  // namespace magcal::sim
