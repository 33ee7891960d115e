// SPDX-License-Identifier: MIT
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include <Eigen/Geometry>

#include "geo/transformer.hpp"
#include "sim/environment.hpp"
#include "sim/orbit.hpp"
#include "sim/scenario.hpp"
#include "sim/simulator.hpp"

namespace {

using namespace magcal::sim;
constexpr double DEG = 3.14159265358979323846 / 180.0;

/// A small scenario: dipole truth, so no model files are needed.
std::string scenarioText(const std::string& extra = "", const std::string& attitude = "") {
    return "[scenario]\n"
           "name = \"t\"\n"
           "epoch = \"2026-06-01T00:00:00Z\"\n"
           "orbits = 1\n"
           "sample_interval_s = 10.0\n"
           "[orbit]\n"
           "altitude_km = 500.0\n"
           "inclination_deg = 97.4\n"
           "[field]\n"
           "truth_model = \"dipole\"\n" +
           (attitude.empty() ? std::string() : "[attitude]\n" + attitude) + extra;
}

Scenario parse(const std::string& text) {
    auto sc = parseScenario(text, "test.toml");
    EXPECT_TRUE(sc) << (sc ? "" : sc.error().message);
    return sc ? *sc : Scenario{};
}

struct SimRun {
    DipoleField field{80.8, -72.6, 29733.0};
    std::vector<SimSample> samples;
    TruthParams truth;
};

SimRun simulate(const Scenario& sc, std::uint64_t seed = 1, std::size_t maxSamples = 1u << 30) {
    SimRun run;
    std::mt19937_64 rng(seed);
    auto sim = Simulator::create(sc, run.field, nullptr, rng);
    EXPECT_TRUE(sim) << (sim ? "" : sim.error().message);
    if (!sim) {
        return run;
    }
    run.truth = sim->truth();
    SimSample s;
    while (run.samples.size() < maxSamples) {
        const SimStatus st = sim->next(s);
        if (st == SimStatus::END) {
            break;
        }
        EXPECT_EQ(st, SimStatus::OK);
        if (st != SimStatus::OK) {
            break;
        }
        run.samples.push_back(s);
    }
    return run;
}

void expectParseError(const std::string& text, const std::string& needle) {
    auto sc = parseScenario(text, "test.toml");
    ASSERT_FALSE(sc) << "accepted: " << text;
    EXPECT_NE(sc.error().message.find(needle), std::string::npos)
        << "message: " << sc.error().message;
}

// --- orbit -----------------------------------------------------------------------------------

TEST(Orbit, PeriodAndRadiusOfA500kmOrbit) {
    KeplerElements el;
    el.semiMajorAxis_m = EARTH_RADIUS_M + 500e3;
    el.eccentricity = 0.01;
    el.inclination_rad = 97.4 * DEG;
    const KeplerJ2Orbit orbit(el, 0.0, true);
    EXPECT_NEAR(orbit.period_s(), 5676.98, 0.5);  // 2π·sqrt(a³/μ)
    double rmin = 1e30;
    double rmax = 0;
    for (int k = 0; k < 600; ++k) {
        const double r = orbit.at(k * 10.0).pos_gcrs_m.norm();
        rmin = std::min(rmin, r);
        rmax = std::max(rmax, r);
    }
    EXPECT_NEAR(rmin, el.semiMajorAxis_m * 0.99, 2e3);
    EXPECT_NEAR(rmax, el.semiMajorAxis_m * 1.01, 2e3);
    // Energy: v² = μ(2/r − 1/a) (vis-viva) at any time.
    const OrbitState s = orbit.at(1234.5);
    const double r = s.pos_gcrs_m.norm();
    EXPECT_NEAR(s.vel_gcrs_m_s.squaredNorm(), EARTH_MU_M3_S2 * (2.0 / r - 1.0 / el.semiMajorAxis_m),
                1e-6 * 5.8e7);
}

TEST(Orbit, SunSynchronousRaanDriftIsOneRevolutionPerYear) {
    KeplerElements el;
    el.semiMajorAxis_m = EARTH_RADIUS_M + 500e3;
    el.inclination_rad = 97.4 * DEG;
    const double rate_deg_day = j2Rates(el, true).raan_rad_s / DEG * 86400.0;
    EXPECT_NEAR(rate_deg_day, 0.9856, 0.01);
    auto inc = sunSynchronousInclination(el.semiMajorAxis_m, 0.0);
    ASSERT_TRUE(inc);
    EXPECT_NEAR(*inc / DEG, 97.40, 0.05);
    el.inclination_rad = *inc;
    EXPECT_NEAR(j2Rates(el, true).raan_rad_s, SUN_SYNCHRONOUS_RATE_RAD_S, 1e-15);
    // The propagated node actually moves at that rate: RAAN from the state a day later.
    const KeplerJ2Orbit orbit(el, 0.0, true);
    auto e1 = elementsFromState(orbit.at(86400.0));
    ASSERT_TRUE(e1);
    EXPECT_NEAR(e1->raan_rad / DEG, 0.9856, 0.002);
    EXPECT_FALSE(sunSynchronousInclination(EARTH_RADIUS_M + 40000e3, 0.0));
    EXPECT_EQ(j2Rates(el, false).raan_rad_s, 0.0);
}

TEST(Orbit, ElementsFromStateRoundTrip) {
    KeplerElements el;
    el.semiMajorAxis_m = 7.2e6;
    el.eccentricity = 0.05;
    el.inclination_rad = 51.6 * DEG;
    el.raan_rad = 1.1;
    el.argPerigee_rad = 2.2;
    el.meanAnomaly_rad = 0.7;
    const KeplerJ2Orbit orbit(el, 100.0, false);
    auto back = elementsFromState(orbit.at(100.0));
    ASSERT_TRUE(back) << back.error().message;
    EXPECT_NEAR(back->semiMajorAxis_m, el.semiMajorAxis_m, 1e-3);
    EXPECT_NEAR(back->eccentricity, el.eccentricity, 1e-12);
    EXPECT_NEAR(back->inclination_rad, el.inclination_rad, 1e-12);
    EXPECT_NEAR(back->raan_rad, el.raan_rad, 1e-12);
    EXPECT_NEAR(back->argPerigee_rad, el.argPerigee_rad, 1e-9);
    EXPECT_NEAR(back->meanAnomaly_rad, el.meanAnomaly_rad, 1e-9);
    EXPECT_FALSE(elementsFromState(
        OrbitState{Eigen::Vector3d(7e6, 0, 0), Eigen::Vector3d(0, 20000, 0)}));  // hyperbolic
}

TEST(Orbit, EciAndEcefStateSourcesReproduceTheOrbit) {
    // The state of an elements scenario, fed back as an ECI state, gives the same positions.
    Scenario a = parse(scenarioText());
    SimRun ra = simulate(a, 1, 50);
    ASSERT_FALSE(ra.samples.empty());
    const auto& s0 = ra.samples[0];
    std::ostringstream eci;
    eci.precision(17);
    eci << "[orbit]\nsource = \"eci\"\nposition_m = [" << s0.orbit.pos_gcrs_m.x() << ","
        << s0.orbit.pos_gcrs_m.y() << "," << s0.orbit.pos_gcrs_m.z() << "]\nvelocity_m_s = ["
        << s0.orbit.vel_gcrs_m_s.x() << "," << s0.orbit.vel_gcrs_m_s.y() << ","
        << s0.orbit.vel_gcrs_m_s.z() << "]\n";
    std::string text = scenarioText();
    text = text.substr(0, text.find("[orbit]")) + eci.str() + "[field]\ntruth_model = \"dipole\"\n";
    SimRun rb = simulate(parse(text), 1, 50);
    ASSERT_EQ(rb.samples.size(), 50u);
    // Osculating vs mean elements differ slightly under J2's secular terms only: metres.
    EXPECT_LT((rb.samples[49].orbit.pos_gcrs_m - ra.samples[49].orbit.pos_gcrs_m).norm(), 50.0);

    // ECEF source: the same state in ITRS at the epoch (v_itrs = M·v_gcrs − ω×r_itrs).
    auto m = magcal::geo::gcrsToItrsMatrixExact(s0.t_unix_s);
    ASSERT_TRUE(m);
    const Eigen::Vector3d w(0, 0, magcal::geo::EARTH_ROTATION_RATE_RAD_S);
    const Eigen::Vector3d rI = *m * s0.orbit.pos_gcrs_m;
    const Eigen::Vector3d vI = *m * s0.orbit.vel_gcrs_m_s - w.cross(rI);
    EXPECT_LT((rI - s0.pos_itrs_m).norm(), 0.01);
    std::ostringstream ecef;
    ecef.precision(17);
    ecef << "[orbit]\nsource = \"ecef\"\nposition_m = [" << rI.x() << "," << rI.y() << "," << rI.z()
         << "]\nvelocity_m_s = [" << vI.x() << "," << vI.y() << "," << vI.z() << "]\n";
    text = scenarioText();
    text =
        text.substr(0, text.find("[orbit]")) + ecef.str() + "[field]\ntruth_model = \"dipole\"\n";
    SimRun rc = simulate(parse(text), 1, 50);
    ASSERT_EQ(rc.samples.size(), 50u);
    EXPECT_LT((rc.samples[49].orbit.pos_gcrs_m - rb.samples[49].orbit.pos_gcrs_m).norm(), 1.0);
}

// --- attitude ---------------------------------------------------------------------------------

TEST(Attitude, NadirPointsBodyZDownAndYAgainstTheOrbitNormal) {
    SimRun r = simulate(parse(scenarioText("", "mode = \"nadir\"\n")), 1, 200);
    ASSERT_EQ(r.samples.size(), 200u);
    for (const auto& s : r.samples) {
        const Eigen::Vector3d zG = s.dcm_S_gcrs.row(2).transpose();
        const Eigen::Vector3d yG = s.dcm_S_gcrs.row(1).transpose();
        EXPECT_NEAR(zG.dot(-s.orbit.pos_gcrs_m.normalized()), 1.0, 1e-12);
        EXPECT_NEAR(yG.dot(-s.orbit.pos_gcrs_m.cross(s.orbit.vel_gcrs_m_s).normalized()), 1.0,
                    1e-12);
    }
}

TEST(Attitude, InertialIsConstantAndTumblingRotatesAtTheRate) {
    SimRun in = simulate(
        parse(scenarioText("", "mode = \"inertial\"\ninitial_euler_deg = [10, 20, 30]\n")), 1, 20);
    ASSERT_EQ(in.samples.size(), 20u);
    EXPECT_TRUE(in.samples.front().dcm_S_gcrs.isApprox(in.samples.back().dcm_S_gcrs, 1e-15));
    // 3-2-1: yaw 30° about z first: the body x axis in GCRS has azimuth 30° before pitch/roll.
    const Eigen::Matrix3d c = in.samples[0].dcm_S_gcrs;
    EXPECT_NEAR((c * c.transpose() - Eigen::Matrix3d::Identity()).norm(), 0.0, 1e-14);
    EXPECT_NEAR(std::asin(-c(0, 2)) / DEG, 20.0, 1e-9);  // pitch

    SimRun tu = simulate(
        parse(scenarioText("", "mode = \"tumbling\"\nrate_deg_s = [0.3, 0.4, 0.0]\n")), 1, 5);
    ASSERT_EQ(tu.samples.size(), 5u);
    // After 10 s at 0.5 deg/s the attitude has turned by 5 degrees about the rate axis.
    const Eigen::Matrix3d d = tu.samples[1].dcm_S_gcrs * tu.samples[0].dcm_S_gcrs.transpose();
    const Eigen::AngleAxisd aa(d);
    EXPECT_NEAR(aa.angle() / DEG, 5.0, 1e-9);
    EXPECT_NEAR(std::abs(aa.axis().dot(Eigen::Vector3d(0.6, 0.8, 0.0))), 1.0, 1e-9);
}

TEST(Attitude, SpinKeepsBodyZOnTheSpinAxis) {
    SimRun r = simulate(parse(scenarioText("",
                                           "mode = \"spin\"\nspin_axis_ra_deg = 45\n"
                                           "spin_axis_dec_deg = 30\nspin_rate_deg_s = 12\n")),
                        1, 30);
    ASSERT_EQ(r.samples.size(), 30u);
    const Eigen::Vector3d axis(std::cos(30 * DEG) * std::cos(45 * DEG),
                               std::cos(30 * DEG) * std::sin(45 * DEG), std::sin(30 * DEG));
    for (const auto& s : r.samples) {
        EXPECT_NEAR(s.dcm_S_gcrs.row(2).dot(axis.transpose()), 1.0, 1e-12);
    }
    // and x turns by 120° per 10 s sample
    const double c = r.samples[0].dcm_S_gcrs.row(0).dot(r.samples[1].dcm_S_gcrs.row(0));
    EXPECT_NEAR(std::acos(c) / DEG, 120.0, 1e-6);
}

// --- environment ------------------------------------------------------------------------------

TEST(Environment, SunAndEclipseFractions) {
    // June solstice: the Sun is at RA ≈ 70°, Dec ≈ +22°, 1.015 AU.
    const Eigen::Vector3d sun = sunPositionGcrs_m(1780272000.0);  // 2026-06-01
    EXPECT_NEAR(sun.norm() / AU_M, 1.014, 0.002);
    EXPECT_NEAR(std::asin(sun.z() / sun.norm()) / DEG, 22.0, 0.3);
    // Noon/midnight SSO (β ≈ 0): ≈ 38 % eclipse at 500 km (cylinder: asin(R/r)/π = 0.376).
    SimRun noon = simulate(parse(scenarioText("[orbit]\n").substr(0, 0) +
                                 "[scenario]\nepoch = \"2026-03-20T12:00:00Z\"\norbits = 1\n"
                                 "sample_interval_s = 5\n[orbit]\naltitude_km = 500\n"
                                 "sun_synchronous = true\nltan_h = 12.0\n[field]\n"
                                 "truth_model = \"dipole\"\n"));
    ASSERT_GT(noon.samples.size(), 1000u);
    double ecl = 0;
    for (const auto& s : noon.samples) {
        ecl += s.eclipse ? 1.0 : 0.0;
    }
    EXPECT_NEAR(ecl / static_cast<double>(noon.samples.size()), 0.376, 0.02);
    // Dawn-dusk SSO in June: the orbit plane faces the Sun, no eclipse.
    SimRun dd =
        simulate(parse("[scenario]\nepoch = \"2026-06-21T00:00:00Z\"\norbits = 1\n"
                       "sample_interval_s = 5\n[orbit]\naltitude_km = 700\n"
                       "sun_synchronous = true\nltan_h = 6.0\n[field]\n"
                       "truth_model = \"dipole\"\n"));
    for (const auto& s : dd.samples) {
        ASSERT_FALSE(s.eclipse) << "t = " << s.t_unix_s;
    }
}

TEST(Environment, DipoleAtTheEquatorPointsNorthWithB0) {
    const Eigen::Vector3d n = geomagneticNorthItrs(90.0, 0.0);
    const Eigen::Vector3d b = dipoleFieldItrs_nT(Eigen::Vector3d(EARTH_RADIUS_M, 0, 0), n, 30000.0);
    EXPECT_NEAR(b.z(), 30000.0, 1e-9);
    EXPECT_NEAR(b.head<2>().norm(), 0.0, 1e-9);
    const Eigen::Vector3d pole =
        dipoleFieldItrs_nT(Eigen::Vector3d(0, 0, 2 * EARTH_RADIUS_M), n, 30000.0);
    EXPECT_NEAR(pole.z(), -2.0 * 30000.0 / 8.0, 1e-9);  // points down (into the north pole)
}

TEST(Environment, DstSeriesAndRingCurrent) {
    const DstSeries d(-10.0, {{0.0, -10.0}, {2.0, -110.0}, {4.0, -50.0}});
    EXPECT_DOUBLE_EQ(d.at(-100.0), -10.0);
    EXPECT_DOUBLE_EQ(d.at(3600.0), -60.0);
    EXPECT_DOUBLE_EQ(d.at(3 * 3600.0), -80.0);
    EXPECT_DOUBLE_EQ(d.at(1e6), -50.0);
    EXPECT_DOUBLE_EQ(DstSeries(-7.0, {}).at(5.0), -7.0);
    SimRun r = simulate(parse(scenarioText("[field.ring_current]\ncoefficient = 0.8\n"
                                           "dst_series = [[0.0, -100.0], [1.0, -200.0]]\n"
                                           "[field.auroral]\nenabled = false\n")),
                        1, 200);
    const Eigen::Vector3d n = geomagneticNorthItrs(80.8, -72.6);
    for (const auto& s : r.samples) {
        const double dst =
            -100.0 - 100.0 * std::min(1.0, (s.t_unix_s - r.samples[0].t_unix_s) / 3600.0);
        EXPECT_NEAR(s.dst_nT, dst, 1e-9);
        EXPECT_TRUE(s.fieldRing_itrs_nT.isApprox(0.8 * dst * n, 1e-12));
        EXPECT_EQ(s.fieldAuroral_itrs_nT.norm(), 0.0);
    }
}

TEST(Environment, AuroralPerturbationOnlyAtHighMagneticLatitude) {
    EXPECT_EQ(auroralWeight(30.0, 60.0, 75.0, 4.0), 0.0);
    EXPECT_EQ(auroralWeight(65.0, 60.0, 75.0, 4.0), 1.0);
    EXPECT_NEAR(auroralWeight(58.0, 60.0, 75.0, 4.0), 0.5, 1e-12);
    EXPECT_EQ(auroralWeight(80.0, 60.0, 75.0, 4.0), 0.0);
    SimRun r =
        simulate(parse(scenarioText("[field.auroral]\nsigma_nT = 100\n"
                                    "correlation_time_s = 600\n")));
    double sumHigh = 0;
    int nHigh = 0;
    double lag1 = 0;
    for (std::size_t i = 0; i < r.samples.size(); ++i) {
        const auto& s = r.samples[i];
        if (std::abs(s.mlat_deg) < 50.0) {
            EXPECT_EQ(s.fieldAuroral_itrs_nT.norm(), 0.0);
        }
        if (s.auroralWeight == 1.0) {
            sumHigh += s.fieldAuroral_itrs_nT.squaredNorm() / 3.0;
            ++nHigh;
            if (i > 0 && r.samples[i - 1].auroralWeight == 1.0) {
                lag1 += s.fieldAuroral_itrs_nT.dot(r.samples[i - 1].fieldAuroral_itrs_nT) / 3.0;
            }
        }
    }
    ASSERT_GT(nHigh, 20);
    const double rms = std::sqrt(sumHigh / nHigh);
    EXPECT_GT(rms, 20.0);
    EXPECT_LT(rms, 300.0);
    EXPECT_GT(lag1, 0.0);  // correlated from sample to sample (10 s ≪ 600 s)
}

// --- sensor and spacecraft ---------------------------------------------------------------------

TEST(Sensor, QuantisedToRm3100CountsAndNoiseNear15nT) {
    SimRun r =
        simulate(parse(scenarioText("[spacecraft]\ngain = [0.9, 1.1, 1.0]\n"
                                    "bias_nT = [1000, -2000, 3000]\n")));
    ASSERT_GT(r.samples.size(), 500u);
    const double q = 1000.0 / 75.0;
    double ss = 0;
    std::size_t n = 0;
    for (const auto& s : r.samples) {
        for (int i = 0; i < 3; ++i) {
            EXPECT_NEAR(s.fieldMeasured_S_nT[i], s.counts[static_cast<std::size_t>(i)] * q, 1e-9);
            const double d = s.fieldMeasured_S_nT[i] - s.fieldRaw_S_nT[i];
            ss += d * d;
            ++n;
        }
        EXPECT_FALSE(s.saturated);
        EXPECT_EQ(s.fieldDownlink_S_nT, s.fieldMeasured_S_nT);
    }
    const double rms = std::sqrt(ss / static_cast<double>(n));
    EXPECT_NEAR(rms, std::sqrt(15.0 * 15.0 + q * q / 12.0), 1.0);
}

TEST(Sensor, SaturatesAt800uT) {
    SimRun r = simulate(parse(scenarioText("[spacecraft]\nbias_nT = [-900000, 0, 0]\n")), 1, 10);
    ASSERT_EQ(r.samples.size(), 10u);
    for (const auto& s : r.samples) {
        EXPECT_TRUE(s.saturated);
        EXPECT_EQ(s.counts[0], 60000);
        EXPECT_NEAR(s.fieldMeasured_S_nT[0], 800000.0, 1e-6);
    }
}

TEST(Sensor, TruthParametersInvertTheMeasurement) {
    // Noise off, fine quantisation: B_C = M·(B_M − o − Σ c h) must give the true sensor field.
    SimRun r = simulate(parse(scenarioText(
        "[spacecraft]\nmatrix = [1.02, 0.01, 0.0, 0.01, 0.97, -0.02, 0.0, -0.02, 1.05]\n"
        "offset_nT = [500, -700, 900]\npayload_coeff_nT_per_a = [100, 200, -300]\n"
        "array_coeff_nT_per_a = [10, 20, 30]\ntemp_coeff_nT_per_c = [1, -2, 3]\n"
        "[housekeeping.payload]\ncurrent_a = 0.5\nperiod_s = 1000\nduration_s = 300\n"
        "[sensor]\nnoise_nT = 0\ncounts_per_uT = 1e6\n")));
    const TruthParams& t = r.truth;
    EXPECT_FALSE(t.diagonal);
    int payloadOn = 0;
    for (const auto& s : r.samples) {
        const Eigen::Vector3d bc =
            t.matrix *
            (s.fieldMeasured_S_nT - t.offset_nT - t.payload_nT_per_A * s.payloadCurrent_A -
             t.array_nT_per_A * s.arrayCurrent_A - t.temp_nT_per_C * s.temp_C);
        EXPECT_LT((bc - s.fieldTrue_S_nT).norm(), 0.01);
        payloadOn += s.payloadCurrent_A > 0 ? 1 : 0;
        EXPECT_EQ(s.arrayCurrent_A, s.eclipse ? 0.0 : 1.2);
    }
    EXPECT_GT(payloadOn, 100);  // 30 % of 568 samples
    EXPECT_LT(payloadOn, 250);
    EXPECT_NEAR(r.samples[0].fieldTrue_S_nT.norm(), r.samples[0].fieldTrue_itrs_nT.norm(), 1e-6);
}

TEST(Sensor, OnboardCalibrationAndOutliers) {
    SimRun r =
        simulate(parse(scenarioText("[spacecraft]\ngain = [0.8151, 0.8836, 0.8649]\n"
                                    "bias_nT = [34616.5, -5968.1, -133.0]\n"
                                    "[sensor]\noutlier_fraction = 0.05\n"
                                    "[output.onboard]\ngain = [0.84, 0.79, 0.81]\n"
                                    "bias_nT = [35766.7, -5601.3, 1037.5]\n")));
    const TruthParams& t = r.truth;
    EXPECT_TRUE(t.diagonal);
    EXPECT_DOUBLE_EQ(t.gain[1], 0.8836);
    EXPECT_DOUBLE_EQ(t.bias_nT[2], -133.0);
    EXPECT_DOUBLE_EQ(t.offset_nT[0], -34616.5);
    EXPECT_DOUBLE_EQ(t.biasNn_nT[0], 0.8151 * 34616.5);
    int outliers = 0;
    for (const auto& s : r.samples) {
        EXPECT_NEAR(s.fieldDownlink_S_nT[1], 0.79 * (s.fieldMeasured_S_nT[1] - 5601.3), 1e-6);
        outliers += s.outlier ? 1 : 0;
        if (s.outlier) {
            const Eigen::Vector3d clean = t.matrix.inverse() * s.fieldTrue_S_nT + t.offset_nT;
            EXPECT_NEAR((s.fieldRaw_S_nT - clean).norm(), 20000.0, 1e-6);
        }
    }
    EXPECT_GT(outliers, 10);  // 5 % of 568
    EXPECT_LT(outliers, 50);
}

TEST(Housekeeping, ThermalLagAndRandomPayloadEvents) {
    SimRun r =
        simulate(parse(scenarioText("[housekeeping]\nsunlit_temp_c = 30\neclipse_temp_c = -10\n"
                                    "thermal_time_constant_s = 600\ninitial_temp_c = 0\n"
                                    "[housekeeping.payload]\ncurrent_a = 2\n"
                                    "random_per_day = 200\nrandom_duration_s = 60\n")));
    double tmin = 1e9;
    double tmax = -1e9;
    int on = 0;
    for (const auto& s : r.samples) {
        tmin = std::min(tmin, s.temp_C);
        tmax = std::max(tmax, s.temp_C);
        on += s.payloadCurrent_A == 2.0 ? 1 : 0;
    }
    EXPECT_GE(tmin, -10.0);
    EXPECT_LE(tmax, 30.0);
    EXPECT_GT(tmax, 20.0);
    // 200/day × 5677 s ≈ 13 events of 60 s = 6 samples each: ≈ 79 of 568 samples.
    EXPECT_GT(on, 20);
    EXPECT_LT(on, 200);
}

// --- determinism -----------------------------------------------------------------------------

TEST(Simulator, SameSeedGivesIdenticalSamplesAndAnotherSeedDoesNot) {
    const Scenario sc =
        parse(scenarioText("[sensor]\noutlier_fraction = 0.01\n"
                           "[housekeeping.payload]\ncurrent_a = 1\n"
                           "random_per_day = 50\n"));
    SimRun a = simulate(sc, 42, 300);
    SimRun b = simulate(sc, 42, 300);
    SimRun c = simulate(sc, 43, 300);
    ASSERT_EQ(a.samples.size(), 300u);
    ASSERT_EQ(b.samples.size(), 300u);
    bool differs = false;
    for (std::size_t i = 0; i < a.samples.size(); ++i) {
        EXPECT_EQ(std::memcmp(a.samples[i].fieldDownlink_S_nT.data(),
                              b.samples[i].fieldDownlink_S_nT.data(), 3 * sizeof(double)),
                  0);
        EXPECT_EQ(a.samples[i].counts, b.samples[i].counts);
        EXPECT_EQ(a.samples[i].payloadCurrent_A, b.samples[i].payloadCurrent_A);
        differs = differs || a.samples[i].counts != c.samples[i].counts;
    }
    EXPECT_TRUE(differs);
}

TEST(Simulator, SampleCountFollowsOrbitsOrDuration) {
    Scenario sc = parse(scenarioText());
    DipoleField f(80.8, -72.6, 29733.0);
    std::mt19937_64 rng(1);
    auto sim = Simulator::create(sc, f, nullptr, rng);
    ASSERT_TRUE(sim);
    EXPECT_EQ(sim->sampleCount(),
              static_cast<std::uint64_t>(std::floor(sim->orbit().period_s() / 10.0)));
    sc.duration_s = 1000.0;
    auto sim2 = Simulator::create(sc, f, nullptr, rng);
    ASSERT_TRUE(sim2);
    EXPECT_EQ(sim2->sampleCount(), 100u);
    // Beyond ERFA's leap-second table: refused with a message naming the time.
    sc.duration_s = 400.0 * 86400.0;
    auto late = Simulator::create(sc, f, nullptr, rng);
    ASSERT_FALSE(late);
    EXPECT_NE(late.error().message.find("2027"), std::string::npos) << late.error().message;
}

// --- scenario parsing ----------------------------------------------------------------------------

TEST(Scenario, ParsesEveryShippedScenario) {
    const std::filesystem::path dir = std::filesystem::path(MAGCAL_SOURCE_DIR) / "data/scenarios";
    int n = 0;
    for (const auto& e : std::filesystem::directory_iterator(dir)) {
        if (e.path().extension() != ".toml") {
            continue;
        }
        std::ifstream in(e.path());
        std::stringstream ss;
        ss << in.rdbuf();
        auto sc = parseScenario(ss.str(), e.path().filename().string());
        ASSERT_TRUE(sc) << sc.error().message;
        EXPECT_EQ(sc->name + ".toml", e.path().filename().string());
        // and each runs (dipole truth stands in for the model file here)
        sc->field.truthModel = "dipole";
        SimRun r = simulate(*sc, sc->seed, 20);
        EXPECT_EQ(r.samples.size(), 20u) << sc->name;
        ++n;
    }
    EXPECT_GE(n, 5);
}

TEST(Scenario, ShippedScenariosNamesEveryFileInDataScenarios) {
    const std::filesystem::path dir = std::filesystem::path(MAGCAL_SOURCE_DIR) / "data/scenarios";
    std::vector<std::string> files;
    for (const auto& e : std::filesystem::directory_iterator(dir)) {
        if (e.path().extension() == ".toml") {
            files.push_back(e.path().stem().string());
        }
    }
    std::sort(files.begin(), files.end());
    std::string joined;
    for (const std::string& f : files) {
        joined += (joined.empty() ? "" : ", ") + f;
    }
    EXPECT_EQ(std::string(SHIPPED_SCENARIOS), joined)
        << "the help texts of magcald --sim and magcal simulate list SHIPPED_SCENARIOS";
}

TEST(Scenario, BrmmLikeCarriesTable3Truth) {
    std::ifstream in(std::filesystem::path(MAGCAL_SOURCE_DIR) / "data/scenarios/brmm-like.toml");
    std::stringstream ss;
    ss << in.rdbuf();
    auto sc = parseScenario(ss.str(), "brmm-like.toml");
    ASSERT_TRUE(sc) << sc.error().message;
    EXPECT_TRUE(sc->spacecraft.paperForm);
    EXPECT_DOUBLE_EQ(sc->spacecraft.matrix[0], 0.8151);
    EXPECT_DOUBLE_EQ(sc->spacecraft.offset_nT[1], 5968.1);
    EXPECT_TRUE(sc->output.onboardCalibration);
    EXPECT_DOUBLE_EQ(sc->output.onboardBias_nT[0], 35766.7);
    EXPECT_TRUE(sc->orbit.sunSynchronous);
}

TEST(Scenario, UnknownKeysAreErrorsNamingKeyAndLine) {
    expectParseError(scenarioText() + "[sensor]\nnoise_nt = 3\n",
                     "test.toml:12: sensor.noise_nt: unknown key");
    expectParseError(scenarioText() + "[sensr]\n", "sensr: unknown key");
    expectParseError("[scenario]\nepoch = \"2026-01-01T00:00:00Z\"\nfoo = 1\n",
                     "test.toml:3: scenario.foo: unknown key");
    expectParseError(scenarioText("[field.auroral]\nsigma = 3\n"),
                     "field.auroral.sigma: unknown key");
}

TEST(Scenario, BadValuesAreErrorsNamingTheKey) {
    expectParseError(scenarioText("[sensor]\nnoise_nT = -1\n"),
                     "sensor.noise_nT: must be in [0, 100000] nT, got -1");
    expectParseError(scenarioText("[sensor]\nnoise_nT = \"15\"\n"),
                     "sensor.noise_nT: expected a number");
    expectParseError(scenarioText("", "mode = \"wobble\"\n"),
                     "attitude.mode: unknown value \"wobble\"");
    expectParseError(scenarioText("[spacecraft]\nmatrix = [1,0.1,0, 0,1,0, 0,0,1]\n"),
                     "spacecraft.matrix: must be symmetric");
    expectParseError(scenarioText("[spacecraft]\ngain = [1,1]\n"),
                     "spacecraft.gain: expected an array of 3 numbers");
    expectParseError(scenarioText("[spacecraft]\ngain = [1,1,1]\nmatrix = [1,0,0,0,1,0,0,0,1]\n"),
                     "not both");
    expectParseError(scenarioText("[field.ring_current]\ndst_series = [[1, -5], [0, -9]]\n"),
                     "field.ring_current.dst_series: hours must increase");
    expectParseError(scenarioText("[output]\nmag_unit = \"gauss\"\n"),
                     "output.mag_unit: unknown value");
    expectParseError(scenarioText("[orbit]\n").substr(0, 0) + "[scenario]\norbits = 1\n",
                     "scenario.epoch: missing");
    expectParseError("[scenario]\nepoch = \"2026-13-01T00:00:00Z\"\n", "scenario.epoch");
    expectParseError("[scenario]\nepoch = \"2026-01-01T00:00:00Z\"\n[orbit]\nsource = \"eci\"\n",
                     "orbit.position_m: required");
    expectParseError("[scenario\n", "test.toml:1:");  // TOML syntax
    expectParseError(scenarioText("[output.onboard]\ngain = [1,1,1]\n"), "output.onboard.bias_nT");
}

TEST(Scenario, NativeTomlDatetimeEpoch) {
    auto sc = parseScenario("[scenario]\nepoch = 2026-06-01T01:00:00Z\n", "x.toml");
    ASSERT_TRUE(sc) << sc.error().message;
    EXPECT_DOUBLE_EQ(sc->epoch_unix_s, 1780275600.0);
}

}  // namespace
