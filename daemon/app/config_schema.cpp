// SPDX-License-Identifier: Apache-2.0
// The configuration schema (config.hpp): every key with its type, unit, range or choices,
// default and description, and the parse of each choice into its typed field.
#include <cstdint>
#include <span>
#include <string_view>

#include "app/config.hpp"
#include "app/orbit_buffer.hpp"
#include "calib/sgd.hpp"
#include "rm3100/rm3100.hpp"

namespace magcal::daemon {
namespace {

// Function pointers to the Config members (captureless lambdas, '+' forces the conversion).
#define MAGCAL_BIND(T, member) +[](Config& c) -> T& { return c.member; }

constexpr std::string_view DRIVERS[] = {"rm3100", "emulator", "rm3100-emulated"};
constexpr std::string_view SPI_MODES[] = {"0", "3"};
constexpr std::string_view MODELS[] = {"bias", "diag", "sym"};
constexpr std::string_view ESTIMATORS[] = {"sgd", "sgd-pre", "rls", "ekf"};
constexpr std::string_view ESTIMATORS_DEFAULT[] = {"sgd-pre", "rls"};
constexpr std::string_view MODES[] = {"auto", "manual", "frozen"};
constexpr std::string_view PAYLOAD_SCREENS[] = {"auto", "on", "off"};
constexpr std::string_view ORBIT_FRAMES[] = {"gcrs", "teme", "itrs"};
constexpr std::string_view SIM_EPOCHS[] = {"scenario", "now"};
constexpr std::string_view LEVELS[] = {"debug", "info", "notice", "warning", "error"};
constexpr std::span<const std::string_view> ANY{};

constexpr double IDENTITY_3X3[] = {1, 0, 0, 0, 1, 0, 0, 0, 1};

using L = std::span<const std::string_view>;
using F = std::span<const double>;
using I = std::int64_t;

// The defaults of the library structs the keys configure: the schema reads them, so a struct
// and its key cannot disagree. The daemon's deployment choices differ on purpose:
// sensor.drdy_timeout_s (0.05 s, where the driver's 0 = 1.5 periods + 1 ms) and
// calibration.sgd_rate_gain (1e-11, the paper's Table 1, where SgdStreamConfig has 1e-12).
const policy::PolicyConfig POLICY{};
const rm3100::Rm3100Config RM3100{};
const calib::SgdStreamConfig SGD{};

// The schema. Ranges are inclusive.
const ParamSpec SCHEMA[] = {
    // [sensor]
    {"sensor", "driver", ValueType::STRING, "-", 0, 0, DRIVERS, std::string_view{"emulator"},
     "magnetometer driver: rm3100 (spidev + gpiod), emulator (register-level, fed by the "
     "simulator) or rm3100-emulated (the rm3100 hardware path on the emulated chip in real time; "
     "orbit and housekeeping from DDS)",
     MAGCAL_BIND(std::string, sensor.driver), false},
    {"sensor", "spi_device", ValueType::STRING, "-", 0, 0, ANY, std::string_view{"/dev/spidev0.0"},
     "spidev device node of the RM3100", MAGCAL_BIND(std::string, sensor.spiDevice), false},
    {"sensor", "spi_mode", ValueType::INT, "-", 0, 3, SPI_MODES, I{0},
     "SPI mode (CPOL=CPHA): 0 or 3", MAGCAL_BIND(std::int64_t, sensor.spiMode), false},
    {"sensor", "speed_hz", ValueType::INT, "Hz", 10'000, 8'000'000, ANY, I{1'000'000},
     "SPI clock (PX4 uses 1 MHz)", MAGCAL_BIND(std::int64_t, sensor.speed_hz), false},
    {"sensor", "drdy_chip", ValueType::STRING, "-", 0, 0, ANY, std::string_view{"gpiochip0"},
     "GPIO chip (name or /dev path) of the DRDY line", MAGCAL_BIND(std::string, sensor.drdyChip),
     false},
    {"sensor", "drdy_line", ValueType::INT, "-", 0, 1023, ANY, I{0},
     "line offset of DRDY on drdy_chip", MAGCAL_BIND(std::int64_t, sensor.drdyLine), false},
    {"sensor", "cycle_count", ValueType::INT, "-", 30, 800, ANY, I{RM3100.cycleCount},
     "RM3100 cycle count on every axis (200: ~75 LSB/uT, ~15 nT noise)",
     MAGCAL_BIND(std::int64_t, sensor.cycleCount), false},
    {"sensor", "tmrc", ValueType::INT, "-", 0x92, 0x9F, ANY, I{RM3100.tmrc},
     "RM3100 TMRC code: 146=600 Hz, 147=300, 148=150, 149=75 (13 ms), 150=37 ... 159=0.075 Hz",
     MAGCAL_BIND(std::int64_t, sensor.tmrc), false},
    {"sensor", "drdy_timeout_s", ValueType::FLOAT, "s", 0.001, 30.0, ANY, 0.05,
     "wait for a DRDY edge before falling back to a STATUS poll",
     MAGCAL_BIND(double, sensor.drdyTimeout_s), false},
    {"sensor", "reinit_after_faults", ValueType::INT, "-", 1, 10'000, ANY,
     I{RM3100.maxConsecutiveFailures},
     "consecutive sensor faults before the sensor is re-initialised",
     MAGCAL_BIND(std::int64_t, sensor.reinitAfterFaults), true},
    {"sensor", "dcm_body_sensor", ValueType::FLOAT_LIST, "-", -1.0, 1.0, ANY, F{IDENTITY_3X3},
     "sensor-to-body rotation, 9 numbers row-major (v_B = DCM * v_S), orthonormal; used for "
     "the sun-mag angle of the A/B comparison",
     MAGCAL_BIND(std::vector<double>, sensor.dcmBodySensor), false},
    // [sim]
    {"sim", "scenario", ValueType::STRING, "-", 0, 0, ANY, std::string_view{"tumbling-leo"},
     "simulation scenario: a name in data/scenarios or a TOML file path",
     MAGCAL_BIND(std::string, sim.scenario), false},
    {"sim", "speed", ValueType::FLOAT, "-", 0.01, 100'000.0, ANY, 1.0,
     "time acceleration of the simulation (1 = real time)", MAGCAL_BIND(double, sim.speed), false},
    {"sim", "seed", ValueType::INT, "-", 0, 9'007'199'254'740'991.0, ANY, I{1},
     "seed of the simulator's random generator", MAGCAL_BIND(std::int64_t, sim.seed), false},
    {"sim", "orbit_dropout_after_s", ValueType::FLOAT, "s", 0.0, 1e9, ANY, 0.0,
     "fault injection: the simulator side stops publishing adcs/orbit this many simulated "
     "seconds after the start; 0 = never",
     MAGCAL_BIND(double, sim.orbitDropoutAfter_s), false},
    {"sim", "sensor_dead_after_s", ValueType::FLOAT, "s", 0.0, 1e9, ANY, 0.0,
     "fault injection: the emulated sensor bus dies (every read fails) this many simulated "
     "seconds after the start; 0 = never",
     MAGCAL_BIND(double, sim.sensorDeadAfter_s), false},
    {"sim", "orbit_frame", ValueType::STRING, "-", 0, 0, ORBIT_FRAMES, std::string_view{"gcrs"},
     "frame in which the simulator side publishes adcs/orbit (exercises the daemon's TEME and "
     "ITRS input paths)",
     MAGCAL_BIND(std::string, sim.orbitFrame), false},
    {"sim", "epoch", ValueType::STRING, "-", 0, 0, SIM_EPOCHS, std::string_view{"scenario"},
     "start time of the simulation: the scenario's epoch, or now (wall clock at start-up, so "
     "sample times compare with a subscriber's clock at speed 1: latency benchmarks)",
     MAGCAL_BIND(std::string, sim.epoch), false},
    // [field]
    {"field", "model", ValueType::STRING, "-", 0, 0, ANY, std::string_view{"auto"},
     "reference model: auto (the model valid at the sample time) or a name, e.g. wmm2025",
     MAGCAL_BIND(std::string, field.model), false},
    {"field", "model_dir", ValueType::STRING, "-", 0, 0, ANY, std::string_view{""},
     "directory of the model files; empty = the built-in search path",
     MAGCAL_BIND(std::string, field.modelDir), false},
    {"field", "sigma_ref_nT", ValueType::FLOAT, "nT", 0.0, 10'000.0, ANY, 0.0,
     "1-sigma error of the reference field; 0 = the model's own error model",
     MAGCAL_BIND(double, field.sigmaRef_nT), true},
    {"field", "sigma_sensor_nT", ValueType::FLOAT, "nT", 0.1, 10'000.0, ANY, 15.0,
     "1-sigma sensor noise", MAGCAL_BIND(double, field.sigmaSensor_nT), true},
    // [frames]
    {"frames", "dut1_s", ValueType::FLOAT, "s", -0.9, 0.9, ANY, 0.0, "UT1 - UTC (IERS Bulletin A)",
     MAGCAL_BIND(double, frames.dut1_s), true},
    {"frames", "xp_arcsec", ValueType::FLOAT, "arcsec", -1.0, 1.0, ANY, 0.0, "polar motion x",
     MAGCAL_BIND(double, frames.xp_arcsec), true},
    {"frames", "yp_arcsec", ValueType::FLOAT, "arcsec", -1.0, 1.0, ANY, 0.0, "polar motion y",
     MAGCAL_BIND(double, frames.yp_arcsec), true},
    {"frames", "pn_refresh_s", ValueType::FLOAT, "s", 1.0, 3600.0, ANY, 60.0,
     "refresh interval of the cached precession-nutation matrix",
     MAGCAL_BIND(double, frames.pnRefresh_s), true},
    {"frames", "allow_leap_table_extrapolation", ValueType::BOOL, "-", 0, 0, ANY, true,
     "after the leap-second table ends (liberfa: 2027-01-01) hold the last TAI-UTC instead of "
     "refusing GCRS; an unannounced leap second shifts TT by 1 s, i.e. the precession-nutation "
     "matrix by ~1e-6 arcsec",
     MAGCAL_BIND(bool, frames.allowLeapTableExtrapolation), false},
    // [orbit]
    {"orbit", "staleness_limit_s", ValueType::FLOAT, "s", 0.1, 3600.0, ANY, 10.0,
     "a sample later than the newest orbit state by more than this is rejected (position stale)",
     MAGCAL_BIND(double, orbit.stalenessLimit_s), true},
    {"orbit", "max_gap_s", ValueType::FLOAT, "s", 0.1, 3600.0, ANY, 120.0,
     "two orbit states further apart than this are not interpolated across",
     MAGCAL_BIND(double, orbit.maxGap_s), true},
    {"orbit", "buffer_len", ValueType::INT, "-", 4, 4096, ANY, I{64},
     "orbit states kept for interpolation", MAGCAL_BIND(std::int64_t, orbit.bufferLen), false},
    {"orbit", "hk_staleness_limit_s", ValueType::FLOAT, "s", 0.1, 3600.0, ANY, 5.0,
     "housekeeping older than this is treated as missing",
     MAGCAL_BIND(double, orbit.hkStalenessLimit_s), true},
    // [calibration]
    {"calibration", "model", ValueType::STRING, "-", 0, 0, MODELS, std::string_view{"sym"},
     "calibration model: bias (3), diag (6, the paper's), sym (9)",
     MAGCAL_BIND(std::string, calibration.model), false},
    {"calibration", "estimators", ValueType::STRING_LIST, "-", 0, 0, ESTIMATORS,
     L{ESTIMATORS_DEFAULT}, "online estimators to run (the first one feeds the policy)",
     MAGCAL_BIND(std::vector<std::string>, calibration.estimators), false},
    {"calibration", "sgd_rate_gain", ValueType::FLOAT, "1/nT^2", 1e-20, 1.0, ANY, 1e-11,
     "SGD learning rate of the gains (paper Table 1, batch 1)",
     MAGCAL_BIND(double, calibration.sgdRateGain), true},
    {"calibration", "sgd_rate_bias", ValueType::FLOAT, "-", 1e-12, 1.0, ANY, SGD.biasLearningRate,
     "SGD learning rate of the biases (paper Table 1)",
     MAGCAL_BIND(double, calibration.sgdRateBias), true},
    {"calibration", "batch_size", ValueType::INT, "-", 1, 1000, ANY, I{SGD.batchSize},
     "SGD mini-batch size", MAGCAL_BIND(std::int64_t, calibration.batchSize), true},
    {"calibration", "holdout_every", ValueType::INT, "-", 2, 1000, ANY, I{POLICY.holdoutEvery},
     "every k-th accepted sample is held out for validation",
     MAGCAL_BIND(std::int64_t, calibration.holdoutEvery), false},
    {"calibration", "reject_fraction", ValueType::FLOAT, "-", 0.01, 1.0, ANY, 0.25,
     "reject a sample whose |B| differs from |B_ref| by more than this fraction (paper: 0.25)",
     MAGCAL_BIND(double, calibration.rejectFraction), true},
    {"calibration", "hk_channels", ValueType::STRING_LIST, "-", 0, 0, L{HK_CHANNEL_NAMES}, L{},
     "housekeeping regressors of the +hk model (bias terms c_k per channel, in nT per channel "
     "unit, after Springmann & Cutler), at most 4; empty = the model without hk terms",
     MAGCAL_BIND(std::vector<std::string>, calibration.hkChannels), false},
    {"calibration", "payload_screen", ValueType::STRING, "-", 0, 0, PAYLOAD_SCREENS,
     std::string_view{"auto"},
     "the paper's rule (reject samples with payload current on): auto = on unless "
     "payload_current_A is in hk_channels (then its bias is modelled and the samples kept)",
     MAGCAL_BIND(std::string, calibration.payloadScreen), false},
    {"calibration", "cold_start_window_s", ValueType::FLOAT, "s", 0.0, 1e6, ANY, 5700.0,
     "cold start (no persisted and no ground set): collect this long of samples that pass the "
     "physical checks, then find a first set from them alone (start-free bootstrap); about one "
     "orbit at 500 km; 0 = off",
     MAGCAL_BIND(double, calibration.coldStartWindow_s), false},
    {"calibration", "cold_start_max_samples", ValueType::INT, "-", 100, 1'000'000, ANY, I{20'000},
     "capacity of the cold-start window (128 bytes each, allocated at start-up); a faster "
     "sensor is thinned to at most this many samples over the window",
     MAGCAL_BIND(std::int64_t, calibration.coldStartMaxSamples), false},
    // [policy]
    {"policy", "mode", ValueType::STRING, "-", 0, 0, MODES, std::string_view{"auto"},
     "auto: activate on validation improvement; manual: wait for ground; frozen: no learning",
     MAGCAL_BIND(std::string, policy.mode), true},
    {"policy", "gain_min", ValueType::FLOAT, "-", 0.01, 100.0, ANY, POLICY.bounds.gainMin,
     "lower bound on every diagonal gain", MAGCAL_BIND(double, policy.gainMin), true},
    {"policy", "gain_max", ValueType::FLOAT, "-", 0.01, 100.0, ANY, POLICY.bounds.gainMax,
     "upper bound on every diagonal gain", MAGCAL_BIND(double, policy.gainMax), true},
    {"policy", "off_diagonal_max", ValueType::FLOAT, "-", 0.0, 1.0, ANY, POLICY.bounds.offDiagMax,
     "bound on |off-diagonal| soft-iron terms", MAGCAL_BIND(double, policy.offDiagMax), true},
    {"policy", "offset_max_nT", ValueType::FLOAT, "nT", 0.0, 2'000'000.0, ANY,
     POLICY.bounds.offsetMax_nT, "bound on |offset| of every axis (200 uT)",
     MAGCAL_BIND(double, policy.offsetMax_nT), true},
    {"policy", "max_gain_change", ValueType::FLOAT, "-", 0.0, 10.0, ANY,
     POLICY.bounds.maxGainChange, "largest change of any gain in one activation",
     MAGCAL_BIND(double, policy.maxGainChange), true},
    {"policy", "max_offset_change_nT", ValueType::FLOAT, "nT", 0.0, 2'000'000.0, ANY,
     POLICY.bounds.maxOffsetChange_nT, "largest change of any offset in one activation",
     MAGCAL_BIND(double, policy.maxOffsetChange_nT), true},
    {"policy", "rollback_margin", ValueType::FLOAT, "-", 0.0, 10.0, ANY, POLICY.rollbackMargin,
     "roll back when validation error rises by more than this fraction after an activation",
     MAGCAL_BIND(double, policy.rollbackMargin), true},
    {"policy", "min_validation_samples", ValueType::INT, "-", 1, 1'000'000, ANY,
     I{POLICY.minValidationSamples},
     "held-out samples needed before an activation or rollback decision",
     MAGCAL_BIND(std::int64_t, policy.minValidationSamples), true},
    {"policy", "max_condition_number", ValueType::FLOAT, "-", 1.0, 1e12, ANY,
     POLICY.maxConditionNumber, "observability gate: no activation above this condition number",
     MAGCAL_BIND(double, policy.maxConditionNumber), true},
    {"policy", "hk_coeff_max_nT", ValueType::FLOAT, "nT", 0.0, 1e7, ANY,
     POLICY.bounds.hkCoeffMax_nT, "bound on |hk coefficient| of every term (nT per channel unit)",
     MAGCAL_BIND(double, policy.hkCoeffMax_nT), true},
    {"policy", "min_improvement", ValueType::FLOAT, "-", 0.0, 0.9, ANY, POLICY.minImprovement,
     "a learned set wins when its held-out rms is below (1 - this) x the active set's",
     MAGCAL_BIND(double, policy.minImprovement), true},
    {"policy", "rollback_window", ValueType::INT, "-", 0, 1'000'000, ANY, I{POLICY.rollbackWindow},
     "held-out samples watched after an activation before the rollback decision; 0 = "
     "min_validation_samples",
     MAGCAL_BIND(std::int64_t, policy.rollbackWindow), true},
    {"policy", "require_observability", ValueType::BOOL, "-", 0, 0, ANY,
     POLICY.requireObservability, "no learned set is activated before a first observability report",
     MAGCAL_BIND(bool, policy.requireObservability), true},
    {"policy", "max_compare_orbits", ValueType::INT, "-", 1, 100, ANY, I{POLICY.maxCompareOrbits},
     "largest N of `compare A B --orbits N`", MAGCAL_BIND(std::int64_t, policy.maxCompareOrbits),
     true},
    {"policy", "compare_orbit_timeout_s", ValueType::FLOAT, "s", 60.0, 1e6, ANY,
     POLICY.compareOrbitTimeout_s,
     "a comparison without valid adcs/orbit input for this long (sample time) is aborted",
     MAGCAL_BIND(double, policy.compareOrbitTimeout_s), true},
    {"policy", "first_set_gain_min", ValueType::FLOAT, "-", 0.01, 100.0, ANY,
     POLICY.firstSet.gainMin,
     "lower bound on every diagonal gain of a first set (cold start: no parent set to bound "
     "the change against)",
     MAGCAL_BIND(double, policy.firstSetGainMin), true},
    {"policy", "first_set_gain_max", ValueType::FLOAT, "-", 0.01, 100.0, ANY,
     POLICY.firstSet.gainMax, "upper bound on every diagonal gain of a first set (cold start)",
     MAGCAL_BIND(double, policy.firstSetGainMax), true},
    {"policy", "first_set_offset_max_nT", ValueType::FLOAT, "nT", 0.0, 2'000'000.0, ANY,
     POLICY.firstSet.offsetMax_nT,
     "bound on |offset| of every axis of a first set (cold start): the sensor's range",
     MAGCAL_BIND(double, policy.firstSetOffsetMax_nT), true},
    {"policy", "change_false_alarm_interval_orbits", ValueType::FLOAT, "orbit", 0.0, 1e6, ANY,
     100.0,
     "change detection: mean interval between false alarms on an unchanged calibration (the "
     "CUSUM threshold is derived from it); 0 = off",
     MAGCAL_BIND(double, policy.changeFalseAlarmInterval_orbits), false},
    {"policy", "change_arm_samples", ValueType::INT, "-", 30, 1'000'000, ANY, I{300},
     "the change detector arms after this many accepted samples without an alarm on the "
     "active set (after the start or a new active set)",
     MAGCAL_BIND(std::int64_t, policy.changeArmSamples), false},
    {"policy", "change_arm_orbits", ValueType::FLOAT, "orbit", 0.0, 100.0, ANY, 1.0,
     "...and over at least this many orbits (a set in control over an orbit has seen its "
     "geometry); a learned set activated as a refinement of an armed one keeps it armed",
     MAGCAL_BIND(double, policy.changeArmOrbits), false},
    {"policy", "change_settle_s", ValueType::FLOAT, "s", 0.0, 1e6, ANY, POLICY.changeSettle_s,
     "auto mode: the first validation window after a detected change starts this long after it "
     "(the estimators re-learn meanwhile)",
     MAGCAL_BIND(double, policy.changeSettle_s), false},
    // [state]
    {"state", "dir", ValueType::STRING, "-", 0, 0, ANY, std::string_view{""},
     "state directory; empty = $STATE_DIRECTORY (systemd), else /var/lib/magcald",
     MAGCAL_BIND(std::string, state.dir), false},
    {"state", "history_len", ValueType::INT, "-", 1, 1000, ANY, static_cast<I>(POLICY.historyLen),
     "parameter sets kept in the history", MAGCAL_BIND(std::int64_t, state.historyLen), false},
    {"state", "command_history_len", ValueType::INT, "-", 1, 100'000, ANY,
     static_cast<I>(POLICY.commandHistoryLen), "command ids remembered for idempotency",
     MAGCAL_BIND(std::int64_t, state.commandHistoryLen), false},
    {"state", "checkpoint_s", ValueType::FLOAT, "s", 1.0, 86'400.0, ANY, 60.0,
     "interval between estimator-state checkpoints", MAGCAL_BIND(double, state.checkpoint_s), true},
    // [dds]
    {"dds", "domain", ValueType::INT, "-", 0, 230, ANY, I{0},
     "DDS domain id (at most 230: the RTPS ports 7400 + 250·id + 11 + 2·participant stay below "
     "65536 for 312 participants)",
     MAGCAL_BIND(std::int64_t, dds.domain), false},
    {"dds", "config_file", ValueType::STRING, "-", 0, 0, ANY, std::string_view{""},
     "Cyclone DDS XML; empty = $CYCLONEDDS_URI", MAGCAL_BIND(std::string, dds.configFile), false},
    {"dds", "sensor_id", ValueType::INT, "-", 0, 65535, ANY, I{0},
     "sensor id (the key of magcal/params)", MAGCAL_BIND(std::int64_t, dds.sensorId), false},
    {"dds", "status_rate_hz", ValueType::FLOAT, "Hz", 0.01, 100.0, ANY, 1.0,
     "magcal/status publication rate", MAGCAL_BIND(double, dds.statusRate_hz), true},
    {"dds", "ros2_rate_hz", ValueType::FLOAT, "Hz", 0.0, 1000.0, ANY, 10.0,
     "ROS 2 magnetic_field publication rate; 0 = off", MAGCAL_BIND(double, dds.ros2Rate_hz), true},
    {"dds", "publish_raw", ValueType::BOOL, "-", 0, 0, ANY, true, "publish magcal/raw",
     MAGCAL_BIND(bool, dds.publishRaw), true},
    // [realtime]
    {"realtime", "sched_fifo", ValueType::BOOL, "-", 0, 0, ANY, false,
     "run the sample loop under SCHED_FIFO", MAGCAL_BIND(bool, realtime.schedFifo), false},
    {"realtime", "priority", ValueType::INT, "-", 1, 99, ANY, I{50},
     "SCHED_FIFO priority (the unit's LimitRTPRIO=60 caps it for an unprivileged user)",
     MAGCAL_BIND(std::int64_t, realtime.priority), false},
    {"realtime", "mlockall", ValueType::BOOL, "-", 0, 0, ANY, false,
     "lock all memory (MCL_CURRENT|MCL_FUTURE|MCL_ONFAULT)", MAGCAL_BIND(bool, realtime.mlockall),
     false},
    {"realtime", "cpu", ValueType::INT, "-", -1, 1023, ANY, I{-1},
     "CPU the sample loop is pinned to; -1 = no pinning", MAGCAL_BIND(std::int64_t, realtime.cpu),
     false},
    {"realtime", "spin_us", ValueType::FLOAT, "us", 0.0, 1000.0, ANY, 0.0,
     "busy-poll this long before a sample is due (the DRDY edge, or the emulator's pacing) instead "
     "of sleeping through it: less wake-up latency for up to 2 x spin_us of CPU per sample; "
     "0 = sleep",
     MAGCAL_BIND(double, realtime.spin_us), false},
    {"realtime", "spin_adaptive", ValueType::BOOL, "-", 0, 0, ANY, false,
     "spin only as long before a sample as this machine's timed wake-ups need: the lead is the "
     "95th percentile of the last 128 measured wake-up latenesses + 10 us, at most spin_us",
     MAGCAL_BIND(bool, realtime.spinAdaptive), false},
    // [log]
    {"log", "level", ValueType::STRING, "-", 0, 0, LEVELS, std::string_view{"info"},
     "lowest level logged", MAGCAL_BIND(std::string, log.level), true},
};

#undef MAGCAL_BIND

template <typename E, std::size_t N>
E choiceOf(std::string_view value, const std::string_view (&names)[N], const E (&kinds)[N]) {
    for (std::size_t i = 0; i < N; ++i) {
        if (names[i] == value) {
            return kinds[i];
        }
    }
    return kinds[0];
}

constexpr SensorDriver DRIVER_KINDS[] = {SensorDriver::RM3100, SensorDriver::EMULATOR,
                                         SensorDriver::RM3100_EMULATED};
constexpr calib::ModelKind MODEL_KINDS[] = {calib::ModelKind::BIAS, calib::ModelKind::DIAG,
                                            calib::ModelKind::SYM};
constexpr policy::Mode MODE_KINDS[] = {policy::Mode::AUTO, policy::Mode::MANUAL,
                                       policy::Mode::FROZEN};
constexpr PayloadScreen PAYLOAD_SCREEN_KINDS[] = {PayloadScreen::AUTO, PayloadScreen::ON,
                                                  PayloadScreen::OFF};
constexpr OrbitFrame ORBIT_FRAME_KINDS[] = {OrbitFrame::GCRS, OrbitFrame::TEME, OrbitFrame::ITRS};
constexpr SimEpoch SIM_EPOCH_KINDS[] = {SimEpoch::SCENARIO, SimEpoch::NOW};
constexpr LogLevel LEVEL_KINDS[] = {LogLevel::DEBUG, LogLevel::INFO, LogLevel::NOTICE,
                                    LogLevel::WARNING, LogLevel::ERROR};

}  // namespace

std::span<const ParamSpec> configSchema() noexcept {
    return SCHEMA;
}

void resolveChoices(Config& cfg) {
    cfg.sensor.driverKind = choiceOf(cfg.sensor.driver, DRIVERS, DRIVER_KINDS);
    cfg.sim.orbitFrameKind = choiceOf(cfg.sim.orbitFrame, ORBIT_FRAMES, ORBIT_FRAME_KINDS);
    cfg.sim.epochKind = choiceOf(cfg.sim.epoch, SIM_EPOCHS, SIM_EPOCH_KINDS);
    CalibrationConfig& cal = cfg.calibration;
    cal.modelKind = choiceOf(cal.model, MODELS, MODEL_KINDS);
    cal.runs = EstimatorRuns{};
    for (std::size_t i = 0; i < cal.estimators.size(); ++i) {
        const std::string& e = cal.estimators[i];
        cal.runs.sgd = cal.runs.sgd || e == "sgd";
        cal.runs.sgdPre = cal.runs.sgdPre || e == "sgd-pre";
        cal.runs.rls = cal.runs.rls || e == "rls";
        cal.runs.ekf = cal.runs.ekf || e == "ekf";
        cal.runs.rlsFirst = cal.runs.rlsFirst || (i == 0 && e == "rls");
        cal.runs.ekfFirst = cal.runs.ekfFirst || (i == 0 && e == "ekf");
    }
    cal.hkChannelIds.clear();
    for (const auto& name : cal.hkChannels) {
        cal.hkChannelIds.push_back(hkChannelFromName(name));
    }
    cal.payloadScreenKind = choiceOf(cal.payloadScreen, PAYLOAD_SCREENS, PAYLOAD_SCREEN_KINDS);
    cfg.policy.modeKind = choiceOf(cfg.policy.mode, MODES, MODE_KINDS);
    cfg.log.levelValue = choiceOf(cfg.log.level, LEVELS, LEVEL_KINDS);
}

}  // namespace magcal::daemon
