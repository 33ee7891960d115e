/// @file bench_field.cpp
/// @brief Cost of the reference field: bare GeographicLib against the wrapper (same work: field,
/// rates and H/F/I/D), the wrapper's extra parts, and the whole GCRS → |B_ref| step.

#include <benchmark/benchmark.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <vector>

#include <GeographicLib/MagneticModel.hpp>

#include "core/time.hpp"
#include "field/model_catalogue.hpp"
#include "geo/geodetic.hpp"
#include "geo/transformer.hpp"

namespace {

using magcal::field::FieldQuery;
using magcal::field::FieldSample;

const std::string DATA_DIR = std::string(MAGCAL_SOURCE_DIR) + "/data/wmm";
constexpr std::size_t POINTS = 256;

/// LEO-like points spread over the globe and over 2026, the same for every benchmark.
std::vector<FieldQuery> points() {
    std::vector<FieldQuery> q;
    for (std::size_t i = 0; i < POINTS; ++i) {
        const double k = static_cast<double>(i);
        q.push_back({2026.0 + k / POINTS,
                     {-85.0 + std::fmod(k * 37.0, 170.0), -180.0 + std::fmod(k * 61.0, 360.0),
                      300e3 + std::fmod(k * 7919.0, 400e3)}});
    }
    return q;
}

magcal::field::ReferenceField load(const char* name) {
    auto m = magcal::field::ReferenceField::load(DATA_DIR, name);
    if (!m) {
        std::abort();
    }
    return std::move(*m);
}

void BM_GeographicLibBare_FieldOnly(benchmark::State& state) {
    const GeographicLib::MagneticModel model("wmm2025", DATA_DIR);
    const auto q = points();
    std::size_t i = 0;
    for (auto _ : state) {
        const auto& p = q[i++ % POINTS];
        double bx = 0, by = 0, bz = 0;
        model(p.t_year, p.point.lat_deg, p.point.lon_deg, p.point.alt_m, bx, by, bz);
        benchmark::DoNotOptimize(bx + by + bz);
    }
}
BENCHMARK(BM_GeographicLibBare_FieldOnly);

/// What the wrapper computes, done by hand on GeographicLib: field + rates + components.
void BM_GeographicLibBare_FieldRatesComponents(benchmark::State& state) {
    const GeographicLib::MagneticModel model("wmm2025", DATA_DIR);
    const auto q = points();
    std::size_t i = 0;
    for (auto _ : state) {
        const auto& p = q[i++ % POINTS];
        double bx = 0, by = 0, bz = 0, bxt = 0, byt = 0, bzt = 0;
        model(p.t_year, p.point.lat_deg, p.point.lon_deg, p.point.alt_m, bx, by, bz, bxt, byt, bzt);
        double h = 0, f = 0, d = 0, inc = 0, ht = 0, ft = 0, dt = 0, it = 0;
        GeographicLib::MagneticModel::FieldComponents(bx, by, bz, bxt, byt, bzt, h, f, d, inc, ht,
                                                      ft, dt, it);
        benchmark::DoNotOptimize(f + h + d + inc + ht + ft + dt + it);
    }
}
BENCHMARK(BM_GeographicLibBare_FieldRatesComponents);

/// The wrapper: the same, plus validity checks, NED, the ITRS rotation and sigma.
void BM_ReferenceField_At(benchmark::State& state) {
    const auto model = load("wmm2025");
    const auto q = points();
    std::size_t i = 0;
    FieldSample s;
    for (auto _ : state) {
        const auto st = model.at(q[i++ % POINTS], s);
        benchmark::DoNotOptimize(st);
        benchmark::DoNotOptimize(s.F_nT);
    }
}
BENCHMARK(BM_ReferenceField_At);

/// Only what the wrapper adds to GeographicLib: the validity checks and the NED → ITRS rotation
/// of field and SV (a direct figure for the overhead, robust to noise on a loaded machine).
void BM_WrapperOverheadOnly(benchmark::State& state) {
    const auto model = load("wmm2025");
    const auto q = points();
    std::size_t i = 0;
    for (auto _ : state) {
        const auto& p = q[i++ % POINTS];
        std::uint8_t w = 0;
        const auto st = model.check(p, {}, w);
        const Eigen::Matrix3d dcm = magcal::geo::dcmItrsNed(p.point);
        const Eigen::Vector3d b = dcm * Eigen::Vector3d(p.t_year, p.point.lat_deg, 1.0);
        const Eigen::Vector3d sv = dcm * Eigen::Vector3d(1.0, p.point.lon_deg, 2.0);
        benchmark::DoNotOptimize(st);
        benchmark::DoNotOptimize(b);
        benchmark::DoNotOptimize(sv);
    }
}
BENCHMARK(BM_WrapperOverheadOnly);

/// ModelSet "auto": adds the choice of the model by date.
void BM_ModelSetAuto_At(benchmark::State& state) {
    auto set = magcal::field::ModelSet::load("auto", std::vector<std::filesystem::path>{DATA_DIR});
    if (!set) {
        std::abort();
    }
    const auto q = points();
    std::size_t i = 0;
    FieldSample s;
    for (auto _ : state) {
        const auto st = set->at(q[i++ % POINTS], s);
        benchmark::DoNotOptimize(st);
        benchmark::DoNotOptimize(s.F_nT);
    }
}
BENCHMARK(BM_ModelSetAuto_At);

/// The degree-133 high-resolution model, for scale.
void BM_ReferenceField_At_Wmmhr2025(benchmark::State& state) {
    const auto model = load("wmmhr2025");
    const auto q = points();
    std::size_t i = 0;
    FieldSample s;
    for (auto _ : state) {
        const auto st = model.at(q[i++ % POINTS], s);
        benchmark::DoNotOptimize(st);
        benchmark::DoNotOptimize(s.F_nT);
    }
}
BENCHMARK(BM_ReferenceField_At_Wmmhr2025);

/// The whole per-sample step of the daemon: GCRS position at t → ITRS (cached transformer) →
/// geodetic → decimal year → ModelSet (auto) → |B_ref| and sigma. Samples 0.1 s apart along a
/// 400 km circular orbit, so the precession-nutation cache refreshes once a minute as in flight.
void BM_GcrsPositionToBref(benchmark::State& state) {
    auto set = magcal::field::ModelSet::load("auto", std::vector<std::filesystem::path>{DATA_DIR});
    if (!set) {
        std::abort();
    }
    magcal::geo::FrameTransformer frames;
    const double t0 = 1797206400.0;  // 2026-12-14T00:00:00Z
    const double r = 6778137.0, w = 2.0 * 3.14159265358979 / 5553.6, inc = 0.9;
    double k = 0.0;
    FieldSample s;
    for (auto _ : state) {
        const double t = t0 + 0.1 * k;
        const double a = w * 0.1 * k;
        k += 1.0;
        const Eigen::Vector3d pos(r * std::cos(a), r * std::sin(a) * std::cos(inc),
                                  r * std::sin(a) * std::sin(inc));
        const auto p = frames.toGeodetic(magcal::geo::PositionFrame::GCRS, t, pos);
        const auto year = magcal::time::decimalYear(t);
        if (!p || !year) {
            state.SkipWithError("frame or time fault");
            break;
        }
        const auto st = set->at(FieldQuery{*year, *p}, s);
        benchmark::DoNotOptimize(st);
        benchmark::DoNotOptimize(s.F_nT);
    }
}
BENCHMARK(BM_GcrsPositionToBref);

}  // namespace

BENCHMARK_MAIN();
