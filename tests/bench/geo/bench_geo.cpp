// Benchmarks for lib/geo and lib/core/time. Run with tools/bench.sh geo (Release, 5 repetitions).
//
// Baseline: one bare GeographicLib MagneticModel evaluation (wmm2025 from data/wmm/) in the same
// program, so the ratio "cached transform / WMM" needs no second machine or run.
#include <array>
#include <cmath>
#include <cstddef>
#include <string>

#include <benchmark/benchmark.h>
#include <erfa.h>
#include <GeographicLib/MagneticModel.hpp>

#include "core/time.hpp"
#include "geo/geodetic.hpp"
#include "geo/transformer.hpp"

namespace {

using magcal::geo::FrameTransformer;
using magcal::geo::PositionFrame;
using magcal::geo::PosVel;

constexpr double T0 = 1797206400.0;  // 2026-12-14T00:00:00Z
constexpr std::size_t N_POINTS = 256;
// Sample times wrap after this span so that long runs never leave ERFA's leap table (which ends
// 2027-01-01, 18 days after T0) and start failing fast.
constexpr double WRAP_S = 1.0e6;

double wrapped(double dt) {
    return T0 + std::fmod(dt, WRAP_S);
}

// Every benchmarked call must succeed, or the timing measures the error path.
template <typename R>
void check(benchmark::State& state, const R& r) {
    if (!r) {
        state.SkipWithError("a call failed: the timing would measure the error path");
    }
}

// Points on a 6878 km circle, varied so the compiler cannot hoist anything.
const std::array<Eigen::Vector3d, N_POINTS>& leoPoints() {
    static const auto pts = [] {
        std::array<Eigen::Vector3d, N_POINTS> p{};
        for (std::size_t i = 0; i < N_POINTS; ++i) {
            const double u = 0.1 * static_cast<double>(i);
            p[i] = 6878e3 * Eigen::Vector3d(std::cos(u), 0.62 * std::sin(u), 0.78 * std::sin(u));
        }
        return p;
    }();
    return pts;
}

void BM_WmmBareGeographicLib(benchmark::State& state) {
    const GeographicLib::MagneticModel wmm("wmm2025", std::string(MAGCAL_SOURCE_DIR) + "/data/wmm");
    std::size_t i = 0;
    double bx = 0.0;
    double by = 0.0;
    double bz = 0.0;
    for (auto _ : state) {
        const double lat = -80.0 + 0.6 * static_cast<double>(i % N_POINTS);
        const double lon = -180.0 + 1.4 * static_cast<double>(i % N_POINTS);
        wmm(2026.95, lat, lon, 400e3, bx, by, bz);
        benchmark::DoNotOptimize(bx);
        benchmark::DoNotOptimize(by);
        benchmark::DoNotOptimize(bz);
        ++i;
    }
}
BENCHMARK(BM_WmmBareGeographicLib);

void BM_GcrsToItrsExact(benchmark::State& state) {
    const auto& pts = leoPoints();
    std::size_t i = 0;
    for (auto _ : state) {
        auto r = magcal::geo::toItrsExact(PositionFrame::GCRS, wrapped(static_cast<double>(i)),
                                          pts[i % N_POINTS]);
        check(state, r);
        benchmark::DoNotOptimize(r);
        ++i;
    }
}
BENCHMARK(BM_GcrsToItrsExact);

void BM_EraC2t06aOnly(benchmark::State& state) {
    double rc2t[3][3];
    std::size_t i = 0;
    for (auto _ : state) {
        const double d = 1e-5 * static_cast<double>(i % 1000);
        eraC2t06a(2461388.5, 0.0008 + d, 2461388.5, d, 0.0, 0.0, rc2t);
        benchmark::DoNotOptimize(rc2t);
        ++i;
    }
}
BENCHMARK(BM_EraC2t06aOnly);

// One cache refresh, every 60 s of sample time: interpolated X, Y, s + eraC2ixys + polar
// motion, with the hourly anchor evaluations (eraXys06a) amortised over the 60 refreshes.
void BM_CacheRefreshAnchored(benchmark::State& state) {
    FrameTransformer sut;
    std::size_t i = 0;
    for (auto _ : state) {
        auto r = sut.refresh(wrapped(60.0 * static_cast<double>(i)));
        check(state, r);
        benchmark::DoNotOptimize(r);
        ++i;
    }
}
BENCHMARK(BM_CacheRefreshAnchored);

// One cache refresh with anchoring off: a full eraC2i06a each time.
void BM_CacheRefreshDirect(benchmark::State& state) {
    magcal::geo::FrameConfig cfg;
    cfg.anchorInterval_s = 0.0;
    auto sut = FrameTransformer::create(cfg).value();
    std::size_t i = 0;
    for (auto _ : state) {
        auto r = sut.refresh(wrapped(60.0 * static_cast<double>(i)));
        check(state, r);
        benchmark::DoNotOptimize(r);
        ++i;
    }
}
BENCHMARK(BM_CacheRefreshDirect);

// Per-sample cost with a fresh cache (no refresh inside the timed loop): time advances 1 ms
// per call and the cache is re-primed outside the timing once a minute.
void BM_GcrsToItrsCachedSteadyState(benchmark::State& state) {
    FrameTransformer sut;
    const auto& pts = leoPoints();
    std::size_t i = 0;
    double t = T0;
    (void)sut.refresh(t);
    for (auto _ : state) {
        auto r = sut.toItrs(PositionFrame::GCRS, t, pts[i % N_POINTS]);
        check(state, r);
        benchmark::DoNotOptimize(r);
        ++i;
        t += 1e-3;
        if (t - sut.cacheEpoch_unix_s() > 59.0) {
            state.PauseTiming();
            (void)sut.refresh(t);
            state.ResumeTiming();
        }
    }
}
BENCHMARK(BM_GcrsToItrsCachedSteadyState);

// The whole cached transform including its refreshes, amortised, at a given sample rate [Hz]
// with the default 60 s refresh interval: what the daemon pays per sample on average.
void BM_GcrsToItrsCachedAmortised(benchmark::State& state) {
    FrameTransformer sut;
    const auto& pts = leoPoints();
    const double dt = 1.0 / static_cast<double>(state.range(0));
    std::size_t i = 0;
    for (auto _ : state) {
        auto r = sut.toItrs(PositionFrame::GCRS, wrapped(dt * static_cast<double>(i)),
                            pts[i % N_POINTS]);
        check(state, r);
        benchmark::DoNotOptimize(r);
        ++i;
    }
    state.counters["refreshes"] = static_cast<double>(sut.refreshCount());
}
BENCHMARK(BM_GcrsToItrsCachedAmortised)->Arg(1)->Arg(10)->Arg(75);

void BM_GcrsToItrsCachedPosVel(benchmark::State& state) {
    FrameTransformer sut;
    const auto& pts = leoPoints();
    std::size_t i = 0;
    double t = T0;
    (void)sut.refresh(t);
    const Eigen::Vector3d v(-4.7e3, 0.8e3, 5.5e3);
    for (auto _ : state) {
        auto r = sut.toItrs(PositionFrame::GCRS, t, PosVel{pts[i % N_POINTS], v});
        check(state, r);
        benchmark::DoNotOptimize(r);
        ++i;
        t += 1e-3;
        if (t - sut.cacheEpoch_unix_s() > 59.0) {
            state.PauseTiming();
            (void)sut.refresh(t);
            state.ResumeTiming();
        }
    }
}
BENCHMARK(BM_GcrsToItrsCachedPosVel);

void BM_TemeToItrs(benchmark::State& state) {
    FrameTransformer sut;
    const auto& pts = leoPoints();
    std::size_t i = 0;
    for (auto _ : state) {
        auto r =
            sut.toItrs(PositionFrame::TEME, T0 + 1e-3 * static_cast<double>(i), pts[i % N_POINTS]);
        benchmark::DoNotOptimize(r);
        ++i;
    }
}
BENCHMARK(BM_TemeToItrs);

void BM_ItrsToGeodetic(benchmark::State& state) {
    const auto& pts = leoPoints();
    std::size_t i = 0;
    for (auto _ : state) {
        auto r = magcal::geo::itrsToGeodetic(pts[i % N_POINTS]);
        check(state, r);
        benchmark::DoNotOptimize(r);
        ++i;
    }
}
BENCHMARK(BM_ItrsToGeodetic);

void BM_GeodeticToItrs(benchmark::State& state) {
    std::size_t i = 0;
    for (auto _ : state) {
        const double k = static_cast<double>(i % N_POINTS);
        auto r = magcal::geo::geodeticToItrs({-80.0 + 0.6 * k, -180.0 + 1.4 * k, 400e3});
        check(state, r);
        benchmark::DoNotOptimize(r);
        ++i;
    }
}
BENCHMARK(BM_GeodeticToItrs);

// What the daemon calls per sample: GCRS position straight to a geodetic point (cached).
void BM_GcrsToGeodeticCached(benchmark::State& state) {
    FrameTransformer sut;
    const auto& pts = leoPoints();
    std::size_t i = 0;
    double t = T0;
    (void)sut.refresh(t);
    for (auto _ : state) {
        auto r = sut.toGeodetic(PositionFrame::GCRS, t, pts[i % N_POINTS]);
        check(state, r);
        benchmark::DoNotOptimize(r);
        ++i;
        t += 1e-3;
        if (t - sut.cacheEpoch_unix_s() > 59.0) {
            state.PauseTiming();
            (void)sut.refresh(t);
            state.ResumeTiming();
        }
    }
}
BENCHMARK(BM_GcrsToGeodeticCached);

void BM_DecimalYear(benchmark::State& state) {
    std::size_t i = 0;
    for (auto _ : state) {
        auto y = magcal::time::decimalYear(wrapped(0.1 * static_cast<double>(i)));
        check(state, y);
        benchmark::DoNotOptimize(y);
        ++i;
    }
}
BENCHMARK(BM_DecimalYear);

void BM_UtcToTt(benchmark::State& state) {
    std::size_t i = 0;
    for (auto _ : state) {
        auto tt = magcal::time::utcToTt(wrapped(0.1 * static_cast<double>(i)));
        check(state, tt);
        benchmark::DoNotOptimize(tt);
        ++i;
    }
}
BENCHMARK(BM_UtcToTt);

}  // namespace

BENCHMARK_MAIN();
