// SPDX-License-Identifier: Apache-2.0
// magcald's cold start end to end: `magcald --sim boom-cold --orbits 15` (no persisted and no
// ground set, the factory set is the identity, offsets of 22-35 µT) beside this test process as a
// separate DDS subscriber of magcal/calibrated and magcal/params. Acceptance: the bootstrap's
// first set is active within 2 orbits; the last orbit's learned RMS is within 10 % of the floor;
// no sample before the first activation is published without QUALITY_UNCALIBRATED (and none
// after it with it). Own DDS domain id (pid-derived, 20..119 as the other e2e tests).
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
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
    const fs::path p = fs::path(MAGCAL_BINARY_DIR) / "test-tmp" / "magcald-coldstart" / name;
    fs::remove_all(p);
    fs::create_directories(p);
    return p;
}

std::uint32_t domainFor(int k) {
    return 20U + static_cast<std::uint32_t>((::getpid() * 7 + k + 50) % 100);
}

using magcal::test::rmsOf;
using magcal::test::slurp;

TEST(MagcaldColdStart, BoomColdBootstrapsWithinTwoOrbitsAndNeverPublishesUncalibratedSilently) {
    const auto dir = tempDir("boom-cold");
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

    const fs::path cfg = dir / "magcald.toml";
    std::ofstream(cfg) << "[dds]\ndomain = " << domain << "\n[state]\ncheckpoint_s = 1.0\n";
    // 15 orbits of 2 s samples at 20000x: ~5 s of wall time, so this subscriber sees the run.
    magcal::test::Proc d =
        magcal::test::spawn(MAGCALD_PATH,
                            {"--config", cfg.string(), "--sim", "boom-cold", "--speed", "20000",
                             "--orbits", "15", "--state-dir", (dir / "s").string()},
                            dir, "run");
    const magcal::test::Reaper reaper{d};

    std::uint64_t received = 0, beforeFirst = 0, unflaggedBefore = 0, flaggedAfter = 0;
    std::uint64_t firstLearnedVersion = 0;
    int st = -2;
    const auto end = std::chrono::steady_clock::now() + 90s;
    while (std::chrono::steady_clock::now() < end) {
        (void)params->take(
            [&](const magcal_CalibrationParams& p, const dds_sample_info_t&) {
                if (p.origin == magcal_ORIGIN_LEARNED && firstLearnedVersion == 0) {
                    firstLearnedVersion = p.version;
                }
            },
            16);
        (void)cal->take(
            [&](const magcal_MagCalibrated& m, const dds_sample_info_t&) {
                ++received;
                const bool uncal = (m.quality_flags & magcal_QUALITY_UNCALIBRATED) != 0U;
                if (m.param_version <= 1) {  // the factory set (the identity) in use
                    ++beforeFirst;
                    unflaggedBefore += uncal ? 0U : 1U;
                } else {
                    flaggedAfter += uncal ? 1U : 0U;
                }
            },
            256);
        if (!magcal::test::running(d)) {
            st = d.status;
            break;
        }
        std::this_thread::sleep_for(2ms);
    }
    const std::string out = slurp(d.out);
    const std::string err = slurp(d.err);
    ASSERT_EQ(st, 0) << err;

    // The bootstrap is a policy event and its set is activated before the orbit-2 progress line.
    const auto coldStart = err.find("cold-start: cold start: bootstrap on");
    const auto activated = err.find("activated: cold start: bootstrap on");
    const auto orbit2 = err.find("magcald: orbit 2:");
    ASSERT_NE(coldStart, std::string::npos) << err;
    ASSERT_NE(activated, std::string::npos) << err;
    ASSERT_NE(orbit2, std::string::npos) << err;
    EXPECT_LT(activated, orbit2) << "the first set is active within 2 orbits\n" << err;
    EXPECT_NE(err.find("cold start: the estimators restart from the first set"), std::string::npos)
        << err;

    // Published as a learned set; every received sample in the factory phase says uncalibrated.
    EXPECT_GE(firstLearnedVersion, 2U) << "the first set on magcal/params";
    EXPECT_GT(received, 1000U) << "calibrated samples seen by the separate subscriber";
    EXPECT_GT(beforeFirst, 0U) << "samples of the cold-start window seen";
    EXPECT_EQ(unflaggedBefore, 0U) << "published as calibrated before a set was active";
    EXPECT_EQ(flaggedAfter, 0U) << "flagged uncalibrated after the first activation";

    const double learned = rmsOf(out, "learned set");
    const double floor = rmsOf(out, "floor");
    const double initial = rmsOf(out, "initial");
    ASSERT_TRUE(std::isfinite(learned) && std::isfinite(floor)) << out;
    EXPECT_LE(learned, 1.10 * floor) << out;  // within 10 % of the floor
    EXPECT_GT(initial, 10.0 * floor) << out;  // the identity is far from it
    std::printf("boom-cold magcald: learned %.1f nT, floor %.1f nT (%.3f), initial %.1f nT\n",
                learned, floor, learned / floor, initial);
}

}  // namespace
