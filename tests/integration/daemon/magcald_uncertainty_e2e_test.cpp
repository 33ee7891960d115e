// SPDX-License-Identifier: Apache-2.0
// End-to-end, honest uncertainty on every output: magcald --sim beside this test process as a
// separate DDS subscriber (loopback, a pid-derived domain), with `magcal params --json` and
// `magcal echo magcal/calibrated --json` as separate processes. After the first activation of
// a learned set, magcal/calibrated (seen by this process and by `magcal echo`) carries a
// finite, positive definite covariance; the learned set on magcal/params (seen by this
// process and by `magcal params --json`) has finite σ, condition number, training statistics
// and the estimator that produced it; --summary-json writes a JSON summary that parses and
// holds the scenario, samples, rejects, the last orbit's figures, the parameters and the
// policy events.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Eigenvalues>
#include <nlohmann/json.hpp>

#include "child_process.hpp"
#include "dds/participant.hpp"
#include "dds/reader.hpp"
#include "dds/topics.hpp"

namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

fs::path tempDir(const std::string& name) {
    const fs::path p = fs::path(MAGCAL_BINARY_DIR) / "test-tmp" / "magcald-uncertainty" / name;
    fs::remove_all(p);
    fs::create_directories(p);
    return p;
}

/// In the daemon e2e tests' range (20..119), pid-derived so parallel ctest runs do not meet.
std::uint32_t domainFor(int k) {
    return 20U + static_cast<std::uint32_t>((::getpid() * 7 + k) % 100);
}

using magcal::test::loopbackXml;
using magcal::test::Proc;
using magcal::test::Reaper;
using magcal::test::running;
using magcal::test::slurp;
using magcal::test::spawn;
using magcal::test::waitFor;

/// Positive definite: the symmetric part's smallest eigenvalue > 0 (and finite entries).
bool positiveDefinite(const double (&c)[9]) {
    Eigen::Matrix3d m;
    for (int i = 0; i < 9; ++i) {
        if (!std::isfinite(c[i])) {
            return false;
        }
        m(i / 3, i % 3) = c[i];
    }
    if ((m - m.transpose()).cwiseAbs().maxCoeff() > 1e-9 * m.cwiseAbs().maxCoeff()) {
        return false;
    }
    return Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(m).eigenvalues().minCoeff() > 0.0;
}

TEST(MagcaldUncertaintyE2E, CovarianceSigmaEstimatorAndSummaryJson) {
    const auto dir = tempDir("run");
    const std::uint32_t domain = domainFor(11);
    const fs::path xml = dir / "cyclonedds.xml";
    std::ofstream(xml) << loopbackXml();
    const fs::path cfg = dir / "magcald.toml";
    // rls first: its set is the policy's candidate, so the published estimator must be "rls".
    std::ofstream(cfg) << "[dds]\ndomain = " << domain << "\nconfig_file = \"file://"
                       << xml.string() << "\"\n[state]\ncheckpoint_s = 1.0\n"
                       << "[calibration]\nestimators = [\"rls\", \"sgd-pre\"]\n";
    const fs::path summary = dir / "summary.json";

    magcal::dds::ParticipantOptions po;
    po.domainId = domain;
    po.config = loopbackXml();
    po.shm = magcal::dds::ShmMode::OFF;
    auto participant = magcal::dds::Participant::create(po);
    ASSERT_TRUE(participant) << participant.error().message;
    auto cal = magcal::dds::Reader<magcal_MagCalibrated>::create(*participant);
    ASSERT_TRUE(cal) << cal.error().message;
    auto params = magcal::dds::Reader<magcal_CalibrationParams>::create(*participant);
    ASSERT_TRUE(params) << params.error().message;

    Proc d =
        spawn(MAGCALD_PATH,
              {"--config", cfg.string(), "--sim", "tumbling-leo", "--speed", "4000", "--orbits",
               "8", "--state-dir", (dir / "s").string(), "--summary-json", summary.string()},
              dir, "daemon");
    Reaper reaper{d};
    std::vector<magcal_CalibrationParams> learned;
    std::uint64_t firstLearnedVersion = 0;
    // Per param_version: samples, with a positive definite covariance, with an all-zero one.
    struct Counts {
        std::uint64_t n{0}, pd{0}, zero{0};
    };
    std::map<std::uint64_t, Counts> byVersion;
    double exampleTrace = 0.0;
    const auto takeCalibrated = [&] {
        (void)cal->take(
            [&](const magcal_MagCalibrated& m, const dds_sample_info_t& i) {
                if (!i.valid_data) {
                    return;
                }
                Counts& c = byVersion[m.param_version];
                ++c.n;
                if (positiveDefinite(m.covariance_S_nT2)) {
                    ++c.pd;
                    exampleTrace =
                        m.covariance_S_nT2[0] + m.covariance_S_nT2[4] + m.covariance_S_nT2[8];
                }
                bool zero = true;
                for (double v : m.covariance_S_nT2) {
                    zero = zero && v == 0.0;
                }
                c.zero += zero ? 1 : 0;
            },
            256);
    };
    bool cliRan = false;
    std::string cliOut, cliErr, echoOut, echoErr;
    int cliCode = -2, echoCode = -2;
    const auto end = Clock::now() + 90s;
    while (Clock::now() < end && running(d)) {
        (void)params->take(
            [&](const magcal_CalibrationParams& p, const dds_sample_info_t& i) {
                if (i.valid_data && p.origin == magcal_ORIGIN_LEARNED) {
                    learned.push_back(p);
                    if (firstLearnedVersion == 0) {
                        firstLearnedVersion = p.version;
                    }
                }
            },
            16);
        takeCalibrated();
        if (firstLearnedVersion != 0 && !cliRan) {
            // `magcal params --json` as a separate process while the daemon runs.
            cliRan = true;
            Proc c = spawn(MAGCAL_CLI_PATH,
                           {"params", "--json", "--sensor", "0", "--domain", std::to_string(domain),
                            "--dds-config", "file://" + xml.string(), "--timeout", "20"},
                           dir, "cli-params");
            while (running(c) && Clock::now() < end) {
                takeCalibrated();  // the readers' history is bounded: keep draining
                std::this_thread::sleep_for(5ms);
            }
            cliCode = waitFor(c, 5s);
            cliOut = slurp(c.out);
            cliErr = slurp(c.err);
            // `magcal echo magcal/calibrated --json`, as an operator would look at it.
            Proc e = spawn(MAGCAL_CLI_PATH,
                           {"echo", "magcal/calibrated", "--json", "--count", "20", "--domain",
                            std::to_string(domain), "--dds-config", "file://" + xml.string(),
                            "--timeout", "20"},
                           dir, "cli-echo");
            while (running(e) && Clock::now() < end) {
                takeCalibrated();
                std::this_thread::sleep_for(5ms);
            }
            echoCode = waitFor(e, 5s);
            echoOut = slurp(e.out);
            echoErr = slurp(e.err);
        }
        std::this_thread::sleep_for(2ms);
    }
    ASSERT_EQ(waitFor(d, 30s), 0) << slurp(d.err);
    const std::string out = slurp(d.out);

    // magcal/params: every learned set carries finite σ, condition number, train statistics
    // and the estimator that produced it.
    ASSERT_FALSE(learned.empty()) << "no learned set activated: " << out;
    for (const auto& p : learned) {
        EXPECT_EQ(p.estimator, magcal_ESTIMATOR_RLS) << "v" << p.version;
        EXPECT_TRUE(p.sigma_valid) << "v" << p.version;
        for (int i = 0; i < 3; ++i) {
            EXPECT_TRUE(std::isfinite(p.sigma.offset_S_nT[i]) && p.sigma.offset_S_nT[i] > 0)
                << "v" << p.version << " o " << i;
            EXPECT_TRUE(std::isfinite(p.sigma.matrix[4 * i]) && p.sigma.matrix[4 * i] > 0)
                << "v" << p.version << " M" << i;
        }
        EXPECT_TRUE(std::isfinite(p.condition_number) && p.condition_number >= 1.0);
        EXPECT_GT(p.train.n, 100U);
        EXPECT_TRUE(std::isfinite(p.train.rms_nT) && p.train.rms_nT > 0);
        EXPECT_GT(p.epochs, 0U) << "the RLS's samples";
    }
    // magcal/calibrated: from the first activated learned set on, every sample's covariance is
    // finite and positive definite; before it (the factory set, no σ) it is unknown (all zero).
    std::uint64_t after = 0, pdAfter = 0, before = 0, zeroBefore = 0;
    for (const auto& [version, c] : byVersion) {
        if (version >= firstLearnedVersion) {
            after += c.n;
            pdAfter += c.pd;
        } else {
            before += c.n;
            zeroBefore += c.zero;
        }
    }
    EXPECT_GT(after, 100U);
    EXPECT_EQ(pdAfter, after) << "trace e.g. " << exampleTrace << " nT²";
    EXPECT_GT(exampleTrace, 0.0);
    EXPECT_GT(before, 0U);
    EXPECT_EQ(zeroBefore, before) << "before any learned set: unknown (all zero)";

    // `magcal params --json`, the CLI's view of the same.
    ASSERT_TRUE(cliRan);
    ASSERT_EQ(cliCode, 0) << cliErr;
    const auto j = nlohmann::json::parse(cliOut, nullptr, false);
    ASSERT_FALSE(j.is_discarded()) << cliOut;
    if (j.value("origin", "") == "learned") {
        EXPECT_EQ(j.value("estimator", ""), "rls") << cliOut;
        ASSERT_TRUE(j["sigma"].is_object()) << cliOut;
        for (const auto& s : j["sigma"]["offset_S_nT"]) {
            EXPECT_TRUE(s.is_number() && s.get<double>() > 0) << cliOut;
        }
        EXPECT_TRUE(j["condition_number"].is_number()) << cliOut;
        EXPECT_GT(j["train"]["n"].get<int>(), 100) << cliOut;
    } else {
        ADD_FAILURE() << "magcal params showed no learned set after one was published: " << cliOut;
    }

    // `magcal echo magcal/calibrated --json`, started after the first learned set was
    // published: every sample it prints from a learned set on carries a finite, positive
    // definite covariance_S_nT2 (nine numbers, row-major).
    ASSERT_EQ(echoCode, 0) << echoErr;
    std::istringstream echoLines(echoOut);
    std::string line;
    int echoed = 0, echoedPd = 0;
    while (std::getline(echoLines, line)) {
        const auto m = nlohmann::json::parse(line, nullptr, false);
        ASSERT_FALSE(m.is_discarded()) << line;
        ASSERT_TRUE(m.contains("param_version")) << line;
        if (m["param_version"].get<std::uint64_t>() < firstLearnedVersion) {
            continue;  // a sample already in flight before the activation
        }
        const auto& cov = m["covariance_S_nT2"];
        ASSERT_TRUE(cov.is_array() && cov.size() == 9) << line;
        double c[9];
        for (std::size_t k = 0; k < 9; ++k) {
            ASSERT_TRUE(cov[k].is_number()) << line;
            c[k] = cov[k].get<double>();
        }
        ++echoed;
        echoedPd += positiveDefinite(c) ? 1 : 0;
    }
    EXPECT_GT(echoed, 10) << echoOut;
    EXPECT_EQ(echoedPd, echoed) << echoOut;

    // --summary-json: parses, holds the fields.
    ASSERT_TRUE(fs::exists(summary)) << slurp(d.err);
    EXPECT_FALSE(fs::exists(summary.string() + ".tmp"));
    const auto s = nlohmann::json::parse(slurp(summary), nullptr, false);
    ASSERT_FALSE(s.is_discarded()) << slurp(summary);
    EXPECT_EQ(s["scenario"], "tumbling-leo");
    EXPECT_NEAR(s["orbits"].get<double>(), 8.0, 0.1);
    EXPECT_GT(s["samples"]["total"].get<std::uint64_t>(), 1000U);
    EXPECT_GT(s["samples"]["accepted"].get<std::uint64_t>(), 1000U);
    EXPECT_LE(s["samples"]["accepted"].get<std::uint64_t>(),
              s["samples"]["total"].get<std::uint64_t>());
    EXPECT_TRUE(s["rejects"].is_object());
    EXPECT_TRUE(s["rejects"].contains("REFERENCE_MISMATCH")) << s["rejects"].dump();
    for (const char* row : {"initial", "learned", "rls", "truth", "floor"}) {
        ASSERT_TRUE(s["last_orbit"][row].is_object()) << row;
        for (const char* f : {"mean_abs_nT", "rms_nT", "max_abs_nT"}) {
            EXPECT_TRUE(s["last_orbit"][row][f].is_number()) << row << " " << f;
        }
    }
    // The figures are the run's: the RLS set is as good as the truth set (the reference error,
    // not the calibration, limits both), the initial set far worse.
    const double truthRms = s["last_orbit"]["truth"]["rms_nT"].get<double>();
    EXPECT_LE(s["last_orbit"]["rls"]["rms_nT"].get<double>(), 1.1 * truthRms);
    EXPECT_GT(s["last_orbit"]["initial"]["rms_nT"].get<double>(), 5.0 * truthRms);
    EXPECT_LE(s["last_orbit"]["floor"]["rms_nT"].get<double>(), truthRms);
    for (const char* set : {"learned", "rls", "truth"}) {
        ASSERT_TRUE(s["parameters"][set]["parameters"].is_array()) << set;
        EXPECT_EQ(s["parameters"][set]["parameters"].size(), 9U) << set << " (sym)";
    }
    EXPECT_EQ(s["parameters"]["rls"]["estimator"], "rls");
    EXPECT_EQ(s["parameters"]["learned"]["estimator"], "sgd-pre");
    for (const auto& p : s["parameters"]["rls"]["parameters"]) {
        EXPECT_TRUE(p["sigma"].is_number() && p["sigma"].get<double>() > 0) << p.dump();
    }
    bool activation = false;
    for (const auto& e : s["events"]) {
        EXPECT_TRUE(e["t_unix_s"].is_number() && e["orbit"].is_number()) << e.dump();
        if (e["kind"] == "activated") {
            activation = true;
            EXPECT_GE(e["orbit"].get<double>(), 0.0);
            EXPECT_LE(e["orbit"].get<double>(), 8.1);
            EXPECT_GE(e["version"].get<std::uint64_t>(), firstLearnedVersion);
        }
    }
    EXPECT_TRUE(activation) << s["events"].dump();
    // The text summary: a parameter table with 1σ.
    EXPECT_NE(out.find("| parameter | learned (sgd-pre) | 1σ | rls | 1σ | active (v"),
              std::string::npos)
        << out;
    EXPECT_NE(out.find(") | 1σ | truth |"), std::string::npos) << out;
    EXPECT_NE(out.find("| o_x [nT] |"), std::string::npos) << out;

    // A restart on the same state directory: the restored active set is published with the
    // σ, condition number, statistics and estimator it had (params.bin keeps each set's
    // quality), bit for bit, and magcal/calibrated carries its covariance from the first sample.
    Proc d2 = spawn(MAGCALD_PATH,
                    {"--config", cfg.string(), "--sim", "tumbling-leo", "--speed", "4000",
                     "--orbits", "0.3", "--state-dir", (dir / "s").string()},
                    dir, "daemon2");
    Reaper reaper2{d2};
    std::optional<magcal_CalibrationParams> restored;
    std::uint64_t restoredN = 0, restoredPd = 0;
    const auto end2 = Clock::now() + 60s;
    while (Clock::now() < end2 && running(d2)) {
        (void)params->take(
            [&](const magcal_CalibrationParams& p, const dds_sample_info_t& i) {
                if (i.valid_data && p.origin == magcal_ORIGIN_RESTORED && !restored) {
                    restored = p;
                }
            },
            16);
        (void)cal->take(
            [&](const magcal_MagCalibrated& m, const dds_sample_info_t& i) {
                if (i.valid_data && restored && m.param_version == restored->version) {
                    ++restoredN;
                    restoredPd += positiveDefinite(m.covariance_S_nT2) ? 1 : 0;
                }
            },
            256);
        std::this_thread::sleep_for(2ms);
    }
    ASSERT_EQ(waitFor(d2, 30s), 0) << slurp(d2.err);
    ASSERT_TRUE(restored) << "no restored set on magcal/params: " << slurp(d2.err);
    const magcal_CalibrationParams* was = nullptr;
    for (const auto& p : learned) {
        if (p.version == restored->version) {
            was = &p;
        }
    }
    ASSERT_NE(was, nullptr) << "restored v" << restored->version << " was never published";
    EXPECT_EQ(restored->estimator, was->estimator);
    EXPECT_TRUE(restored->sigma_valid);
    EXPECT_EQ(std::memcmp(&restored->sigma, &was->sigma, sizeof was->sigma), 0)
        << "σ changed across the restart";
    EXPECT_EQ(std::memcmp(&restored->condition_number, &was->condition_number,
                          sizeof was->condition_number),
              0);
    EXPECT_EQ(std::memcmp(&restored->weakest_direction, &was->weakest_direction,
                          sizeof was->weakest_direction),
              0);
    EXPECT_EQ(std::memcmp(&restored->train, &was->train, sizeof was->train), 0);
    EXPECT_EQ(restored->epochs, was->epochs);
    EXPECT_GT(restoredN, 0U) << "no sample calibrated with the restored set";
    EXPECT_EQ(restoredPd, restoredN) << "the restored set's covariance is unknown on some samples";
}

TEST(MagcaldUncertaintyE2E, SummaryJsonToAnUnwritablePathFailsNamingIt) {
    const auto dir = tempDir("nosim");
    const fs::path cfg = dir / "magcald.toml";
    std::ofstream(cfg) << "[dds]\ndomain = " << domainFor(12) << "\n";
    // An unwritable summary path in a simulation run: the run ends with the error named.
    Proc d = spawn(MAGCALD_PATH,
                   {"--config", cfg.string(), "--sim", "tumbling-leo", "--speed", "100000",
                    "--orbits", "0.2", "--state-dir", (dir / "s").string(), "--summary-json",
                    (dir / "missing-dir" / "summary.json").string()},
                   dir, "daemon");
    Reaper reaper{d};
    EXPECT_EQ(waitFor(d, 60s), 1) << slurp(d.err);
    const std::string err = slurp(d.err);
    EXPECT_NE(err.find("--summary-json " + (dir / "missing-dir" / "summary.json").string()),
              std::string::npos)
        << err;
    EXPECT_FALSE(fs::exists(dir / "missing-dir"));
}

}  // namespace
