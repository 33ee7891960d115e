// Change detection: the threshold derived from the false-alarm rate (Siegmund's approximation)
// checked by Monte-Carlo, no more false alarms over 100 unchanged orbits than the rate allows,
// and a +1500 nT offset step detected within 0.25 orbit, tumbling or at a fixed attitude.
#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "calib/calib.hpp"
#include "calib/change_detector.hpp"
#include "synthetic.hpp"

namespace magcal::calib {
namespace {

constexpr double ORBIT_S = 5677.0;  // 500 km LEO period

TEST(ChangeDetector, ThresholdInvertsSiegmundsRunLength) {
    for (double k : {0.1, 0.5, 0.84, 2.0}) {
        for (double arl : {50.0, 1e3, 1e5}) {
            const double h = ChangeDetector::thresholdForArl(arl, k);
            EXPECT_GT(h, 0.0);
            EXPECT_NEAR(ChangeDetector::siegmundArl(h, k), arl, 1e-6 * arl) << k << " " << arl;
        }
    }
    // Larger thresholds give longer run lengths.
    EXPECT_LT(ChangeDetector::siegmundArl(3.0, 0.5), ChangeDetector::siegmundArl(4.0, 0.5));
}

TEST(ChangeDetector, SiegmundRunLengthMatchesMonteCarlo) {
    // One-sided CUSUM on N(0,1) increments, k = 0.5, h for ARL₀ = 300: the simulated mean run
    // length over 3000 runs (standard error ≈ 2 %) within 10 % of the design.
    const double k = 0.5;
    const double h = ChangeDetector::thresholdForArl(300.0, k);
    std::mt19937_64 rng(77);
    std::normal_distribution<double> n01(0.0, 1.0);
    double total = 0.0;
    const int runs = 3000;
    for (int r = 0; r < runs; ++r) {
        double c = 0.0;
        long n = 0;
        do {
            c = std::max(0.0, c + n01(rng) - k);
            ++n;
        } while (c <= h);
        total += static_cast<double>(n);
    }
    const double arl = total / runs;
    RecordProperty("mc_arl", std::to_string(arl));
    EXPECT_NEAR(arl, 300.0, 30.0) << "h = " << h;
}

/// Alarms of a detector designed for one false alarm per 100 blocks of 30 samples, over 10⁵
/// blocks of white N(0, σ) residuals: ≈ 1000 expected (Poisson σ ≈ 32).
struct Alarms {
    int total{0}, spread{0};
};
Alarms whiteNoiseAlarms(double meanShift_sigma, std::uint64_t seed) {
    ChangeDetectorConfig cfg;
    cfg.sampleInterval_s = 1.0;
    cfg.blockSamples = 30;
    cfg.falseAlarmInterval_s = 100.0 * 30.0;
    cfg.meanShift_sigma = meanShift_sigma;
    ChangeDetector det(cfg);
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> n01(0.0, 1.0);
    Alarms a;
    for (long i = 0; i < 3000000; ++i) {
        if (const ChangeEvent ev = det.update(40.0 * n01(rng), 40.0, static_cast<double>(i))) {
            ++a.total;
            a.spread += ev.kind == ChangeKind::SPREAD_UP ? 1 : 0;
        }
    }
    return a;
}

TEST(ChangeDetector, FalseAlarmRateOfTheWholeDetectorMatchesTheDesign) {
    // Siegmund's approximation and the Wilson–Hilferty transform together must hold the count
    // within 20 % of the design, with the spread test alone (the default) and with the mean
    // tests on (then each of the three CUSUMs takes a third of the budget).
    const Alarms spreadOnly = whiteNoiseAlarms(0.0, 99);
    RecordProperty("alarms_spread_only", std::to_string(spreadOnly.total));
    EXPECT_GT(spreadOnly.total, 800) << "thresholds too high for the rate";
    EXPECT_LT(spreadOnly.total, 1200) << "thresholds too low for the rate";
    EXPECT_EQ(spreadOnly.spread, spreadOnly.total);
    const Alarms all = whiteNoiseAlarms(0.25, 98);
    RecordProperty("alarms_with_mean_tests", std::to_string(all.total));
    EXPECT_GT(all.total, 800);
    EXPECT_LT(all.total, 1200);
    EXPECT_GT(all.spread, all.total / 6) << all.spread << " of " << all.total;
    EXPECT_LT(all.spread, all.total / 2) << all.spread << " of " << all.total;
}

/// Residuals (|B_C| − |B_ref|)/σ_r of synthetic tumbling data with the calibration `active`;
/// from sample `stepAt` on, the raw field has `step` added (a magnetised part).
struct Stream {
    std::vector<double> r, sigma, t;
};
Stream residualStream(std::size_t n, std::size_t stepAt, const Eigen::Vector3d& step,
                      double refSigma_nT, double spread, std::uint64_t seed) {
    const ModelSpec spec{ModelKind::SYM, 0};
    const CalibrationParams truth = test::standardTruth(spec);
    test::SynthConfig cfg;
    cfg.n = n;
    cfg.refSigma_nT = refSigma_nT;
    cfg.degenerateSpread = spread;
    std::mt19937_64 rng(seed);
    std::vector<Observation> data = test::synthesize(truth, cfg, rng);
    Stream s;
    Linearisation lin;
    for (std::size_t i = 0; i < data.size(); ++i) {
        Observation& o = data[i];
        if (i >= stepAt) {
            for (int a = 0; a < 3; ++a) {
                o.field_S_nT[static_cast<std::size_t>(a)] += step(a);
            }
        }
        linearise(spec, truth, o, lin);
        s.r.push_back(lin.residual_nT);
        s.sigma.push_back(std::sqrt(lin.variance_nT2));
        s.t.push_back(o.t_unix_s);
    }
    return s;
}

ChangeDetectorConfig hundredOrbits() {
    ChangeDetectorConfig cfg;
    cfg.sampleInterval_s = 1.0;
    cfg.falseAlarmInterval_s = 100.0 * ORBIT_S;
    return cfg;
}

TEST(ChangeDetector, NoMoreFalseAlarmsOver100UnchangedOrbitsThanTheRateAllows) {
    // One per 100 orbits configured: over 100 orbits at 1 Hz (567 700 samples) the expected
    // count is 1; more than 2 would exceed what the rate allows (P(N > 2) = 8 % for Poisson(1),
    // and a fixed seed makes the result deterministic).
    const auto n = static_cast<std::size_t>(100.0 * ORBIT_S);
    const Stream s = residualStream(n, n, Eigen::Vector3d::Zero(), 100.0, 0.0, 2024);
    ChangeDetector det(hundredOrbits());
    int alarms = 0;
    for (std::size_t i = 0; i < n; ++i) {
        alarms += det.update(s.r[i], s.sigma[i], s.t[i]) ? 1 : 0;
    }
    RecordProperty("false_alarms_100_orbits", std::to_string(alarms));
    EXPECT_LE(alarms, 2);
}

struct StepCase {
    double step_nT;
    double spread;  ///< 0: tumbling; > 0: nearly fixed attitude (field along x)
    const char* name;
};
class StepDetection : public ::testing::TestWithParam<StepCase> {};

TEST_P(StepDetection, DetectedWithinAQuarterOrbit) {
    const StepCase c = GetParam();
    const auto stepAt = static_cast<std::size_t>(8.0 * ORBIT_S);
    const auto n = static_cast<std::size_t>(10.0 * ORBIT_S);
    const Stream s =
        residualStream(n, stepAt, Eigen::Vector3d(c.step_nT, 0.0, 0.0), 100.0, c.spread, 31);
    ChangeDetector det(hundredOrbits());
    std::vector<ChangeEvent> events;
    for (std::size_t i = 0; i < n; ++i) {
        if (ChangeEvent ev = det.update(s.r[i], s.sigma[i], s.t[i])) {
            events.push_back(ev);
            if (s.t[i] >= s.t[stepAt]) {
                break;
            }
        }
    }
    ASSERT_FALSE(events.empty()) << "no detection";
    const ChangeEvent& last = events.back();
    const double delay_s = last.t_unix_s - s.t[stepAt];
    RecordProperty("delay_s", std::to_string(delay_s));
    EXPECT_GE(delay_s, 0.0) << "alarm before the step";
    EXPECT_LE(delay_s, 0.25 * ORBIT_S) << c.name;
    // The onset estimate is near the step (within the delay).
    EXPECT_NEAR(last.onset_unix_s, s.t[stepAt], std::max(delay_s, 60.0)) << c.name;
    // At most one false alarm before the step (8 orbits at one per 100 orbits).
    EXPECT_LE(events.size(), 2U);
}

INSTANTIATE_TEST_SUITE_P(Steps, StepDetection,
                         ::testing::Values(StepCase{1500.0, 0.0, "tumbling_1500nT"},
                                           StepCase{1500.0, 0.05, "fixed_attitude_1500nT"},
                                           StepCase{150.0, 0.0, "tumbling_150nT"},
                                           StepCase{150.0, 0.05, "fixed_attitude_150nT"}),
                         [](const ::testing::TestParamInfo<StepCase>& i) {
                             return std::string(i.param.name);
                         });

TEST(ChangeDetector, IgnoresBadInputAndKindNamesTheDirection) {
    ChangeDetectorConfig cfg;
    cfg.blockSamples = 10;
    // By default only the spread test runs: a constant offset raises Σu² and it alarms.
    ChangeDetector spreadOnly(cfg);
    EXPECT_FALSE(spreadOnly.meanTestsOn());
    ChangeEvent first;
    for (int i = 0; i < 10000 && !first; ++i) {
        first = spreadOnly.update(3.0, 1.0, static_cast<double>(i));
    }
    EXPECT_EQ(first.kind, ChangeKind::SPREAD_UP);
    cfg.meanShift_sigma = 0.25;
    ChangeDetector det(cfg);
    EXPECT_TRUE(det.meanTestsOn());
    EXPECT_FALSE(det.update(std::nan(""), 1.0, 0.0));
    EXPECT_FALSE(det.update(1.0, 0.0, 0.0));
    EXPECT_FALSE(det.update(1.0, -1.0, 0.0));
    EXPECT_EQ(det.cusumUp(), 0.0);
    // A constant +3σ offset seen from a fixed attitude: a mean-up alarm.
    ChangeEvent ev;
    for (int i = 0; i < 10000 && !ev; ++i) {
        ev = det.update(3.0, 1.0, static_cast<double>(i));
    }
    EXPECT_EQ(ev.kind, ChangeKind::MEAN_UP);
    EXPECT_GT(ev.statistic, ev.threshold);
    EXPECT_STREQ(toString(ev.kind), "mean-up");
    // After an alarm the statistics restart.
    EXPECT_EQ(det.cusumUp(), 0.0);
    ChangeEvent down;
    for (int i = 0; i < 10000 && !down; ++i) {
        down = det.update(-3.0, 1.0, static_cast<double>(i));
    }
    EXPECT_EQ(down.kind, ChangeKind::MEAN_DOWN);
}

}  // namespace
}  // namespace magcal::calib
