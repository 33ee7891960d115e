// SPDX-License-Identifier: Apache-2.0
#include "app/config.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <set>
#include <sstream>

#include <toml++/toml.h>

#include "app/orbit_buffer.hpp"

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

// The schema. Ranges are inclusive. Defaults follow design.md / issue 8 / platform-notes §7.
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
    {"sensor", "cycle_count", ValueType::INT, "-", 30, 800, ANY, I{200},
     "RM3100 cycle count on every axis (200: ~75 LSB/uT, ~15 nT noise)",
     MAGCAL_BIND(std::int64_t, sensor.cycleCount), false},
    {"sensor", "tmrc", ValueType::INT, "-", 0x92, 0x9F, ANY, I{0x95},
     "RM3100 TMRC code: 146=600 Hz, 147=300, 148=150, 149=75 (13 ms), 150=37 ... 159=0.075 Hz",
     MAGCAL_BIND(std::int64_t, sensor.tmrc), false},
    {"sensor", "drdy_timeout_s", ValueType::FLOAT, "s", 0.001, 30.0, ANY, 0.05,
     "wait for a DRDY edge before falling back to a STATUS poll",
     MAGCAL_BIND(double, sensor.drdyTimeout_s), false},
    {"sensor", "reinit_after_faults", ValueType::INT, "-", 1, 10'000, ANY, I{10},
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
    {"calibration", "sgd_rate_bias", ValueType::FLOAT, "-", 1e-12, 1.0, ANY, 1e-2,
     "SGD learning rate of the biases (paper Table 1)",
     MAGCAL_BIND(double, calibration.sgdRateBias), true},
    {"calibration", "batch_size", ValueType::INT, "-", 1, 1000, ANY, I{25}, "SGD mini-batch size",
     MAGCAL_BIND(std::int64_t, calibration.batchSize), true},
    {"calibration", "holdout_every", ValueType::INT, "-", 2, 1000, ANY, I{10},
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
    // [policy]
    {"policy", "mode", ValueType::STRING, "-", 0, 0, MODES, std::string_view{"auto"},
     "auto: activate on validation improvement; manual: wait for ground; frozen: no learning",
     MAGCAL_BIND(std::string, policy.mode), true},
    {"policy", "gain_min", ValueType::FLOAT, "-", 0.01, 100.0, ANY, 0.5,
     "lower bound on every diagonal gain", MAGCAL_BIND(double, policy.gainMin), true},
    {"policy", "gain_max", ValueType::FLOAT, "-", 0.01, 100.0, ANY, 2.0,
     "upper bound on every diagonal gain", MAGCAL_BIND(double, policy.gainMax), true},
    {"policy", "off_diagonal_max", ValueType::FLOAT, "-", 0.0, 1.0, ANY, 0.2,
     "bound on |off-diagonal| soft-iron terms", MAGCAL_BIND(double, policy.offDiagMax), true},
    {"policy", "offset_max_nT", ValueType::FLOAT, "nT", 0.0, 2'000'000.0, ANY, 200'000.0,
     "bound on |offset| of every axis (200 uT)", MAGCAL_BIND(double, policy.offsetMax_nT), true},
    {"policy", "max_gain_change", ValueType::FLOAT, "-", 0.0, 10.0, ANY, 0.2,
     "largest change of any gain in one activation", MAGCAL_BIND(double, policy.maxGainChange),
     true},
    {"policy", "max_offset_change_nT", ValueType::FLOAT, "nT", 0.0, 2'000'000.0, ANY, 20'000.0,
     "largest change of any offset in one activation",
     MAGCAL_BIND(double, policy.maxOffsetChange_nT), true},
    {"policy", "rollback_margin", ValueType::FLOAT, "-", 0.0, 10.0, ANY, 0.1,
     "roll back when validation error rises by more than this fraction after an activation",
     MAGCAL_BIND(double, policy.rollbackMargin), true},
    {"policy", "min_validation_samples", ValueType::INT, "-", 1, 1'000'000, ANY, I{200},
     "held-out samples needed before an activation or rollback decision",
     MAGCAL_BIND(std::int64_t, policy.minValidationSamples), true},
    {"policy", "max_condition_number", ValueType::FLOAT, "-", 1.0, 1e12, ANY, 1e4,
     "observability gate: no activation above this condition number",
     MAGCAL_BIND(double, policy.maxConditionNumber), true},
    {"policy", "hk_coeff_max_nT", ValueType::FLOAT, "nT", 0.0, 1e7, ANY, 100'000.0,
     "bound on |hk coefficient| of every term (nT per channel unit)",
     MAGCAL_BIND(double, policy.hkCoeffMax_nT), true},
    {"policy", "min_improvement", ValueType::FLOAT, "-", 0.0, 0.9, ANY, 0.05,
     "a learned set wins when its held-out rms is below (1 - this) x the active set's",
     MAGCAL_BIND(double, policy.minImprovement), true},
    {"policy", "rollback_window", ValueType::INT, "-", 0, 1'000'000, ANY, I{0},
     "held-out samples watched after an activation before the rollback decision; 0 = "
     "min_validation_samples",
     MAGCAL_BIND(std::int64_t, policy.rollbackWindow), true},
    {"policy", "require_observability", ValueType::BOOL, "-", 0, 0, ANY, true,
     "no learned set is activated before a first observability report",
     MAGCAL_BIND(bool, policy.requireObservability), true},
    {"policy", "max_compare_orbits", ValueType::INT, "-", 1, 100, ANY, I{16},
     "largest N of `compare A B --orbits N`", MAGCAL_BIND(std::int64_t, policy.maxCompareOrbits),
     true},
    {"policy", "compare_orbit_timeout_s", ValueType::FLOAT, "s", 60.0, 1e6, ANY, 10'800.0,
     "a comparison without valid adcs/orbit input for this long (sample time) is aborted",
     MAGCAL_BIND(double, policy.compareOrbitTimeout_s), true},
    // [state]
    {"state", "dir", ValueType::STRING, "-", 0, 0, ANY, std::string_view{""},
     "state directory; empty = $STATE_DIRECTORY (systemd), else /var/lib/magcald",
     MAGCAL_BIND(std::string, state.dir), false},
    {"state", "history_len", ValueType::INT, "-", 1, 1000, ANY, I{16},
     "parameter sets kept in the history", MAGCAL_BIND(std::int64_t, state.historyLen), false},
    {"state", "command_history_len", ValueType::INT, "-", 1, 100'000, ANY, I{256},
     "command ids remembered for idempotency", MAGCAL_BIND(std::int64_t, state.commandHistoryLen),
     false},
    {"state", "checkpoint_s", ValueType::FLOAT, "s", 1.0, 86'400.0, ANY, 60.0,
     "interval between estimator-state checkpoints", MAGCAL_BIND(double, state.checkpoint_s), true},
    // [dds]
    {"dds", "domain", ValueType::INT, "-", 0, 232, ANY, I{0}, "DDS domain id",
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

std::string formatDouble(double v) {
    char buf[64];
    auto [end, ec] = std::to_chars(buf, buf + sizeof buf, v);
    std::string s(buf, end);
    if (ec != std::errc{}) {
        return "nan";
    }
    if (s.find_first_of(".eEn") == std::string::npos) {
        s += ".0";  // keep it a TOML float
    }
    return s;
}

std::string formatBound(const ParamSpec& spec, double v) {
    if (spec.type == ValueType::INT) {
        return std::to_string(static_cast<std::int64_t>(v));
    }
    return formatDouble(v);
}

std::string quoteToml(std::string_view s) {
    std::string out = "\"";
    for (char ch : s) {
        switch (ch) {
            case '"':
                out += "\\\"";
                break;
            case '\\':
                out += "\\\\";
                break;
            case '\n':
                out += "\\n";
                break;
            case '\t':
                out += "\\t";
                break;
            default:
                if (static_cast<unsigned char>(ch) < 0x20) {
                    char hex[8];
                    std::snprintf(hex, sizeof hex, "\\u%04x", static_cast<unsigned>(ch));
                    out += hex;
                } else {
                    out += ch;
                }
        }
    }
    return out + "\"";
}

std::string joinChoices(std::span<const std::string_view> choices) {
    std::string out;
    for (std::size_t i = 0; i < choices.size(); ++i) {
        out += (i ? ", " : "");
        out += choices[i];
    }
    return out;
}

std::string rangeText(const ParamSpec& spec) {
    if (!spec.choices.empty()) {
        return "one of: " + joinChoices(spec.choices);
    }
    if (spec.type == ValueType::INT || spec.type == ValueType::FLOAT) {
        std::string r =
            "[" + formatBound(spec, spec.min) + ", " + formatBound(spec, spec.max) + "]";
        if (spec.unit != "-") {
            r += " " + std::string(spec.unit);
        }
        return r;
    }
    if (spec.type == ValueType::BOOL) {
        return "true or false";
    }
    if (spec.type == ValueType::FLOAT_LIST) {
        return "numbers in [" + formatBound(spec, spec.min) + ", " + formatBound(spec, spec.max) +
               "]";
    }
    return "any string";
}

std::string defaultText(const ParamSpec& spec) {
    return std::visit(
        [](const auto& d) -> std::string {
            using D = std::decay_t<decltype(d)>;
            if constexpr (std::is_same_v<D, bool>) {
                return d ? "true" : "false";
            } else if constexpr (std::is_same_v<D, std::int64_t>) {
                return std::to_string(d);
            } else if constexpr (std::is_same_v<D, double>) {
                return formatDouble(d);
            } else if constexpr (std::is_same_v<D, std::string_view>) {
                return quoteToml(d);
            } else if constexpr (std::is_same_v<D, std::span<const double>>) {
                std::string a = "[";
                for (std::size_t i = 0; i < d.size(); ++i) {
                    a += (i ? ", " : "") + formatDouble(d[i]);
                }
                return a + "]";
            } else {
                std::string a = "[";
                for (std::size_t i = 0; i < d.size(); ++i) {
                    a += (i ? ", " : "") + quoteToml(d[i]);
                }
                return a + "]";
            }
        },
        spec.defaultValue);
}

bool isChoice(const ParamSpec& spec, std::string_view v) {
    return spec.choices.empty() ||
           std::find(spec.choices.begin(), spec.choices.end(), v) != spec.choices.end();
}

// Each returns an empty string when the value is acceptable, else why not.
std::string checkInt(const ParamSpec& spec, std::int64_t v) {
    const auto d = static_cast<double>(v);
    if (d < spec.min || d > spec.max || !isChoice(spec, std::to_string(v))) {
        return spec.key() + " = " + std::to_string(v) + " is outside the allowed range " +
               rangeText(spec);
    }
    return {};
}

std::string checkFloat(const ParamSpec& spec, double v) {
    if (!std::isfinite(v) || v < spec.min || v > spec.max) {
        return spec.key() + " = " + formatDouble(v) + " is outside the allowed range " +
               rangeText(spec);
    }
    return {};
}

std::string checkString(const ParamSpec& spec, const std::string& v) {
    if (!isChoice(spec, v)) {
        return spec.key() + " = " + quoteToml(v) + " is not allowed: " + rangeText(spec);
    }
    return {};
}

std::string checkList(const ParamSpec& spec, const std::vector<std::string>& v) {
    std::set<std::string> seen;
    for (const auto& e : v) {
        if (!isChoice(spec, e)) {
            return spec.key() + " contains " + quoteToml(e) +
                   ", which is not allowed: " + rangeText(spec);
        }
        if (!seen.insert(e).second) {
            return spec.key() + " contains " + quoteToml(e) + " twice";
        }
    }
    return {};
}

std::string checkSpec(const ParamSpec& spec, Config& cfg) {
    return std::visit(
        [&](auto bind) -> std::string {
            auto& v = bind(cfg);
            using V = std::decay_t<decltype(v)>;
            if constexpr (std::is_same_v<V, std::int64_t>) {
                return checkInt(spec, v);
            } else if constexpr (std::is_same_v<V, double>) {
                return checkFloat(spec, v);
            } else if constexpr (std::is_same_v<V, std::string>) {
                return checkString(spec, v);
            } else if constexpr (std::is_same_v<V, std::vector<std::string>>) {
                return checkList(spec, v);
            } else if constexpr (std::is_same_v<V, std::vector<double>>) {
                for (std::size_t i = 0; i < v.size(); ++i) {
                    if (!std::isfinite(v[i]) || v[i] < spec.min || v[i] > spec.max) {
                        return spec.key() + "[" + std::to_string(i) + "] = " + formatDouble(v[i]) +
                               " is outside the allowed range " + rangeText(spec);
                    }
                }
                return {};
            } else {
                return {};
            }
        },
        spec.binding);
}

std::string crossCheck(const Config& cfg) {
    if (cfg.policy.gainMin >= cfg.policy.gainMax) {
        return "policy.gain_min = " + formatDouble(cfg.policy.gainMin) +
               " must be below policy.gain_max = " + formatDouble(cfg.policy.gainMax);
    }
    if (cfg.sensor.driver == "rm3100" && cfg.sensor.spiDevice.empty()) {
        return "sensor.spi_device must be set when sensor.driver = \"rm3100\"";
    }
    if (cfg.sensor.driver == "rm3100" && cfg.sensor.drdyChip.empty()) {
        return "sensor.drdy_chip must be set when sensor.driver = \"rm3100\"";
    }
    if (cfg.field.model.empty()) {
        return "field.model must be \"auto\" or a model name, not empty";
    }
    if (cfg.sensor.dcmBodySensor.size() != 9) {
        return "sensor.dcm_body_sensor must have 9 numbers (row-major 3x3), not " +
               std::to_string(cfg.sensor.dcmBodySensor.size());
    }
    for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) {
            double dot = 0.0;  // (D D^T)_rc must be the identity: rows orthonormal
            for (int k = 0; k < 3; ++k) {
                dot += cfg.sensor.dcmBodySensor[static_cast<std::size_t>(3 * r + k)] *
                       cfg.sensor.dcmBodySensor[static_cast<std::size_t>(3 * c + k)];
            }
            if (std::abs(dot - (r == c ? 1.0 : 0.0)) > 1e-6) {
                return "sensor.dcm_body_sensor is not orthonormal: row " + std::to_string(r + 1) +
                       " . row " + std::to_string(c + 1) + " = " + formatDouble(dot);
            }
        }
    }
    if (cfg.calibration.hkChannels.size() > HK_MAX_REGRESSORS) {
        return "calibration.hk_channels has " + std::to_string(cfg.calibration.hkChannels.size()) +
               " channels, at most " + std::to_string(HK_MAX_REGRESSORS) +
               " (idl HK_MAX_TERMS: a set with more could not be published)";
    }
    if (cfg.orbit.maxGap_s < cfg.orbit.stalenessLimit_s) {
        return "orbit.max_gap_s = " + formatDouble(cfg.orbit.maxGap_s) +
               " must not be below orbit.staleness_limit_s = " +
               formatDouble(cfg.orbit.stalenessLimit_s);
    }
    return {};
}

std::string where(std::string_view source, const toml::source_region& region) {
    std::string s(source);
    if (region.begin.line > 0) {
        s += ":" + std::to_string(region.begin.line);
    }
    return s + ": ";
}

std::string_view tomlTypeName(const toml::node& n) {
    switch (n.type()) {
        case toml::node_type::table:
            return "a table";
        case toml::node_type::array:
            return "an array";
        case toml::node_type::string:
            return "a string";
        case toml::node_type::integer:
            return "an integer";
        case toml::node_type::floating_point:
            return "a float";
        case toml::node_type::boolean:
            return "a boolean";
        default:
            return "a date/time";
    }
}

// Assign one TOML node to the spec's member; returns why not, if it cannot.
std::string assignNode(const ParamSpec& spec, const toml::node& node, Config& cfg) {
    const std::string typeErr = spec.key() + " must be " + std::string(toString(spec.type)) +
                                ", not " + std::string(tomlTypeName(node));
    return std::visit(
        [&](auto bind) -> std::string {
            auto& v = bind(cfg);
            using V = std::decay_t<decltype(v)>;
            if constexpr (std::is_same_v<V, bool>) {
                const auto* b = node.as_boolean();
                if (!b) {
                    return typeErr;
                }
                v = b->get();
            } else if constexpr (std::is_same_v<V, std::int64_t>) {
                const auto* i = node.as_integer();
                if (!i) {
                    return typeErr;
                }
                v = i->get();
            } else if constexpr (std::is_same_v<V, double>) {
                if (const auto* f = node.as_floating_point()) {
                    v = f->get();
                } else if (const auto* i = node.as_integer()) {
                    v = static_cast<double>(i->get());
                } else {
                    return typeErr;
                }
            } else if constexpr (std::is_same_v<V, std::string>) {
                const auto* s = node.as_string();
                if (!s) {
                    return typeErr;
                }
                v = s->get();
            } else if constexpr (std::is_same_v<V, std::vector<double>>) {
                const auto* a = node.as_array();
                if (!a) {
                    return typeErr;
                }
                v.clear();
                for (const auto& e : *a) {
                    if (const auto* f = e.as_floating_point()) {
                        v.push_back(f->get());
                    } else if (const auto* i = e.as_integer()) {
                        v.push_back(static_cast<double>(i->get()));
                    } else {
                        return spec.key() + " must be an array of numbers, but has " +
                               std::string(tomlTypeName(e));
                    }
                }
            } else {
                const auto* a = node.as_array();
                if (!a) {
                    return typeErr;
                }
                v.clear();
                for (const auto& e : *a) {
                    const auto* s = e.as_string();
                    if (!s) {
                        return spec.key() + " must be an array of strings, but has " +
                               std::string(tomlTypeName(e));
                    }
                    v.push_back(s->get());
                }
            }
            return {};
        },
        spec.binding);
}

}  // namespace

bool payloadScreenOn(const CalibrationConfig& c) noexcept {
    if (c.payloadScreen == "on" || c.payloadScreen == "off") {
        return c.payloadScreen == "on";
    }
    return std::find(c.hkChannels.begin(), c.hkChannels.end(), "payload_current_A") ==
           c.hkChannels.end();
}

std::string_view toString(ValueType type) noexcept {
    switch (type) {
        case ValueType::BOOL:
            return "a boolean";
        case ValueType::INT:
            return "an integer";
        case ValueType::FLOAT:
            return "a number";
        case ValueType::STRING:
            return "a string";
        case ValueType::STRING_LIST:
            return "an array of strings";
        case ValueType::FLOAT_LIST:
            return "an array of numbers";
    }
    return "?";
}

std::string ParamSpec::key() const {
    return std::string(section) + "." + std::string(name);
}

std::span<const ParamSpec> configSchema() noexcept {
    return SCHEMA;
}

const ParamSpec* findParam(std::string_view key) noexcept {
    for (const auto& spec : SCHEMA) {
        if (key.size() == spec.section.size() + 1 + spec.name.size() &&
            key.substr(0, spec.section.size()) == spec.section && key[spec.section.size()] == '.' &&
            key.substr(spec.section.size() + 1) == spec.name) {
            return &spec;
        }
    }
    return nullptr;
}

Config defaultConfig() {
    Config cfg;
    for (const auto& spec : SCHEMA) {
        std::visit(
            [&](auto bind) {
                auto& v = bind(cfg);
                using V = std::decay_t<decltype(v)>;
                if constexpr (std::is_same_v<V, bool>) {
                    v = std::get<bool>(spec.defaultValue);
                } else if constexpr (std::is_same_v<V, std::int64_t>) {
                    v = std::get<std::int64_t>(spec.defaultValue);
                } else if constexpr (std::is_same_v<V, double>) {
                    v = std::get<double>(spec.defaultValue);
                } else if constexpr (std::is_same_v<V, std::string>) {
                    v = std::string(std::get<std::string_view>(spec.defaultValue));
                } else if constexpr (std::is_same_v<V, std::vector<double>>) {
                    const auto d = std::get<std::span<const double>>(spec.defaultValue);
                    v.assign(d.begin(), d.end());
                } else {
                    v.clear();
                    for (auto e : std::get<std::span<const std::string_view>>(spec.defaultValue)) {
                        v.emplace_back(e);
                    }
                }
            },
            spec.binding);
    }
    return cfg;
}

Result<void> validateConfig(const Config& cfgIn) {
    Config cfg = cfgIn;  // the bindings take a mutable reference
    for (const auto& spec : SCHEMA) {
        if (auto why = checkSpec(spec, cfg); !why.empty()) {
            return fail(ErrorCode::INVALID_ARGUMENT, why);
        }
    }
    if (auto why = crossCheck(cfg); !why.empty()) {
        return fail(ErrorCode::INVALID_ARGUMENT, why);
    }
    return {};
}

Result<Config> parseConfig(std::string_view text, std::string_view sourceName) {
    toml::table root;
    try {
        root = toml::parse(text, sourceName);
    } catch (const toml::parse_error& e) {
        return fail(ErrorCode::CORRUPT, where(sourceName, e.source()) +
                                            "TOML syntax error: " + std::string(e.description()));
    }
    Config cfg = defaultConfig();
    for (const auto& [sectionKey, sectionNode] : root) {
        const std::string section(sectionKey.str());
        const auto* table = sectionNode.as_table();
        const bool known = std::any_of(std::begin(SCHEMA), std::end(SCHEMA),
                                       [&](const ParamSpec& s) { return s.section == section; });
        if (!known) {
            return fail(ErrorCode::INVALID_ARGUMENT, where(sourceName, sectionKey.source()) +
                                                         "unknown section [" + section + "]");
        }
        if (!table) {
            return fail(ErrorCode::INVALID_ARGUMENT,
                        where(sourceName, sectionNode.source()) + section + " must be a table [" +
                            section + "], not " + std::string(tomlTypeName(sectionNode)));
        }
        for (const auto& [key, node] : *table) {
            const std::string full = section + "." + std::string(key.str());
            const ParamSpec* spec = findParam(full);
            if (!spec) {
                return fail(ErrorCode::INVALID_ARGUMENT,
                            where(sourceName, key.source()) + "unknown key " + full);
            }
            std::string why = assignNode(*spec, node, cfg);
            if (why.empty()) {
                why = checkSpec(*spec, cfg);
            }
            if (!why.empty()) {
                return fail(ErrorCode::INVALID_ARGUMENT, where(sourceName, node.source()) + why);
            }
        }
    }
    if (auto why = crossCheck(cfg); !why.empty()) {
        return fail(ErrorCode::INVALID_ARGUMENT, std::string(sourceName) + ": " + why);
    }
    return cfg;
}

Result<Config> loadConfigFile(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) {
        return fail(ErrorCode::NOT_FOUND, "cannot open config file " + path);
    }
    std::ostringstream ss;
    ss << in.rdbuf();
    if (in.bad()) {
        return fail(ErrorCode::IO_ERROR, "cannot read config file " + path);
    }
    return parseConfig(ss.str(), path);
}

Result<void> setConfigValue(Config& cfg, std::string_view key, std::string_view value) {
    const ParamSpec* spec = findParam(key);
    if (!spec) {
        return fail(ErrorCode::INVALID_ARGUMENT, "unknown key " + std::string(key));
    }
    const std::string bad = std::string(key) + " = \"" + std::string(value) + "\" is not " +
                            std::string(toString(spec->type));
    Config next = cfg;
    std::string why = std::visit(
        [&](auto bind) -> std::string {
            auto& v = bind(next);
            using V = std::decay_t<decltype(v)>;
            if constexpr (std::is_same_v<V, bool>) {
                if (value == "true") {
                    v = true;
                } else if (value == "false") {
                    v = false;
                } else {
                    return bad;
                }
            } else if constexpr (std::is_same_v<V, std::int64_t> || std::is_same_v<V, double>) {
                V parsed{};
                const char* first = value.data();
                const char* last = value.data() + value.size();
                auto [ptr, ec] = std::from_chars(first, last, parsed);
                if (ec != std::errc{} || ptr != last || value.empty()) {
                    return bad;
                }
                v = parsed;
            } else if constexpr (std::is_same_v<V, std::string>) {
                v = std::string(value);
            } else if constexpr (std::is_same_v<V, std::vector<double>>) {
                v.clear();
                std::string_view rest = value;
                while (!rest.empty()) {
                    const auto comma = rest.find(',');
                    std::string_view item = rest.substr(0, comma);
                    while (!item.empty() && item.front() == ' ') {
                        item.remove_prefix(1);
                    }
                    double parsed = 0.0;
                    auto [ptr, ec] =
                        std::from_chars(item.data(), item.data() + item.size(), parsed);
                    if (ec != std::errc{} || ptr != item.data() + item.size() || item.empty()) {
                        return bad;
                    }
                    v.push_back(parsed);
                    rest = comma == std::string_view::npos ? std::string_view{}
                                                           : rest.substr(comma + 1);
                }
            } else {
                v.clear();
                std::string_view rest = value;
                while (!rest.empty()) {
                    const auto comma = rest.find(',');
                    v.emplace_back(rest.substr(0, comma));
                    rest = comma == std::string_view::npos ? std::string_view{}
                                                           : rest.substr(comma + 1);
                }
            }
            return {};
        },
        spec->binding);
    if (why.empty()) {
        why = checkSpec(*spec, next);
    }
    if (why.empty()) {
        why = crossCheck(next);
    }
    if (!why.empty()) {
        return fail(ErrorCode::INVALID_ARGUMENT, why);
    }
    cfg = std::move(next);
    return {};
}

std::string dumpConfig(const Config& cfgIn) {
    Config cfg = cfgIn;
    std::string out =
        "# magcald configuration (magcald --dump-config). Every key is optional; a key that is\n"
        "# left out takes the default shown. Unknown keys are errors.\n";
    std::string_view section;
    for (const auto& spec : SCHEMA) {
        if (spec.section != section) {
            section = spec.section;
            out += "\n[" + std::string(section) + "]\n";
        }
        out += "# " + std::string(spec.description) + "\n";
        out += "# unit: " + std::string(spec.unit) + "; allowed: " + rangeText(spec) +
               "; default: " + defaultText(spec);
        out += spec.reloadable ? "; reloadable on SIGHUP\n" : "; needs a restart\n";
        out += std::string(spec.name) + " = ";
        out += std::visit(
            [&](auto bind) -> std::string {
                auto& v = bind(cfg);
                using V = std::decay_t<decltype(v)>;
                if constexpr (std::is_same_v<V, bool>) {
                    return v ? "true" : "false";
                } else if constexpr (std::is_same_v<V, std::int64_t>) {
                    return std::to_string(v);
                } else if constexpr (std::is_same_v<V, double>) {
                    return formatDouble(v);
                } else if constexpr (std::is_same_v<V, std::string>) {
                    return quoteToml(v);
                } else if constexpr (std::is_same_v<V, std::vector<double>>) {
                    std::string a = "[";
                    for (std::size_t i = 0; i < v.size(); ++i) {
                        a += (i ? ", " : "") + formatDouble(v[i]);
                    }
                    return a + "]";
                } else {
                    std::string a = "[";
                    for (std::size_t i = 0; i < v.size(); ++i) {
                        a += (i ? ", " : "") + quoteToml(v[i]);
                    }
                    return a + "]";
                }
            },
            spec.binding);
        out += "\n";
    }
    return out;
}

std::string resolveStateDir(const Config& cfg, const char* stateDirectoryEnv) {
    if (!cfg.state.dir.empty()) {
        return cfg.state.dir;
    }
    if (stateDirectoryEnv != nullptr && stateDirectoryEnv[0] != '\0') {
        const std::string_view env(stateDirectoryEnv);
        return std::string(env.substr(0, env.find(':')));
    }
    return "/var/lib/magcald";
}

ConfigDiff diffConfig(const Config& beforeIn, const Config& afterIn) {
    Config before = beforeIn;
    Config after = afterIn;
    ConfigDiff diff;
    for (const auto& spec : SCHEMA) {
        const bool same =
            std::visit([&](auto bind) { return bind(before) == bind(after); }, spec.binding);
        if (!same) {
            diff.changed.push_back(spec.key());
            if (!spec.reloadable) {
                diff.needRestart.push_back(spec.key());
            }
        }
    }
    return diff;
}

}  // namespace magcal::daemon
