// SPDX-License-Identifier: Apache-2.0
// End-to-end: magcald (emulator + simulator, simulated adcs/orbit and adcs/housekeeping consumed
// over DDS) beside this test process as a separate DDS subscriber. Convergence to the floor on
// tumbling-leo, parameters published and persisted, kill -9 then resume; fault runs (orbit
// input stops, unusable state directory). Each run has its own DDS domain id.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "child_process.hpp"
#include "dds/participant.hpp"
#include "dds/reader.hpp"
#include "dds/topics.hpp"

namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

fs::path tempDir(const std::string& name) {
    const fs::path p = fs::path(MAGCAL_BINARY_DIR) / "test-tmp" / "magcald-e2e" / name;
    fs::remove_all(p);
    fs::create_directories(p);
    return p;
}

/// Domain ids of this test: 20..119, pid-derived so parallel ctest runs do not meet, and below
/// the DDS integration tests' 150.. range (tests/integration/dds/dds_test_util.hpp).
std::uint32_t domainFor(int k) {
    return 20U + static_cast<std::uint32_t>((::getpid() * 7 + k) % 100);
}

using Daemon = magcal::test::Proc;
using magcal::test::rmsOf;
using magcal::test::slurp;

Daemon start(const fs::path& dir, const std::string& tag, const std::vector<std::string>& args) {
    return magcal::test::spawn(MAGCALD_PATH, args, dir, tag);
}

/// Wait (bounded) for the daemon to exit; kills it when the bound passes. Returns the status.
int wait(Daemon& d, std::chrono::seconds bound) {
    return magcal::test::waitFor(d, bound);
}

fs::path writeConfig(const fs::path& dir, std::uint32_t domain, const std::string& extra = "") {
    const fs::path p = dir / "magcald.toml";
    std::ofstream(p) << "[dds]\ndomain = " << domain << "\n[state]\ncheckpoint_s = 1.0\n" << extra;
    return p;
}

TEST(MagcaldE2E, ConvergesToTheFloorPublishesAndPersists) {
    const auto dir = tempDir("converge");
    const std::uint32_t domain = domainFor(1);
    magcal::dds::ParticipantOptions po;
    po.domainId = domain;
    po.shm = magcal::dds::ShmMode::OFF;
    auto participant = magcal::dds::Participant::create(po);
    ASSERT_TRUE(participant) << participant.error().message;
    auto cal = magcal::dds::Reader<magcal_MagCalibrated>::create(*participant);
    ASSERT_TRUE(cal) << cal.error().message;
    auto params = magcal::dds::Reader<magcal_CalibrationParams>::create(*participant);
    ASSERT_TRUE(params) << params.error().message;

    // 15 orbits at 20000x: ~4 s of wall time, so this subscriber sees the run.
    Daemon d = start(dir, "run",
                     {"--config", writeConfig(dir, domain).string(), "--sim", "tumbling-leo",
                      "--speed", "20000", "--orbits", "15", "--state-dir", (dir / "s").string()});
    std::uint64_t received = 0;
    std::uint64_t accepted = 0;
    std::uint64_t learnedParams = 0;
    double lastResidualAbs = 0;
    int st = -2;
    const auto end = std::chrono::steady_clock::now() + 60s;
    while (std::chrono::steady_clock::now() < end) {
        (void)cal->take(
            [&](const magcal_MagCalibrated& m, const dds_sample_info_t&) {
                ++received;
                if (m.reject_reason == magcal_REJECT_NONE) {
                    ++accepted;
                    lastResidualAbs = std::abs(m.residual_nT);
                }
            },
            64);
        (void)params->take(
            [&](const magcal_CalibrationParams& p, const dds_sample_info_t&) {
                if (p.origin == magcal_ORIGIN_LEARNED) {
                    ++learnedParams;
                }
            },
            16);
        int s = 0;
        if (::waitpid(d.pid, &s, WNOHANG) == d.pid) {
            st = WIFEXITED(s) ? WEXITSTATUS(s) : 128 + WTERMSIG(s);
            break;
        }
        std::this_thread::sleep_for(2ms);
    }
    if (st == -2) {
        ::kill(d.pid, SIGKILL);
        ::waitpid(d.pid, nullptr, 0);
    }
    const std::string out = slurp(d.out);
    const std::string err = slurp(d.err);
    ASSERT_EQ(st, 0) << err;
    EXPECT_GT(received, 1000U) << "calibrated samples seen by the separate subscriber";
    EXPECT_GT(accepted, 1000U);
    EXPECT_GE(learnedParams, 1U) << "learned sets on magcal/params";
    const double learned = rmsOf(out, "learned set");
    const double floor = rmsOf(out, "floor");
    const double initial = rmsOf(out, "initial");
    ASSERT_TRUE(std::isfinite(learned) && std::isfinite(floor)) << out;
    EXPECT_LE(learned, 1.10 * floor) << out;  // within 10 % of the floor
    EXPECT_GT(initial, 10.0 * floor) << out;  // the test would fail without learning
    EXPECT_TRUE(fs::exists(dir / "s" / "params.bin")) << "parameters persisted";
    EXPECT_TRUE(fs::exists(dir / "s" / "estimators.bin")) << "estimator state persisted";
}

TEST(MagcaldE2E, ResumesFromTheLastPersistedSetAfterKill9) {
    const auto dir = tempDir("kill9");
    const auto cfg = writeConfig(dir, domainFor(2));
    const std::string state = (dir / "s").string();
    // Slow enough to be killed mid-run (15 orbits at 2000x would take ~40 s).
    Daemon d = start(dir, "first",
                     {"--config", cfg.string(), "--sim", "tumbling-leo", "--speed", "2000",
                      "--state-dir", state});
    const auto end = std::chrono::steady_clock::now() + 30s;
    while (std::chrono::steady_clock::now() < end && !fs::exists(dir / "s" / "params.bin")) {
        std::this_thread::sleep_for(50ms);
    }
    std::this_thread::sleep_for(1500ms);  // at least one more checkpoint
    ASSERT_EQ(::kill(d.pid, SIGKILL), 0);
    ::waitpid(d.pid, nullptr, 0);
    ASSERT_TRUE(fs::exists(dir / "s" / "params.bin")) << slurp(d.err);

    Daemon r = start(dir, "second",
                     {"--config", cfg.string(), "--sim", "tumbling-leo", "--speed", "100000",
                      "--orbits", "1", "--state-dir", state});
    ASSERT_EQ(wait(r, 60s), 0) << slurp(r.err);
    const std::string err = slurp(r.err);
    const std::string out = slurp(r.out);
    const std::regex resumed("resuming learning from persisted set v([0-9]+)");
    std::smatch m;
    ASSERT_TRUE(std::regex_search(err, m, resumed)) << err;
    EXPECT_GE(std::stoi(m[1]), 2);
    // The resumed set is far better than the factory set from the first sample of orbit 1.
    EXPECT_LT(rmsOf(out, "learned set"), 0.2 * rmsOf(out, "initial")) << out;
}

TEST(MagcaldE2E, OrbitInputStopsRejectsPositionStaleAndOutputContinues) {
    const auto dir = tempDir("stale");
    const std::uint32_t domain = domainFor(3);
    magcal::dds::ParticipantOptions po;
    po.domainId = domain;
    po.shm = magcal::dds::ShmMode::OFF;
    auto participant = magcal::dds::Participant::create(po);
    ASSERT_TRUE(participant) << participant.error().message;
    auto cal = magcal::dds::Reader<magcal_MagCalibrated>::create(*participant);
    ASSERT_TRUE(cal);
    Daemon d = start(
        dir, "run",
        {"--config", writeConfig(dir, domain, "[sim]\norbit_dropout_after_s = 3000.0\n").string(),
         "--sim", "tumbling-leo", "--speed", "5000", "--orbits", "1", "--state-dir",
         (dir / "s").string()});
    std::uint64_t stale = 0;
    std::uint64_t staleFlagged = 0;
    std::uint64_t received = 0;
    std::uint64_t flaggedSimulated = 0;
    int st = -2;
    const auto end = std::chrono::steady_clock::now() + 60s;
    while (std::chrono::steady_clock::now() < end) {
        (void)cal->take(
            [&](const magcal_MagCalibrated& m, const dds_sample_info_t&) {
                ++received;
                if ((m.quality_flags & magcal_QUALITY_SIMULATED) != 0U) {
                    ++flaggedSimulated;  // the source is the simulator: never passed off as real
                }
                if (m.reject_reason == magcal_REJECT_POSITION_STALE) {
                    ++stale;
                    const double b = std::hypot(m.field_S_nT[0], m.field_S_nT[1], m.field_S_nT[2]);
                    if ((m.quality_flags & magcal_QUALITY_REJECTED) && b > 10000.0) {
                        ++staleFlagged;  // calibrated output continues, flagged
                    }
                }
            },
            64);
        int s = 0;
        if (::waitpid(d.pid, &s, WNOHANG) == d.pid) {
            st = WIFEXITED(s) ? WEXITSTATUS(s) : 128 + WTERMSIG(s);
            break;
        }
        std::this_thread::sleep_for(2ms);
    }
    if (st == -2) {
        ::kill(d.pid, SIGKILL);
        ::waitpid(d.pid, nullptr, 0);
    }
    ASSERT_EQ(st, 0) << slurp(d.err);
    EXPECT_GT(stale, 100U);
    EXPECT_EQ(staleFlagged, stale);
    EXPECT_GT(received, 0U);
    EXPECT_EQ(flaggedSimulated, received) << "every simulated sample carries QUALITY_SIMULATED";
    EXPECT_NE(slurp(d.out).find("POSITION_STALE="), std::string::npos) << slurp(d.out);
}

TEST(MagcaldE2E, UnusableStateDirKeepsRunningAndReports) {
    const auto dir = tempDir("nostore");
    std::ofstream(dir / "blocker") << "x";
    Daemon d = start(
        dir, "run",
        {"--config", writeConfig(dir, domainFor(4)).string(), "--sim", "tumbling-leo", "--speed",
         "100000", "--orbits", "2", "--state-dir", (dir / "blocker" / "state").string()});
    ASSERT_EQ(wait(d, 60s), 0) << slurp(d.err);
    const std::string err = slurp(d.err);
    const std::string out = slurp(d.out);
    EXPECT_NE(err.find("<4>state dir"), std::string::npos) << err;
    EXPECT_NE(err.find("not persisted yet"), std::string::npos) << err;  // retried, reported
    EXPECT_NE(out.find("magcald summary"), std::string::npos) << "ran to the end: " << out;
}

}  // namespace
