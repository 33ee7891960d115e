// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file config.hpp
/// @brief magcald's configuration: one TOML file, validated against a schema table.
///
/// The schema (`configSchema()`) is the single source of truth: every key has a type, a unit, a
/// range (or a set of allowed values), a default and a one-line description. `Config` holds the
/// typed values; its member initialisers are NOT the defaults — `defaultConfig()` fills it from
/// the schema, so the two cannot drift apart. Where a library struct is configured by a key
/// (policy::PolicyConfig, the driver's Rm3100Config, calib::SgdStreamConfig) the schema reads
/// that struct's default, except for the documented deployment choices (sensor.driver,
/// sensor.drdy_timeout_s, calibration.sgd_rate_gain), whose library default is a generic one.
/// Every choice is parsed once into its typed field (`driverKind`, `modelKind`, ...) when the
/// configuration is built; nothing compares a choice's text after that. `dumpConfig()` prints the
/// schema as valid TOML with comments (`magcald --dump-config`). Parsing fails on the first bad
/// key, naming the key, the value, the allowed range and the file and line; unknown keys are
/// errors.
///
/// Not real-time: parsing allocates. Call it at start-up and on SIGHUP only.

#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "app/log.hpp"
#include "app/orbit_buffer.hpp"
#include "calib/types.hpp"
#include "core/result.hpp"
#include "policy/policy.hpp"

namespace magcal::daemon {

/// `sensor.driver`, parsed.
enum class SensorDriver : std::uint8_t { RM3100, EMULATOR, RM3100_EMULATED };
/// `sim.epoch`, parsed.
enum class SimEpoch : std::uint8_t { SCENARIO, NOW };
/// `calibration.payload_screen`, parsed.
enum class PayloadScreen : std::uint8_t { AUTO, ON, OFF };
/// `calibration.estimators`, parsed: which run, and which one feeds the policy.
struct EstimatorRuns {
    bool sgd{false};
    bool sgdPre{false};
    bool rls{false};
    bool ekf{false};
    bool rlsFirst{false};  ///< `rls` is listed first: its set is the policy's candidate
    bool ekfFirst{false};  ///< `ekf` is listed first: its set is the policy's candidate
};

/// `[sensor]`: which magnetometer and how to talk to it.
struct SensorConfig {
    std::string driver;                 ///< "rm3100" (spidev + gpiod) or "emulator"
    SensorDriver driverKind{};          ///< `driver`, parsed
    std::string spiDevice;              ///< e.g. /dev/spidev0.0
    std::int64_t spiMode{};             ///< SPI mode, 0 or 3
    std::int64_t speed_hz{};            ///< [Hz] SCLK
    std::string drdyChip;               ///< gpiochip name or path
    std::int64_t drdyLine{};            ///< line offset on drdyChip
    std::int64_t cycleCount{};          ///< RM3100 cycle count (all axes)
    std::int64_t tmrc{};                ///< RM3100 TMRC register code (0x92..0x9F)
    double drdyTimeout_s{};             ///< [s] wait for DRDY before a STATUS poll fallback
    std::int64_t reinitAfterFaults{};   ///< consecutive faults before a sensor re-init
    std::vector<double> dcmBodySensor;  ///< [-] 9 numbers, row-major: v_B = DCM · v_S
};

/// `[sim]`: the simulated data source (emulator driver).
struct SimConfig {
    std::string scenario;          ///< scenario name or TOML file path
    double speed{};                ///< [-] time acceleration factor
    std::int64_t seed{};           ///< RNG seed
    double orbitDropoutAfter_s{};  ///< [s] fault injection: stop publishing adcs/orbit; 0 = never
    double sensorDeadAfter_s{};    ///< [s] fault injection: the emulated bus dies; 0 = never
    std::string orbitFrame;        ///< "gcrs" | "teme" | "itrs": frame of the simulated adcs/orbit
    OrbitFrame orbitFrameKind{};   ///< `orbitFrame`, parsed
    std::string epoch;             ///< "scenario" | "now": the simulation's start time
    SimEpoch epochKind{};          ///< `epoch`, parsed
};

/// `[field]`: reference field model.
struct FieldConfig {
    std::string model;        ///< "auto" or a model name (e.g. wmm2025)
    std::string modelDir;     ///< directory of GeographicLib model files; "" = built-in search
    double sigmaRef_nT{};     ///< [nT] reference-field 1σ override; 0 = the model's own figure
    double sigmaSensor_nT{};  ///< [nT] sensor noise 1σ
};

/// `[frames]`: Earth orientation parameters.
struct FramesConfig {
    double dut1_s{};                     ///< [s] UT1 - UTC
    double xp_arcsec{};                  ///< [arcsec] polar motion x
    double yp_arcsec{};                  ///< [arcsec] polar motion y
    double pnRefresh_s{};                ///< [s] precession-nutation cache refresh interval
    bool allowLeapTableExtrapolation{};  ///< hold the last TAI-UTC after the leap table ends
};

/// `[orbit]`: the `adcs/orbit` and `adcs/housekeeping` input buffers.
struct OrbitConfig {
    double stalenessLimit_s{};    ///< [s] max sample time beyond the newest orbit state
    double maxGap_s{};            ///< [s] max spacing of two orbit states interpolated across
    std::int64_t bufferLen{};     ///< orbit states kept
    double hkStalenessLimit_s{};  ///< [s] max age of the housekeeping sample
};

/// `[calibration]`: model and online estimators.
struct CalibrationConfig {
    std::string model;                    ///< bias | diag | sym
    calib::ModelKind modelKind{};         ///< `model`, parsed
    std::vector<std::string> estimators;  ///< subset of sgd, sgd-pre, rls, ekf
    EstimatorRuns runs;                   ///< `estimators`, parsed
    double sgdRateGain{};                 ///< [1/nT^2] SGD learning rate for gains
    double sgdRateBias{};                 ///< [-] SGD learning rate for biases
    std::int64_t batchSize{};             ///< SGD mini-batch size
    std::int64_t holdoutEvery{};          ///< every k-th accepted sample goes to validation
    double rejectFraction{};              ///< [-] |B| vs |B_ref| screening threshold
    /// housekeeping regressor channels of the `+hk` model terms (HK_CHANNEL_NAMES), <= 4;
    /// empty = no hk terms
    std::vector<std::string> hkChannels;
    std::vector<std::uint32_t> hkChannelIds;  ///< `hkChannels` as idl HkChannel ids, in order
    std::string payloadScreen;                ///< auto | on | off: the paper's payload-current rule
    PayloadScreen payloadScreenKind{};        ///< `payloadScreen`, parsed
    /// [s] cold start (no persisted, no ground set): the bootstrap window's length; 0 = off
    double coldStartWindow_s{};
    std::int64_t coldStartMaxSamples{};  ///< the window's capacity (allocated at start-up)
};

/// Whether the paper's payload-current screen applies: `on`, `off`, or `auto` = on unless
/// `payload_current_A` is one of calibration.hk_channels (its bias is then modelled).
bool payloadScreenOn(const CalibrationConfig& c) noexcept;

/// `[policy]`: activation policy and bounds (defaults: policy::PolicyConfig's).
struct PolicyConfig {
    std::string mode;                     ///< auto | manual | frozen
    policy::Mode modeKind{};              ///< `mode`, parsed
    double gainMin{};                     ///< [-] lower bound on diagonal gains
    double gainMax{};                     ///< [-] upper bound on diagonal gains
    double offDiagMax{};                  ///< [-] bound on |off-diagonal| soft-iron terms
    double offsetMax_nT{};                ///< [nT] bound on |offset|
    double maxGainChange{};               ///< [-] max change of a gain per activation
    double maxOffsetChange_nT{};          ///< [nT] max change of an offset per activation
    double rollbackMargin{};              ///< [-] relative validation rise that triggers rollback
    std::int64_t minValidationSamples{};  ///< held-out samples before a decision
    double maxConditionNumber{};          ///< [-] observability gate
    double hkCoeffMax_nT{};               ///< [nT per unit] bound on |hk coefficient|
    double minImprovement{};              ///< [-] relative validation gain a new set must show
    std::int64_t rollbackWindow{};        ///< held-out samples watched after an activation
    bool requireObservability{};          ///< no learned activation before an observability report
    std::int64_t maxCompareOrbits{};      ///< [orbits] largest N of `compare`
    double compareOrbitTimeout_s{};       ///< [s] abort a comparison without orbit input
    double firstSetGainMin{};             ///< [-] first set (cold start): lower gain bound
    double firstSetGainMax{};             ///< [-] first set (cold start): upper gain bound
    double firstSetOffsetMax_nT{};        ///< [nT] first set (cold start): bound on |offset|
    /// [orbits] mean interval between false alarms of the change detector (unchanged
    /// calibration); its threshold is derived from it. 0 = change detection off.
    double changeFalseAlarmInterval_orbits{};
    /// Accepted samples without an alarm on the active set before the detector arms (after the
    /// start or a new active set): a set that does not explain the data never arms it, so the
    /// cold start is not reported as a change. One detection per active set.
    std::int64_t changeArmSamples{};
    /// [orbit] ...and over at least this span of time: a set in control over a whole orbit has
    /// seen the orbit's geometry (field strength, latitude); a set still being learned has
    /// residuals that follow it and would alarm where it changes.
    double changeArmOrbits{};
    /// [s] auto mode: the first validation window after a detection starts this long after it.
    double changeSettle_s{};
};

/// `[state]`: the state store.
struct StateConfig {
    std::string dir;                   ///< "" = $STATE_DIRECTORY, else /var/lib/magcald
    std::int64_t historyLen{};         ///< parameter sets kept in history
    std::int64_t commandHistoryLen{};  ///< command ids kept for idempotency
    double checkpoint_s{};             ///< [s] estimator-state checkpoint interval
};

/// `[dds]`: the DDS layer.
struct DdsConfig {
    std::int64_t domain{};    ///< DDS domain id
    std::string configFile;   ///< Cyclone XML; "" = $CYCLONEDDS_URI
    std::int64_t sensorId{};  ///< @key of the params topic
    double statusRate_hz{};   ///< [Hz] magcal/status rate
    double ros2Rate_hz{};     ///< [Hz] ROS 2 magnetic_field rate; 0 = off
    bool publishRaw{};        ///< publish magcal/raw
};

/// `[realtime]`: scheduling of the sample loop.
struct RealtimeConfig {
    bool schedFifo{};         ///< run the sample loop under SCHED_FIFO
    std::int64_t priority{};  ///< SCHED_FIFO priority
    bool mlockall{};          ///< mlockall(MCL_CURRENT|MCL_FUTURE|MCL_ONFAULT)
    std::int64_t cpu{};       ///< CPU to pin the sample loop to; -1 = no pinning
    double spin_us{};         ///< [µs] busy-poll this long before a sample is due; 0 = sleep
    bool spinAdaptive{};      ///< lead = measured wake-up lateness p95 + 10 µs, ≤ spin_us
};

/// `[log]`.
struct LogConfig {
    std::string level;                    ///< debug | info | notice | warning | error
    LogLevel levelValue{LogLevel::INFO};  ///< `level`, parsed
};

/// The whole configuration. Obtain it from `defaultConfig()` or `parseConfig()`.
struct Config {
    SensorConfig sensor;
    SimConfig sim;
    FieldConfig field;
    FramesConfig frames;
    OrbitConfig orbit;
    CalibrationConfig calibration;
    PolicyConfig policy;
    StateConfig state;
    DdsConfig dds;
    RealtimeConfig realtime;
    LogConfig log;
};

/// Type of a configuration value.
enum class ValueType : std::uint8_t { BOOL, INT, FLOAT, STRING, STRING_LIST, FLOAT_LIST };

/// Human name of a value type, e.g. "integer".
std::string_view toString(ValueType type) noexcept;

/// Typed access to the member a key is bound to (captureless lambdas in the table).
using Binding = std::variant<bool& (*)(Config&), std::int64_t& (*)(Config&), double& (*)(Config&),
                             std::string& (*)(Config&), std::vector<std::string>& (*)(Config&),
                             std::vector<double>& (*)(Config&)>;

/// A default value: the alternative matches the key's type.
using DefaultValue = std::variant<bool, std::int64_t, double, std::string_view,
                                  std::span<const std::string_view>, std::span<const double>>;

/// One key of the schema.
struct ParamSpec {
    std::string_view section;  ///< TOML table, e.g. "sensor"
    std::string_view name;     ///< key in the table, e.g. "speed_hz"
    ValueType type;            ///< value type
    std::string_view unit;     ///< unit ("-" for none)
    double min;                ///< inclusive lower bound (INT, FLOAT, each FLOAT_LIST entry)
    double max;                ///< inclusive upper bound (INT, FLOAT, each FLOAT_LIST entry)
    std::span<const std::string_view> choices;  ///< allowed values; empty = any (within range)
    DefaultValue defaultValue;                  ///< the default
    std::string_view description;               ///< one line
    Binding binding;                            ///< the Config member
    bool reloadable;                            ///< may change on SIGHUP without a restart

    /// "section.name".
    std::string key() const;
};

/// The schema, in dump order. Never empty; keys are unique.
std::span<const ParamSpec> configSchema() noexcept;

/// Look up a key ("section.name"); nullptr if unknown.
const ParamSpec* findParam(std::string_view key) noexcept;

/// The configuration with every key at its default.
Config defaultConfig();

/// Parse every choice's text into its typed field (driverKind, modelKind, runs, hkChannelIds,
/// ...). parseConfig, setConfigValue and defaultConfig do it; call it only after changing a
/// choice's text in a Config directly. Values outside the choices (not validated) map to the
/// first choice.
void resolveChoices(Config& cfg);

/// Parse a TOML document. Keys not given keep their defaults.
/// @param[in] text TOML text
/// @param[in] sourceName file name used in messages (e.g. "/etc/magcald/magcald.toml")
/// @return the configuration, or INVALID_ARGUMENT naming the key, value, range, file and line
///         (syntax errors: CORRUPT with file and line)
Result<Config> parseConfig(std::string_view text, std::string_view sourceName);

/// The longest configuration file read (the shipped one is ~10 KB).
inline constexpr std::size_t CONFIG_FILE_MAX_BYTES = 1U << 20;

/// Read and parse a TOML file (NOT_FOUND / IO_ERROR if unreadable; INVALID_ARGUMENT naming the
/// path for a directory or a file longer than CONFIG_FILE_MAX_BYTES, e.g. /dev/zero).
Result<Config> loadConfigFile(const std::string& path);

/// Set one key from its text form (as on a command line, e.g. `--log-level debug`), validated
/// like the file. Strings are taken verbatim; lists are comma-separated.
Result<void> setConfigValue(Config& cfg, std::string_view key, std::string_view value);

/// Validate a whole Config against the schema (ranges, choices) and cross-key rules
/// (e.g. gainMin < gainMax). parseConfig() calls it.
Result<void> validateConfig(const Config& cfg);

/// The whole schema as TOML: each key with a comment giving its description, unit, range or
/// choices and default, set to its value in `cfg` (the defaults for `--dump-config`).
std::string dumpConfig(const Config& cfg);

/// The state directory: `state.dir` if set, else the first entry of `$STATE_DIRECTORY` (set by
/// systemd's StateDirectory=, colon-separated when several), else /var/lib/magcald.
/// @param[in] stateDirectoryEnv the value of $STATE_DIRECTORY, or nullptr when unset
std::string resolveStateDir(const Config& cfg, const char* stateDirectoryEnv);

/// Which keys differ between two configs, and whether all of them are reloadable.
struct ConfigDiff {
    std::vector<std::string> changed;      ///< keys that differ
    std::vector<std::string> needRestart;  ///< changed keys that are not reloadable
};

/// Compare two configurations key by key (for SIGHUP reload).
ConfigDiff diffConfig(const Config& before, const Config& after);

}  // namespace magcal::daemon
