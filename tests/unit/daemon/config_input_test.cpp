// SPDX-License-Identifier: Apache-2.0
// What magcald's configuration refuses at its boundary: a path that is not a regular file of
// bounded size, and a body-to-sensor DCM that is a reflection.
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "app/config.hpp"

namespace magcal::daemon {
namespace {

namespace fs = std::filesystem;

fs::path scratch(const std::string& name) {
    const fs::path p = fs::path(MAGCAL_BINARY_DIR) / "test-tmp" / "config_input" / name;
    fs::remove_all(p);
    fs::create_directories(p.parent_path());
    return p;
}

TEST(ConfigInput, ADirectoryIsAnErrorNamingThePathNotTheDefaults) {
    const fs::path dir = scratch("a-directory");
    fs::create_directories(dir);
    const auto r = loadConfigFile(dir.string());
    ASSERT_FALSE(r.has_value()) << "a directory was read as an empty configuration";
    EXPECT_EQ(r.error().code, ErrorCode::INVALID_ARGUMENT);
    EXPECT_NE(r.error().message.find(dir.string()), std::string::npos) << r.error().message;
    EXPECT_NE(r.error().message.find("directory"), std::string::npos) << r.error().message;
}

TEST(ConfigInput, DevZeroIsReadBoundedAndRefused) {
    if (!fs::exists("/dev/zero")) {
        GTEST_SKIP() << "/dev/zero does not exist here";
    }
    const auto r = loadConfigFile("/dev/zero");
    ASSERT_FALSE(r.has_value());
    EXPECT_NE(r.error().message.find("/dev/zero"), std::string::npos) << r.error().message;
    EXPECT_NE(r.error().message.find(std::to_string(CONFIG_FILE_MAX_BYTES)), std::string::npos)
        << r.error().message;
}

TEST(ConfigInput, AFileJustAboveTheLimitIsRefusedAndOneBelowIsParsed) {
    const fs::path big = scratch("big.toml");
    {
        std::ofstream out(big);
        out << std::string(CONFIG_FILE_MAX_BYTES + 1, '#');  // one long comment line
    }
    ASSERT_FALSE(loadConfigFile(big.string()).has_value());
    {
        std::ofstream out(big, std::ios::trunc);
        out << "# " << std::string(CONFIG_FILE_MAX_BYTES - 100, 'x')
            << "\n[log]\nlevel = \"debug\"\n";
    }
    const auto ok = loadConfigFile(big.string());
    ASSERT_TRUE(ok.has_value()) << ok.error().message;
    EXPECT_EQ(ok->log.level, "debug");
}

TEST(ConfigInput, AMissingFileIsNotFound) {
    const auto r = loadConfigFile(scratch("missing.toml").string());
    ASSERT_FALSE(r.has_value());
    EXPECT_EQ(r.error().code, ErrorCode::NOT_FOUND);
}

TEST(ConfigInput, AReflectionDcmIsRefusedARotationAccepted) {
    // Orthonormal rows, determinant -1: a mirror, not an attitude.
    const auto mirror =
        parseConfig("[sensor]\ndcm_body_sensor = [1, 0, 0, 0, 1, 0, 0, 0, -1]\n", "t.toml");
    ASSERT_FALSE(mirror.has_value());
    EXPECT_NE(mirror.error().message.find("sensor.dcm_body_sensor is a reflection"),
              std::string::npos)
        << mirror.error().message;
    EXPECT_NE(mirror.error().message.find("t.toml"), std::string::npos) << mirror.error().message;
    const auto swap =
        parseConfig("[sensor]\ndcm_body_sensor = [0, 1, 0, 1, 0, 0, 0, 0, 1]\n", "t.toml");
    EXPECT_FALSE(swap.has_value()) << "an axis swap is a reflection too";
    const auto rotation =
        parseConfig("[sensor]\ndcm_body_sensor = [0, 1, 0, -1, 0, 0, 0, 0, 1]\n", "t.toml");
    EXPECT_TRUE(rotation.has_value()) << rotation.error().message;
    Config cfg = *rotation;
    EXPECT_FALSE(setConfigValue(cfg, "sensor.dcm_body_sensor", "-1,0,0, 0,1,0, 0,0,1").has_value())
        << "the flag path must refuse a reflection too";
}

}  // namespace
}  // namespace magcal::daemon
