#pragma once
/// @file correlated_mc_scenario.hpp
/// @brief The correlated-error Monte-Carlo's spacecraft: 500 km, 97.4°, tumbling at a random
/// rate, a random orbit plane and phase, diag truth (gains 1.05/0.97/1.02, offsets
/// 2400/−1800/900 nT), reference error = the crustal field plus the auroral external field
/// (60 nT, τ = 120 s), the ring current off (a constant Dst is a systematic bias no per-run
/// covariance describes). Shared by tests/unit/calib/correlated_mc_test.cpp (1 orbit at 10 s)
/// and tests/bench/calib/rls_nees.cpp (several orbits at the daemon's 1 s).

#include <random>
#include <string>

#include "sim/scenario.hpp"

namespace magcal::test {

/// One run's scenario; draws the plane, phase, rates, attitude and the simulator's seed from
/// `rng` in a fixed order (the figures of both users depend on it).
inline sim::Scenario correlatedMcScenario(std::mt19937_64& rng, const std::string& name,
                                          double orbits, double sampleInterval_s) {
    std::uniform_real_distribution<double> deg(0.0, 360.0);
    std::normal_distribution<double> n01(0.0, 1.0);
    sim::Scenario sc;
    sc.name = name;
    sc.epoch_unix_s = 1772323200.0;  // 2026-03-01T00:00:00Z
    sc.orbits = orbits;
    sc.sampleInterval_s = sampleInterval_s;
    sc.orbit.altitude_km = 500.0;
    sc.orbit.inclination_deg = 97.4;
    sc.orbit.raan_deg = deg(rng);
    sc.orbit.meanAnomaly_deg = deg(rng);
    sc.attitude.mode = sim::AttitudeMode::TUMBLING;
    sc.attitude.rate_deg_s = {1.5 * n01(rng), 1.5 * n01(rng), 1.5 * n01(rng)};
    sc.attitude.initialEuler_deg = {deg(rng), deg(rng), deg(rng)};
    sc.field.truthModel = "dipole";
    sc.field.crustal = true;
    sc.field.ringCurrent = false;
    sc.field.auroral = true;
    sc.field.auroralSigma_nT = 60.0;
    sc.field.auroralCorrelation_s = 120.0;
    sc.spacecraft.matrix = {1.05, 0, 0, 0, 0.97, 0, 0, 0, 1.02};
    sc.spacecraft.offset_nT = {2400.0, -1800.0, 900.0};
    sc.housekeeping.arrayCurrent_A = 0.0;
    sc.seed = rng();
    return sc;
}

}  // namespace magcal::test
