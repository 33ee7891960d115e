#pragma once
/// @file scenario.hpp
/// @brief A simulation scenario: the struct is the schema and holds the defaults; the TOML keys
/// are documented, with units and defaults, in lib/sim/README.md. Parsed from text (the caller
/// reads the file); an unknown key or a bad value is an error naming the key and line.

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "core/result.hpp"

namespace magcal::sim {

using Vec3 = std::array<double, 3>;

enum class OrbitSource : std::uint8_t { ELEMENTS, STATE_ECI, STATE_ECEF };
enum class AttitudeMode : std::uint8_t { INERTIAL, TUMBLING, SPIN, NADIR };
enum class OutputFrame : std::uint8_t { ECI, ECEF, TEME, GEODETIC };

struct OrbitSpec {
    OrbitSource source{OrbitSource::ELEMENTS};
    double altitude_km{500.0};     ///< a = R_E + altitude (ignored if semiMajorAxis_km set)
    double semiMajorAxis_km{0.0};  ///< 0 = use altitude_km
    double eccentricity{0.001};
    double inclination_deg{97.4};
    bool sunSynchronous{false};  ///< overrides inclination_deg
    double raan_deg{0.0};
    std::optional<double> ltan_h;  ///< local time of ascending node; overrides raan_deg
    double argPerigee_deg{0.0};
    double meanAnomaly_deg{0.0};
    Vec3 position_m{};  ///< state sources
    Vec3 velocity_m_s{};
    bool j2{true};
};

struct AttitudeSpec {
    AttitudeMode mode{AttitudeMode::TUMBLING};
    Vec3 rate_deg_s{0.5, -0.8, 1.1};  ///< tumbling body rate
    Vec3 initialEuler_deg{0, 0, 0};   ///< 3-2-1 (roll, pitch, yaw) body from GCRS at epoch
    double spinAxisRa_deg{0.0};
    double spinAxisDec_deg{90.0};
    double spinRate_deg_s{6.0};
    Vec3 sensorEuler_deg{0, 0, 0};  ///< 3-2-1 sensor from body
};

struct FieldSpec {
    std::string truthModel{"igrf14"};  ///< model name, or "dipole"
    bool crustal{false};               ///< add wmmhr2025 − wmm2025
    double poleLat_deg{80.8};          ///< geomagnetic north pole (IGRF-14, 2025)
    double poleLon_deg{-72.6};
    double dipoleB0_nT{29733.0};  ///< for truth_model = "dipole"
    bool ringCurrent{true};
    double ringCoefficient{1.0};                       ///< ΔB = c·Dst·n̂_north
    double dst_nT{-10.0};                              ///< quiet constant Dst
    std::vector<std::pair<double, double>> dstSeries;  ///< (hours since epoch, Dst nT)
    bool auroral{true};
    double auroralSigma_nT{60.0};
    double auroralCorrelation_s{120.0};
    double auroralMinMlat_deg{60.0};
    double auroralMaxMlat_deg{75.0};
    double auroralEdge_deg{4.0};
    double auroralStormGain{1.0};  ///< σ ×(1 + gain·max(0, −Dst)/100 nT)
};

struct SpacecraftSpec {
    /// B_C = M·(B_M − o − Σ c_j h_j) is the truth; M symmetric positive definite.
    std::array<double, 9> matrix{1, 0, 0, 0, 1, 0, 0, 0, 1};
    Vec3 offset_nT{0, 0, 0};
    bool paperForm{false};  ///< given as gain/bias_nT (M = diag(g), o = −b)
    Vec3 payloadCoeff_nT_per_A{0, 0, 0};
    Vec3 arrayCoeff_nT_per_A{0, 0, 0};
    Vec3 tempCoeff_nT_per_C{0, 0, 0};  ///< relative to 0 °C
};

struct PayloadSpec {
    double current_A{0.0};
    double period_s{0.0};  ///< 0 = no periodic events
    double duration_s{0.0};
    double start_s{0.0};
    double randomPerDay{0.0};  ///< Poisson rate of extra events
    double randomDuration_s{300.0};
};

struct HousekeepingSpec {
    PayloadSpec payload;
    double arrayCurrent_A{1.2};  ///< sunlit; 0 in eclipse
    double sunlitTemp_C{25.0};
    double eclipseTemp_C{-5.0};
    double thermalTimeConstant_s{1800.0};
    double initialTemp_C{15.0};
};

struct SensorSpec {
    double noise_nT{15.0};
    double countsPerUt{75.0};
    double saturation_uT{800.0};
    double outlierFraction{0.0};
    double outlier_nT{20000.0};
};

struct OutputSpec {
    OutputFrame frame{OutputFrame::ECI};
    bool isoTime{false};
    std::string magUnit{"nT"};
    bool onboardCalibration{false};  ///< downlink g∘(B_M + b) with the set below
    Vec3 onboardGain{1, 1, 1};
    Vec3 onboardBias_nT{0, 0, 0};
    bool payloadCurrent{true};
    bool eclipse{true};
    bool temp{true};
    bool arrayCurrent{true};  ///< column hk_array_current_a
    bool counts{false};       ///< columns rm3100_x_counts,... (carried through)
};

/// A change of the true calibration during the run (`[[events]]`): what a magnetised part, a
/// settling boom, temperature or ageing does on orbit. Times are seconds after the epoch;
/// `at_orbit`/`until_orbit` in the file are converted with the Keplerian period by
/// Simulator::create (the resolved values are in Simulator::scenario()).
enum class EventKind : std::uint8_t {
    OFFSET_STEP,   ///< o += offset_nT from start_s on
    OFFSET_DRIFT,  ///< o += rate·(min(t, end_s) − start_s) for t > start_s
    GAIN_STEP,     ///< diag(M) += gainDelta from start_s on
};

struct ScenarioEvent {
    EventKind kind{EventKind::OFFSET_STEP};
    double start_s{0.0};                    ///< [s] after the epoch
    std::optional<double> startOrbit;       ///< given as at_orbit (resolved into start_s)
    double end_s{1e300};                    ///< [s] drift only: the drift stops here
    std::optional<double> endOrbit;         ///< given as until_orbit
    Vec3 offset_nT{0, 0, 0};                ///< OFFSET_STEP: Δo [nT]
    Vec3 rate_nT_per_s{0, 0, 0};            ///< OFFSET_DRIFT: do/dt [nT/s]
    std::optional<Vec3> rate_nT_per_orbit;  ///< given per orbit (resolved into rate_nT_per_s)
    Vec3 gainDelta{0, 0, 0};                ///< GAIN_STEP: Δ diag(M), dimensionless
};

std::string_view toString(EventKind kind) noexcept;

struct Scenario {
    std::string name;
    std::string description;
    double epoch_unix_s{0.0};
    double duration_s{0.0};  ///< 0 = use orbits
    double orbits{1.0};
    double sampleInterval_s{1.0};
    std::uint64_t seed{1};
    OrbitSpec orbit;
    AttitudeSpec attitude;
    FieldSpec field;
    SpacecraftSpec spacecraft;
    HousekeepingSpec housekeeping;
    SensorSpec sensor;
    OutputSpec output;
    std::vector<ScenarioEvent> events;  ///< in file order
};

/// The scenarios shipped in data/scenarios (installed in share/magcal/scenarios), for help
/// texts: "boom-cold, brmm-like, ..." (sim_test checks it against the directory).
inline constexpr std::string_view SHIPPED_SCENARIOS =
    "boom-cold, brmm-like, drift, gain-step, nadir-leo, payload-heavy, step-change, storm, "
    "tumbling-leo";

/// Parse and validate a scenario. `source` names the text in messages (a file name).
/// @return the scenario, or INVALID_ARGUMENT "SOURCE:LINE: KEY: reason" for an unknown key, a
///         wrong type or a value out of range; CORRUPT for TOML syntax errors.
Result<Scenario> parseScenario(std::string_view tomlText, std::string_view source);

std::string_view toString(AttitudeMode mode) noexcept;

}  // namespace magcal::sim
