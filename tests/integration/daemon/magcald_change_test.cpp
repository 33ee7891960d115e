// SPDX-License-Identifier: Apache-2.0
// Change detection in magcald, as a process on the simulator at its fastest speed
// (`--speed 100000`), reading the end-of-run summary:
//  - step-change (+1500 nT on x at orbit 8): detected within 0.25 orbit of the step, a
//    re-learned set active within 1.5 orbits, the last orbit's RMS of the EKF's set within
//    10 % of the floor, its parameters within 4σ of the post-step truth; the summary reports
//    the detection delay and the re-convergence time;
//  - the same with the default estimators, and a gain step (+0.03 on x at orbit 8);
//  - drift: the EKF follows it, the RLS (no process noise) does not;
//  - tumbling-leo for 100 orbits, unchanged, with the EKF and with the default estimators: no
//    more detections than the configured rate (one per 100 orbits) allows (≤ 2).
#include <unistd.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "calib/params.hpp"
#include "calib/types.hpp"

namespace {

namespace fs = std::filesystem;

/// This test's DDS domain: 200..229, pid-derived so parallel runs do not meet, clear of the
/// process test's 120..149, the e2e test's 20..119 and the DDS tests' 150.. .
std::string domain() {
    return std::to_string(200 + ::getpid() % 30);
}

fs::path tempDir(const std::string& name) {
    const fs::path p = fs::path(MAGCAL_BINARY_DIR) / "test-tmp" / "magcald-change" / name;
    fs::remove_all(p);
    fs::create_directories(p);
    return p;
}

struct ProcessRun {
    int status{-1};
    std::string out;
};

/// magcald with `args` (stdout captured, stderr into DIR/stderr.log).
ProcessRun magcald(const fs::path& dir, const std::string& args) {
    const std::string cmd = std::string(MAGCALD_PATH) + " --domain " + domain() + " --state-dir " +
                            (dir / "state").string() + " " + args + " 2>" +
                            (dir / "stderr.log").string();
    ProcessRun r;
    std::FILE* p = ::popen(cmd.c_str(), "r");
    if (p == nullptr) {
        ADD_FAILURE() << "cannot run " << cmd;
        return r;
    }
    std::array<char, 4096> buf{};
    std::size_t n = 0;
    while ((n = std::fread(buf.data(), 1, buf.size(), p)) > 0) {
        r.out.append(buf.data(), n);
    }
    const int st = ::pclose(p);
    r.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
    return r;
}

std::string stderrOf(const fs::path& dir) {
    std::ifstream in(dir / "stderr.log");
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

/// The rms [nT] column of the summary table's row whose name starts with `row`, or -1.
double rms_nT(const std::string& out, const std::string& row) {
    const auto at = out.find("| " + row);
    if (at == std::string::npos) {
        return -1.0;
    }
    std::size_t p = at + 2 + row.size();
    for (int bar = 0; bar < 2; ++bar) {
        p = out.find('|', p + 1);
        if (p == std::string::npos) {
            return -1.0;
        }
    }
    return std::stod(out.substr(p + 1));
}

/// The number after `key` on the summary's change-detection line, or NaN.
double after(const std::string& out, const std::string& key) {
    const auto line = out.find("change detection:");
    if (line == std::string::npos) {
        return std::nan("");
    }
    const auto at = out.find(key, line);
    if (at == std::string::npos || at > out.find('\n', line)) {
        return std::nan("");
    }
    return std::stod(out.substr(at + key.size()));
}

/// The text after `prefix` up to the end of its line.
std::string lineAfter(const std::string& out, const std::string& prefix) {
    const auto at = out.find(prefix);
    if (at == std::string::npos) {
        return {};
    }
    const auto b = at + prefix.size();
    return out.substr(b, out.find('\n', b) - b);
}

/// "M11=0.1,M22=..." → name → value.
std::map<std::string, double> namedValues(const std::string& text) {
    std::map<std::string, double> m;
    std::stringstream ss(text.substr(0, text.find(' ')));
    std::string item;
    while (std::getline(ss, item, ',')) {
        const auto eq = item.find('=');
        if (eq != std::string::npos) {
            m[item.substr(0, eq)] = std::stod(item.substr(eq + 1));
        }
    }
    return m;
}

/// The summary's change-detection figures after a step at orbit 8: detected within 0.25 orbit
/// of the step, none before it, a re-learned set active within 1.5 orbits, and the last orbit
/// of the learned set (row `learnedRow`) within 10 % of the floor.
void expectStepDetectedAndReLearned(const ProcessRun& r, const fs::path& dir,
                                    const std::string& learnedRow) {
    // Detection delay and re-convergence time, in orbits, from the summary's line
    // "...; detection delay 34 s (0.0060 orbit); re-convergence time 4100 s (0.722 orbit, ...".
    const std::string line = lineAfter(r.out, "change detection: ");
    const auto orbitsOf = [&](const std::string& key) {
        const auto at = line.find(key);
        return at == std::string::npos ? std::nan("")
                                       : std::stod(line.substr(line.find('(', at) + 1));
    };
    const double delay = orbitsOf("detection delay ");
    const double relearn = orbitsOf("re-convergence time ");
    ASSERT_TRUE(std::isfinite(delay)) << r.out;
    EXPECT_GE(delay, 0.0);
    EXPECT_LE(delay, 0.25) << line;
    ASSERT_TRUE(std::isfinite(relearn)) << r.out;
    EXPECT_LE(relearn, 1.5) << line;
    EXPECT_EQ(after(r.out, "orbits, "), 0.0) << "a detection before the step: " << line;
    EXPECT_NE(stderrOf(dir).find("change-detected"), std::string::npos);
    const double floor = rms_nT(r.out, "floor (|B_true| - |B_ref|)");
    const double learned = rms_nT(r.out, learnedRow);
    ASSERT_GT(floor, 0.0) << r.out;
    EXPECT_GT(learned, 0.0) << r.out;
    EXPECT_LE(learned, 1.10 * floor) << r.out;
}

/// The EKF's parameters (the summary's `ekf:` line) within 4σ (its own P) of the truth at the
/// end of the run.
void expectEkfWithinFourSigmaOfTheTruthAtTheEnd(const ProcessRun& r) {
    auto ekfSet = magcal::calib::parseSet(lineAfter(r.out, "ekf:     "));
    auto truthEnd = magcal::calib::parseSet(lineAfter(r.out, "truth at the end: "));
    ASSERT_TRUE(ekfSet) << ekfSet.error().message;
    ASSERT_TRUE(truthEnd) << truthEnd.error().message;
    const auto sigma = namedValues(lineAfter(r.out, "ekf 1-sigma: "));
    const magcal::calib::ModelSpec spec{magcal::calib::ModelKind::SYM, 0};
    const auto names = magcal::calib::paramNames(spec);
    const auto est = magcal::calib::pack(*ekfSet, spec);
    const auto tru = magcal::calib::pack(*truthEnd, spec);
    ASSERT_EQ(sigma.size(), names.size()) << lineAfter(r.out, "ekf 1-sigma: ");
    for (std::size_t i = 0; i < names.size(); ++i) {
        const auto k = static_cast<Eigen::Index>(i);
        EXPECT_LE(std::abs(est(k) - tru(k)), 4.0 * sigma.at(names[i]))
            << names[i] << " = " << est(k) << " ± " << sigma.at(names[i]) << ", truth " << tru(k);
    }
}

TEST(MagcaldChange, StepChangeIsDetectedAndReLearned) {
    const fs::path dir = tempDir("step");
    std::ofstream(dir / "c.toml") << "[calibration]\nestimators = [\"ekf\", \"rls\"]\n";
    const ProcessRun r =
        magcald(dir, "--config " + (dir / "c.toml").string() + " --sim step-change --speed 100000");
    ASSERT_EQ(r.status, 0) << r.out << stderrOf(dir);
    std::printf("%s", r.out.c_str());
    // The learned (EKF) set at the floor (within 10 %, measured 1.05).
    expectStepDetectedAndReLearned(r, dir, "shadow ekf set");
    // The active set is the EKF's set of the last winning window (measured 1.25 × the floor;
    // the truth set itself is 1.09 × with this reference error).
    const double floor = rms_nT(r.out, "floor (|B_true| - |B_ref|)");
    EXPECT_LE(rms_nT(r.out, "active set at the end"), 1.35 * floor) << r.out;
    expectEkfWithinFourSigmaOfTheTruthAtTheEnd(r);
}

// The default estimators (sgd-pre challenging, the RLS beside it): their learned sets are
// activated as they improve, so the detector must stay armed across those refinements to see
// the step.
TEST(MagcaldChange, StepChangeIsDetectedWithTheDefaultEstimators) {
    const fs::path dir = tempDir("step-default");
    const ProcessRun r = magcald(dir, "--sim step-change --speed 100000");
    ASSERT_EQ(r.status, 0) << r.out << stderrOf(dir);
    std::printf("%s\n", lineAfter(r.out, "change detection: ").c_str());
    expectStepDetectedAndReLearned(r, dir, "learned set (online sgd)");
}

// A gain step (+0.03 on x at orbit 8): its residual grows with the field strength along the
// orbit instead of being a fixed offset. Detected and re-learned like the offset step; the EKF
// ends within 4σ of the post-step gain.
TEST(MagcaldChange, GainStepIsDetectedAndReLearned) {
    const fs::path dir = tempDir("gain-step");
    std::ofstream(dir / "c.toml") << "[calibration]\nestimators = [\"ekf\", \"rls\"]\n";
    const ProcessRun r =
        magcald(dir, "--config " + (dir / "c.toml").string() + " --sim gain-step --speed 100000");
    ASSERT_EQ(r.status, 0) << r.out << stderrOf(dir);
    std::printf("%s\n", lineAfter(r.out, "change detection: ").c_str());
    expectStepDetectedAndReLearned(r, dir, "shadow ekf set");
    const auto truthEnd = magcal::calib::parseSet(lineAfter(r.out, "truth at the end: "));
    ASSERT_TRUE(truthEnd) << truthEnd.error().message;
    EXPECT_NEAR(truthEnd->matrix(0, 0), 1.021 + 0.03, 1e-12) << "the scenario's gain step";
    expectEkfWithinFourSigmaOfTheTruthAtTheEnd(r);
}

// The EKF's state (θ and its covariance P) is persisted with the other estimators: a restart
// continues the filter with every sample it had learned, not from the active set's prior.
TEST(MagcaldChange, TheEkfIsRestoredAfterARestart) {
    const fs::path dir = tempDir("ekf-restart");
    std::ofstream(dir / "c.toml") << "[calibration]\nestimators = [\"ekf\", \"rls\"]\n";
    const std::string args = "--config " + (dir / "c.toml").string() +
                             " --sim tumbling-leo --speed 100000 --no-summary --orbits ";
    ProcessRun r = magcald(dir, args + "2");
    ASSERT_EQ(r.status, 0) << stderrOf(dir);
    r = magcald(dir, args + "1");
    ASSERT_EQ(r.status, 0) << stderrOf(dir);
    const std::string log = stderrOf(dir);
    const std::string key = "estimator state 'ekf' restored (";
    const auto at = log.find(key);
    ASSERT_NE(at, std::string::npos) << log;
    // Two orbits of 2 s samples, nearly all accepted and learned (about 5700).
    EXPECT_GT(std::stod(log.substr(at + key.size())), 4000.0) << log;
}

// Drift (50, −30, 20) nT per orbit for 15 orbits: the EKF with its default Q keeps the last
// orbit's RMS within 20 % of the floor (measured 1.08), the RLS without process noise does not
// (measured 7.2: its estimate is the drift's average).
TEST(MagcaldChange, DriftIsFollowedByTheEkfAndNotByAnEstimatorWithoutProcessNoise) {
    const fs::path dir = tempDir("drift");
    std::ofstream(dir / "c.toml") << "[calibration]\nestimators = [\"ekf\", \"rls\"]\n";
    const ProcessRun r =
        magcald(dir, "--config " + (dir / "c.toml").string() + " --sim drift --speed 100000");
    ASSERT_EQ(r.status, 0) << r.out << stderrOf(dir);
    const double floor = rms_nT(r.out, "floor (|B_true| - |B_ref|)");
    const double ekf = rms_nT(r.out, "shadow ekf set");
    const double rls = rms_nT(r.out, "shadow rls set");
    std::printf("drift, last orbit: ekf %.1f nT, rls %.1f nT, floor %.1f nT\n", ekf, rls, floor);
    ASSERT_GT(floor, 0.0) << r.out;
    EXPECT_GT(ekf, 0.0) << r.out;
    EXPECT_LE(ekf, 1.2 * floor) << r.out;
    EXPECT_GT(rls, 1.2 * floor) << r.out;
}

/// tumbling-leo for 100 orbits, unchanged, with `config` (empty: the defaults): no more
/// detections than the configured rate (one per 100 orbits) allows.
void expectNoFalseAlarmsOnAHundredUnchangedOrbits(const std::string& name,
                                                  const std::string& config) {
    const fs::path dir = tempDir(name);
    std::ofstream(dir / "c.toml") << config;
    const ProcessRun r = magcald(dir, "--config " + (dir / "c.toml").string() +
                                          " --sim tumbling-leo --orbits 100 --speed 100000");
    ASSERT_EQ(r.status, 0) << r.out << stderrOf(dir);
    const std::string line = lineAfter(r.out, "change detection: ");
    std::printf("%s: change detection: %s\n", name.c_str(), line.c_str());
    ASSERT_FALSE(line.empty()) << r.out;
    const double detections = std::stod(line);
    const double orbits = after(r.out, "detection(s) in ");
    EXPECT_GE(orbits, 99.0) << line;
    // Designed for one false alarm per 100 orbits: ≤ 2 (P(≥ 3) = 8 % for a Poisson mean of 1).
    EXPECT_LE(detections, 2.0) << line;
}

TEST(MagcaldChange, NoFalseAlarmsOnAHundredUnchangedOrbits) {
    expectNoFalseAlarmsOnAHundredUnchangedOrbits(
        "quiet-ekf", "[calibration]\nestimators = [\"ekf\", \"rls\"]\n");
}

// The defaults: sgd-pre's sets, activated while still being learned, are where an arm window
// shorter than an orbit raised false alarms.
TEST(MagcaldChange, NoFalseAlarmsOnAHundredUnchangedOrbitsWithTheDefaultEstimators) {
    expectNoFalseAlarmsOnAHundredUnchangedOrbits("quiet-default", "");
}

// The first 15 orbits, where the default estimators' sets are still being learned and
// activated one after another: none is reported as a change (the design rate expects 0.15
// here; an arm window of 300 samples alone, `change_arm_orbits = 0`, raised 2 with this seed,
// both on partly learned sets).
TEST(MagcaldChange, SetsStillBeingLearnedAreNotReportedAsChanges) {
    const fs::path dir = tempDir("learning");
    const ProcessRun r = magcald(dir, "--sim tumbling-leo --orbits 15 --speed 100000");
    ASSERT_EQ(r.status, 0) << r.out << stderrOf(dir);
    const std::string line = lineAfter(r.out, "change detection: ");
    ASSERT_FALSE(line.empty()) << r.out;
    EXPECT_EQ(std::stod(line), 0.0) << line;
    EXPECT_EQ(stderrOf(dir).find("change-detected"), std::string::npos) << stderrOf(dir);
    // More than one set was activated while learning (the refinements the detector must
    // not take for changes).
    const std::string log = stderrOf(dir);
    std::size_t activations = 0;
    for (auto at = log.find("activated: "); at != std::string::npos;
         at = log.find("activated: ", at + 1)) {
        ++activations;
    }
    EXPECT_GE(activations, 3U) << log;
}

}  // namespace
