// SPDX-License-Identifier: Apache-2.0
#include "app/config.hpp"

#include "calib/sgd.hpp"
#include "rm3100/rm3100.hpp"

#include <cmath>
#include <fstream>
#include <set>
#include <sstream>

#include <gtest/gtest.h>

namespace magcal::daemon {
namespace {

std::string parseError(std::string_view text) {
    auto r = parseConfig(text, "test.toml");
    EXPECT_FALSE(r.has_value()) << "expected an error for:\n" << text;
    return r ? std::string{} : r.error().message;
}

TEST(ConfigSchema, EveryKeyHasTypeUnitRangeDefaultAndDescription) {
    std::set<std::string> keys;
    ASSERT_FALSE(configSchema().empty());
    for (const auto& spec : configSchema()) {
        SCOPED_TRACE(spec.key());
        EXPECT_TRUE(keys.insert(spec.key()).second) << "duplicate key";
        EXPECT_FALSE(spec.unit.empty());
        EXPECT_GT(spec.description.size(), 10U);
        EXPECT_EQ(spec.description.find('\n'), std::string_view::npos) << "one line";
        if (spec.type == ValueType::INT || spec.type == ValueType::FLOAT) {
            EXPECT_LT(spec.min, spec.max);
        }
        // The default type matches the key's type.
        switch (spec.type) {
            case ValueType::BOOL:
                EXPECT_TRUE(std::holds_alternative<bool>(spec.defaultValue));
                break;
            case ValueType::INT:
                EXPECT_TRUE(std::holds_alternative<std::int64_t>(spec.defaultValue));
                break;
            case ValueType::FLOAT:
                EXPECT_TRUE(std::holds_alternative<double>(spec.defaultValue));
                break;
            case ValueType::STRING:
                EXPECT_TRUE(std::holds_alternative<std::string_view>(spec.defaultValue));
                break;
            case ValueType::STRING_LIST:
                EXPECT_TRUE(
                    std::holds_alternative<std::span<const std::string_view>>(spec.defaultValue));
                break;
            case ValueType::FLOAT_LIST:
                EXPECT_TRUE(std::holds_alternative<std::span<const double>>(spec.defaultValue));
                EXPECT_LT(spec.min, spec.max);
                break;
        }
    }
    for (const char* required : {"sensor.driver",
                                 "sensor.spi_device",
                                 "sensor.spi_mode",
                                 "sensor.speed_hz",
                                 "sensor.drdy_chip",
                                 "sensor.drdy_line",
                                 "sensor.cycle_count",
                                 "sensor.tmrc",
                                 "sim.scenario",
                                 "sim.speed",
                                 "sim.seed",
                                 "field.model",
                                 "field.model_dir",
                                 "frames.dut1_s",
                                 "frames.xp_arcsec",
                                 "frames.yp_arcsec",
                                 "frames.pn_refresh_s",
                                 "orbit.staleness_limit_s",
                                 "calibration.model",
                                 "calibration.estimators",
                                 "calibration.holdout_every",
                                 "policy.mode",
                                 "policy.gain_min",
                                 "policy.gain_max",
                                 "policy.off_diagonal_max",
                                 "policy.offset_max_nT",
                                 "policy.rollback_margin",
                                 "policy.hk_coeff_max_nT",
                                 "policy.min_improvement",
                                 "policy.rollback_window",
                                 "policy.require_observability",
                                 "policy.max_compare_orbits",
                                 "policy.compare_orbit_timeout_s",
                                 "sensor.dcm_body_sensor",
                                 "state.dir",
                                 "state.history_len",
                                 "dds.domain",
                                 "dds.config_file",
                                 "dds.sensor_id",
                                 "realtime.sched_fifo",
                                 "realtime.priority",
                                 "realtime.mlockall",
                                 "log.level"}) {
        EXPECT_NE(findParam(required), nullptr) << required;
    }
}

TEST(ConfigSchema, DefaultsAreValidAndMatchTheIssue) {
    const Config cfg = defaultConfig();
    ASSERT_TRUE(validateConfig(cfg).has_value()) << validateConfig(cfg).error().message;
    EXPECT_EQ(cfg.sensor.driver, "emulator");
    EXPECT_EQ(cfg.sensor.cycleCount, 200);
    EXPECT_EQ(cfg.sensor.tmrc, 0x95);
    EXPECT_DOUBLE_EQ(cfg.policy.gainMin, 0.5);
    EXPECT_DOUBLE_EQ(cfg.policy.gainMax, 2.0);
    EXPECT_DOUBLE_EQ(cfg.policy.offDiagMax, 0.2);
    EXPECT_DOUBLE_EQ(cfg.policy.offsetMax_nT, 200'000.0);
    EXPECT_EQ(cfg.calibration.estimators, (std::vector<std::string>{"sgd-pre", "rls"}));
    EXPECT_DOUBLE_EQ(cfg.calibration.sgdRateGain, 1e-11);
    EXPECT_DOUBLE_EQ(cfg.calibration.sgdRateBias, 1e-2);
    EXPECT_EQ(cfg.log.level, "info");
}

TEST(ConfigParse, EmptyFileGivesDefaults) {
    auto r = parseConfig("", "empty.toml");
    ASSERT_TRUE(r.has_value()) << r.error().message;
    EXPECT_TRUE(diffConfig(*r, defaultConfig()).changed.empty());
}

TEST(ConfigParse, ReadsEveryTypeAndKeepsOtherDefaults) {
    auto r = parseConfig(R"(
[sensor]
driver = "rm3100"
spi_device = "/dev/spidev1.0"
spi_mode = 3
speed_hz = 2000000
drdy_timeout_s = 1        # an integer is accepted for a float key
[calibration]
estimators = ["sgd-pre", "ekf"]
[dds]
publish_raw = false
[policy]
gain_max = 1.5
)",
                         "t.toml");
    ASSERT_TRUE(r.has_value()) << r.error().message;
    EXPECT_EQ(r->sensor.driver, "rm3100");
    EXPECT_EQ(r->sensor.spiDevice, "/dev/spidev1.0");
    EXPECT_EQ(r->sensor.spiMode, 3);
    EXPECT_EQ(r->sensor.speed_hz, 2'000'000);
    EXPECT_DOUBLE_EQ(r->sensor.drdyTimeout_s, 1.0);
    EXPECT_EQ(r->calibration.estimators, (std::vector<std::string>{"sgd-pre", "ekf"}));
    EXPECT_FALSE(r->dds.publishRaw);
    EXPECT_DOUBLE_EQ(r->policy.gainMax, 1.5);
    EXPECT_EQ(r->sensor.cycleCount, 200);  // untouched default
    const auto diff = diffConfig(defaultConfig(), *r);
    EXPECT_EQ(diff.changed.size(), 8U);
}

TEST(ConfigParse, OutOfRangeNamesKeyValueRangeFileAndLine) {
    const auto msg = parseError("[sensor]\n\nspeed_hz = 50000000\n");
    EXPECT_NE(msg.find("test.toml:3"), std::string::npos) << msg;
    EXPECT_NE(msg.find("sensor.speed_hz"), std::string::npos) << msg;
    EXPECT_NE(msg.find("50000000"), std::string::npos) << msg;
    EXPECT_NE(msg.find("[10000, 8000000] Hz"), std::string::npos) << msg;
}

TEST(ConfigParse, FloatOutOfRangeAndNonFiniteAreRejected) {
    auto msg = parseError("[policy]\ngain_min = -1.0\n");
    EXPECT_NE(msg.find("policy.gain_min = -1.0"), std::string::npos) << msg;
    msg = parseError("[sim]\nspeed = nan\n");
    EXPECT_NE(msg.find("sim.speed"), std::string::npos) << msg;
    msg = parseError("[frames]\ndut1_s = inf\n");
    EXPECT_NE(msg.find("frames.dut1_s"), std::string::npos) << msg;
}

TEST(ConfigParse, BadChoiceListsTheAllowedValues) {
    auto msg = parseError("[policy]\nmode = \"yolo\"\n");
    EXPECT_NE(msg.find("policy.mode = \"yolo\""), std::string::npos) << msg;
    EXPECT_NE(msg.find("auto, manual, frozen"), std::string::npos) << msg;
    msg = parseError("[sensor]\nspi_mode = 1\n");
    EXPECT_NE(msg.find("sensor.spi_mode = 1"), std::string::npos) << msg;
    EXPECT_NE(msg.find("one of: 0, 3"), std::string::npos) << msg;
    msg = parseError("[calibration]\nestimators = [\"sgd\", \"magic\"]\n");
    EXPECT_NE(msg.find("\"magic\""), std::string::npos) << msg;
    msg = parseError("[calibration]\nestimators = [\"sgd\", \"sgd\"]\n");
    EXPECT_NE(msg.find("twice"), std::string::npos) << msg;
}

TEST(ConfigParse, UnknownKeysAndSectionsAreErrors) {
    auto msg = parseError("[sensor]\nspeed_hzz = 1000000\n");
    EXPECT_NE(msg.find("unknown key sensor.speed_hzz"), std::string::npos) << msg;
    EXPECT_NE(msg.find("test.toml:2"), std::string::npos) << msg;
    msg = parseError("[sensorr]\ndriver = \"emulator\"\n");
    EXPECT_NE(msg.find("unknown section [sensorr]"), std::string::npos) << msg;
    msg = parseError("top_level = 1\n");
    EXPECT_NE(msg.find("top_level"), std::string::npos) << msg;
}

TEST(ConfigParse, WrongTypeNamesBothTypes) {
    auto msg = parseError("[sensor]\nspeed_hz = \"fast\"\n");
    EXPECT_NE(msg.find("sensor.speed_hz must be an integer, not a string"), std::string::npos)
        << msg;
    msg = parseError("[sensor]\ncycle_count = 200.5\n");
    EXPECT_NE(msg.find("must be an integer, not a float"), std::string::npos) << msg;
    msg = parseError("[dds]\npublish_raw = 1\n");
    EXPECT_NE(msg.find("dds.publish_raw must be a boolean"), std::string::npos) << msg;
    msg = parseError("[calibration]\nestimators = \"sgd\"\n");
    EXPECT_NE(msg.find("an array of strings"), std::string::npos) << msg;
}

TEST(ConfigParse, SyntaxErrorNamesFileAndLine) {
    auto r = parseConfig("[sensor]\ndriver = \n", "broken.toml");
    ASSERT_FALSE(r.has_value());
    EXPECT_EQ(r.error().code, ErrorCode::CORRUPT);
    EXPECT_NE(r.error().message.find("broken.toml:2"), std::string::npos) << r.error().message;
}

TEST(ConfigParse, CrossKeyRulesAreChecked) {
    auto msg = parseError("[policy]\ngain_min = 1.5\ngain_max = 1.2\n");
    EXPECT_NE(msg.find("policy.gain_min"), std::string::npos) << msg;
    EXPECT_NE(msg.find("policy.gain_max"), std::string::npos) << msg;
    msg = parseError("[sensor]\ndriver = \"rm3100\"\nspi_device = \"\"\n");
    EXPECT_NE(msg.find("sensor.spi_device"), std::string::npos) << msg;
}

TEST(ConfigDump, IsValidTomlThatParsesBackToTheDefaults) {
    const std::string dump = dumpConfig(defaultConfig());
    auto r = parseConfig(dump, "dump.toml");
    ASSERT_TRUE(r.has_value()) << r.error().message << "\n" << dump;
    EXPECT_TRUE(diffConfig(*r, defaultConfig()).changed.empty());
    // Every key appears, with a comment giving the unit and the range.
    for (const auto& spec : configSchema()) {
        const std::string line = "\n" + std::string(spec.name) + " = ";
        EXPECT_NE(dump.find(line), std::string::npos) << spec.key();
    }
    EXPECT_NE(dump.find("# unit: Hz; allowed: [10000, 8000000] Hz; default: 1000000"),
              std::string::npos);
    EXPECT_NE(dump.find("[policy]"), std::string::npos);
    EXPECT_NE(dump.find("sgd_rate_gain = 1e-11"), std::string::npos) << dump;
}

TEST(ConfigDump, RoundTripsNonDefaultValues) {
    Config cfg = defaultConfig();
    cfg.sim.scenario = "quote\"and\\backslash";
    cfg.frames.dut1_s = -0.123456789012345;
    cfg.calibration.estimators = {"ekf"};
    cfg.realtime.schedFifo = true;
    auto r = parseConfig(dumpConfig(cfg), "dump.toml");
    ASSERT_TRUE(r.has_value()) << r.error().message;
    EXPECT_TRUE(diffConfig(*r, cfg).changed.empty());
    EXPECT_EQ(r->sim.scenario, cfg.sim.scenario);
    EXPECT_EQ(r->frames.dut1_s, cfg.frames.dut1_s);  // shortest round-trip formatting
}

// The shipped magcald.toml is the flight configuration (the real sensor); simulation is the
// separate magcald-sim.toml, so an installed service never publishes simulated data unasked.
TEST(ConfigDefaultFile, ShippedMagcaldTomlIsValid) {
    const std::string path = std::string(MAGCAL_SOURCE_DIR) + "/systemd/magcald.toml";
    auto r = loadConfigFile(path);
    ASSERT_TRUE(r.has_value()) << r.error().message;
    EXPECT_EQ(r->sensor.driver, "rm3100");
    EXPECT_EQ(r->sensor.driverKind, SensorDriver::RM3100);
    const std::string sim = std::string(MAGCAL_SOURCE_DIR) + "/systemd/magcald-sim.toml";
    auto s = loadConfigFile(sim);
    ASSERT_TRUE(s.has_value()) << s.error().message;
    EXPECT_EQ(s->sensor.driverKind, SensorDriver::EMULATOR);
}

// The shipped file sets only keys of the schema, with the schema's types and ranges (parse),
// and to the schema's default, except the deployment choices the file makes on purpose:
// the driver (the deployment's sensor), and the paper's diag model with plain SGD where the
// schema defaults to sym with sgd-pre. Any other difference is a drift between the two.
TEST(ConfigDefaultFile, ShippedMagcaldTomlSetsTheSchemaDefaultsExceptItsDeploymentChoices) {
    const std::string path = std::string(MAGCAL_SOURCE_DIR) + "/systemd/magcald.toml";
    std::ifstream in(path);
    ASSERT_TRUE(in) << path;
    std::stringstream text;
    text << in.rdbuf();
    auto shipped = parseConfig(text.str(), path);
    ASSERT_TRUE(shipped.has_value()) << shipped.error().message;
    const std::set<std::string> deploymentChoices = {"sensor.driver", "calibration.model",
                                                     "calibration.estimators"};
    const ConfigDiff diff = diffConfig(defaultConfig(), *shipped);
    for (const auto& key : diff.changed) {
        EXPECT_TRUE(deploymentChoices.count(key) == 1)
            << path << ": " << key << " differs from the schema's default";
    }
    // Every key the file sets is a schema key (parseConfig refuses others); and it sets some.
    std::size_t set = 0;
    text.clear();
    text.seekg(0);
    for (std::string line; std::getline(text, line);) {
        set +=
            line.find(" = ") != std::string::npos && !line.empty() && line.front() != '#' ? 1 : 0;
    }
    EXPECT_GT(set, 10U);
}

// Every choice is parsed once into its typed field, from the file, a flag or the defaults.
TEST(ConfigChoices, AreParsedIntoTheirTypedFields) {
    const Config d = defaultConfig();
    EXPECT_EQ(d.sensor.driverKind, SensorDriver::EMULATOR);
    EXPECT_EQ(d.calibration.modelKind, calib::ModelKind::SYM);
    EXPECT_TRUE(d.calibration.runs.sgdPre);
    EXPECT_TRUE(d.calibration.runs.rls);
    EXPECT_FALSE(d.calibration.runs.rlsFirst);
    EXPECT_EQ(d.policy.modeKind, policy::Mode::AUTO);
    EXPECT_EQ(d.log.levelValue, LogLevel::INFO);
    EXPECT_EQ(d.sim.orbitFrameKind, OrbitFrame::GCRS);
    EXPECT_EQ(d.sim.epochKind, SimEpoch::SCENARIO);
    EXPECT_EQ(d.calibration.payloadScreenKind, PayloadScreen::AUTO);
    auto c = parseConfig(
        "[sensor]\ndriver = \"rm3100-emulated\"\n[sim]\norbit_frame = \"teme\"\n"
        "epoch = \"now\"\n[calibration]\nmodel = \"bias\"\nestimators = [\"rls\", \"sgd\"]\n"
        "hk_channels = [\"array_current_A\", \"payload_current_A\"]\npayload_screen = \"off\"\n"
        "[policy]\nmode = \"frozen\"\n[log]\nlevel = \"warning\"\n",
        "choices.toml");
    ASSERT_TRUE(c.has_value()) << c.error().message;
    EXPECT_EQ(c->sensor.driverKind, SensorDriver::RM3100_EMULATED);
    EXPECT_EQ(c->sim.orbitFrameKind, OrbitFrame::TEME);
    EXPECT_EQ(c->sim.epochKind, SimEpoch::NOW);
    EXPECT_EQ(c->calibration.modelKind, calib::ModelKind::BIAS);
    EXPECT_TRUE(c->calibration.runs.rlsFirst);
    EXPECT_TRUE(c->calibration.runs.sgd);
    EXPECT_FALSE(c->calibration.runs.sgdPre);
    EXPECT_EQ(c->calibration.hkChannelIds,
              (std::vector<std::uint32_t>{HK_ARRAY_CURRENT_A, HK_PAYLOAD_CURRENT_A}));
    EXPECT_EQ(c->calibration.payloadScreenKind, PayloadScreen::OFF);
    EXPECT_FALSE(payloadScreenOn(c->calibration));
    EXPECT_EQ(c->policy.modeKind, policy::Mode::FROZEN);
    EXPECT_EQ(c->log.levelValue, LogLevel::WARNING);
    Config f = *c;
    ASSERT_TRUE(setConfigValue(f, "sensor.driver", "rm3100"));
    EXPECT_EQ(f.sensor.driverKind, SensorDriver::RM3100);
    ASSERT_TRUE(setConfigValue(f, "sim.orbit_frame", "itrs"));
    EXPECT_EQ(f.sim.orbitFrameKind, OrbitFrame::ITRS);
}

// The library structs' defaults are the schema's for the keys that configure them.
TEST(ConfigSchema, LibraryDefaultsAreReadFromTheirStructs) {
    const Config d = defaultConfig();
    const policy::PolicyConfig p{};
    EXPECT_EQ(d.policy.gainMin, p.bounds.gainMin);
    EXPECT_EQ(d.policy.maxOffsetChange_nT, p.bounds.maxOffsetChange_nT);
    EXPECT_EQ(d.policy.minValidationSamples, p.minValidationSamples);
    EXPECT_EQ(d.calibration.holdoutEvery, p.holdoutEvery);
    EXPECT_EQ(static_cast<std::size_t>(d.state.historyLen), p.historyLen);
    const rm3100::Rm3100Config r{};
    EXPECT_EQ(d.sensor.cycleCount, r.cycleCount);
    EXPECT_EQ(d.sensor.tmrc, r.tmrc);
    EXPECT_EQ(d.sensor.reinitAfterFaults, r.maxConsecutiveFailures);
    const calib::SgdStreamConfig g{};
    EXPECT_EQ(d.calibration.batchSize, g.batchSize);
    EXPECT_EQ(d.calibration.sgdRateBias, g.biasLearningRate);
}

TEST(ConfigFile, MissingFileIsNotFoundWithThePath) {
    auto r = loadConfigFile("/nonexistent/magcald.toml");
    ASSERT_FALSE(r.has_value());
    EXPECT_EQ(r.error().code, ErrorCode::NOT_FOUND);
    EXPECT_NE(r.error().message.find("/nonexistent/magcald.toml"), std::string::npos);
}

TEST(ConfigSet, OverridesAreValidatedLikeTheFile) {
    Config cfg = defaultConfig();
    ASSERT_TRUE(setConfigValue(cfg, "log.level", "debug").has_value());
    EXPECT_EQ(cfg.log.level, "debug");
    ASSERT_TRUE(setConfigValue(cfg, "sim.speed", "100").has_value());
    EXPECT_DOUBLE_EQ(cfg.sim.speed, 100.0);
    ASSERT_TRUE(setConfigValue(cfg, "calibration.estimators", "sgd,ekf").has_value());
    EXPECT_EQ(cfg.calibration.estimators, (std::vector<std::string>{"sgd", "ekf"}));
    ASSERT_TRUE(setConfigValue(cfg, "realtime.mlockall", "true").has_value());
    EXPECT_TRUE(cfg.realtime.mlockall);

    auto bad = setConfigValue(cfg, "log.level", "loud");
    ASSERT_FALSE(bad.has_value());
    EXPECT_NE(bad.error().message.find("log.level"), std::string::npos);
    EXPECT_EQ(cfg.log.level, "debug");  // unchanged on error
    EXPECT_FALSE(setConfigValue(cfg, "sim.speed", "fast").has_value());
    EXPECT_FALSE(setConfigValue(cfg, "sim.speed", "1e9").has_value());
    EXPECT_FALSE(setConfigValue(cfg, "no.such", "1").has_value());
    EXPECT_FALSE(setConfigValue(cfg, "realtime.mlockall", "yes").has_value());
}

TEST(ConfigStateDir, ConfigWinsThenStateDirectoryThenTheBuiltInPath) {
    Config cfg = defaultConfig();
    EXPECT_EQ(resolveStateDir(cfg, nullptr), "/var/lib/magcald");
    EXPECT_EQ(resolveStateDir(cfg, ""), "/var/lib/magcald");
    EXPECT_EQ(resolveStateDir(cfg, "/var/lib/magcald"), "/var/lib/magcald");
    EXPECT_EQ(resolveStateDir(cfg, "/var/lib/a:/var/lib/b"), "/var/lib/a");
    cfg.state.dir = "/srv/state";
    EXPECT_EQ(resolveStateDir(cfg, "/var/lib/a"), "/srv/state");
}

TEST(ConfigDiff, SeparatesReloadableKeysFromRestartKeys) {
    Config a = defaultConfig();
    Config b = a;
    b.log.level = "debug";          // reloadable
    b.sensor.speed_hz = 2'000'000;  // needs a restart
    const auto diff = diffConfig(a, b);
    EXPECT_EQ(diff.changed, (std::vector<std::string>{"sensor.speed_hz", "log.level"}));
    EXPECT_EQ(diff.needRestart, (std::vector<std::string>{"sensor.speed_hz"}));
}

}  // namespace
}  // namespace magcal::daemon

namespace magcal::daemon {
namespace {

TEST(ConfigPolicyKeys, DefaultsOfTheIssue8Keys) {
    const Config cfg = defaultConfig();
    EXPECT_DOUBLE_EQ(cfg.policy.hkCoeffMax_nT, 100'000.0);
    EXPECT_DOUBLE_EQ(cfg.policy.minImprovement, 0.05);
    EXPECT_EQ(cfg.policy.rollbackWindow, 0);
    EXPECT_TRUE(cfg.policy.requireObservability);
    EXPECT_EQ(cfg.policy.maxCompareOrbits, 16);
    EXPECT_DOUBLE_EQ(cfg.policy.compareOrbitTimeout_s, 10'800.0);
    EXPECT_EQ(cfg.sensor.dcmBodySensor, (std::vector<double>{1, 0, 0, 0, 1, 0, 0, 0, 1}));
}

TEST(ConfigPolicyKeys, DcmBodySensorParsesValidatesAndDumps) {
    auto ok = parseConfig(
        "[sensor]\ndcm_body_sensor = [0, 1, 0, -1, 0, 0, 0, 0, 1]\n"
        "[policy]\nmax_compare_orbits = 3\nrequire_observability = false\n",
        "t.toml");
    ASSERT_TRUE(ok.has_value()) << ok.error().message;
    EXPECT_EQ(ok->sensor.dcmBodySensor, (std::vector<double>{0, 1, 0, -1, 0, 0, 0, 0, 1}));
    EXPECT_EQ(ok->policy.maxCompareOrbits, 3);
    EXPECT_FALSE(ok->policy.requireObservability);
    // The dump writes the array and parses back to the same value.
    auto again = parseConfig(dumpConfig(*ok), "dump.toml");
    ASSERT_TRUE(again.has_value()) << again.error().message;
    EXPECT_EQ(again->sensor.dcmBodySensor, ok->sensor.dcmBodySensor);

    auto shortList = parseConfig("[sensor]\ndcm_body_sensor = [1, 0, 0]\n", "t.toml");
    ASSERT_FALSE(shortList.has_value());
    EXPECT_NE(shortList.error().message.find("9 numbers"), std::string::npos)
        << shortList.error().message;
    auto skew =
        parseConfig("[sensor]\ndcm_body_sensor = [1, 0.1, 0, 0, 1, 0, 0, 0, 1]\n", "t.toml");
    ASSERT_FALSE(skew.has_value());
    EXPECT_NE(skew.error().message.find("not orthonormal"), std::string::npos)
        << skew.error().message;
    auto big = parseConfig("[sensor]\ndcm_body_sensor = [2, 0, 0, 0, 1, 0, 0, 0, 1]\n", "t.toml");
    ASSERT_FALSE(big.has_value());
    EXPECT_NE(big.error().message.find("sensor.dcm_body_sensor[0] = 2"), std::string::npos)
        << big.error().message;
    auto strings = parseConfig("[sensor]\ndcm_body_sensor = [\"a\"]\n", "t.toml");
    ASSERT_FALSE(strings.has_value());
    EXPECT_NE(strings.error().message.find("array of numbers"), std::string::npos);

    Config cfg = defaultConfig();
    ASSERT_TRUE(setConfigValue(cfg, "sensor.dcm_body_sensor", "0,0,1, 0,1,0, -1,0,0").has_value());
    EXPECT_EQ(cfg.sensor.dcmBodySensor, (std::vector<double>{0, 0, 1, 0, 1, 0, -1, 0, 0}));
    EXPECT_FALSE(setConfigValue(cfg, "sensor.dcm_body_sensor", "1,x,0").has_value());
    EXPECT_FALSE(setConfigValue(cfg, "policy.max_compare_orbits", "0").has_value());
    EXPECT_FALSE(setConfigValue(cfg, "policy.min_improvement", "0.95").has_value());
}

}  // namespace
}  // namespace magcal::daemon
