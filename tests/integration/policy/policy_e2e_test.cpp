// SPDX-License-Identifier: Apache-2.0
// Acceptance of the online calibration operations, end to end: magcald in simulation as
// a child process (emulator + simulator, its own DDS domain and state directory), operated by
// `magcal command` as separate processes, observed by this process over DDS.
//   - manual mode: a candidate waits, activate applies it, revert previous restores; versions
//     increase; the state survives a restart;
//   - bounds: out-of-bounds uploads are rejected with a reason, the active set is unchanged;
//   - rollback: a bad upload within the bounds is activated, then rolled back automatically
//     within a bounded number of samples;
//   - auto on brmm-like from the existing analytical set: a learned set is activated within a
//     few orbits and the mean |error| falls >= 50 %; then compare existing vs learned for 3
//     orbits each: learned better, and the figures match an offline `magcal replay` of the
//     same (captured) samples within 5 %;
//   - DDS Security: commands of a participant without the operator identity are not obeyed.
#include <nlohmann/json.hpp>

#include "policy_e2e_util.hpp"

namespace magcal::policy_e2e {
namespace {

using nlohmann::json;

/// Paper Table 3 "existing" analytical set of BRMM (data/scenarios/brmm-like.toml).
constexpr const char* BRMM_EXISTING = "g=0.84,0.79,0.81;b=35766.7,-5601.3,1037.5";

/// Short held-out windows so a test sees several in a few orbits: every 5th accepted sample is
/// held out and a window is 40 of them (200 accepted samples).
constexpr const char* FAST_WINDOWS =
    "[calibration]\nholdout_every = 5\n[policy]\nmin_validation_samples = 40\n";

std::vector<std::string> daemonArgs(const fs::path& cfg, const fs::path& state,
                                    const std::string& scenario, const std::string& speed,
                                    const std::string& duration_s) {
    return {"--config", cfg.string(),  "--sim",        scenario,     "--speed",
            speed,      "--state-dir", state.string(), "--duration", duration_s};
}

std::vector<std::string> with(std::vector<std::string> args, std::uint32_t domain,
                              const std::string& ddsConfig = "") {
    args.push_back("--domain");
    args.push_back(std::to_string(domain));
    args.push_back("--timeout");
    args.push_back("15");
    args.push_back("--dds-config");
    args.push_back(ddsConfig.empty() ? loopbackUri() : ddsConfig);
    return args;
}

json ackOf(const CliResult& r) {
    const auto first = r.out.find('{');
    if (first == std::string::npos) {
        return json();
    }
    return json::parse(r.out.substr(first), nullptr, false);
}

/// The daemon is up: status and params seen.
void waitUp(Observer& obs, Proc& d) {
    ASSERT_TRUE(obs.waitUntil([&] { return obs.status && obs.params; }, 20s, &d))
        << "no magcal/status + magcal/params from magcald:\n"
        << slurp(d.err);
}

double orbitsBetween(std::int64_t t0_ns, std::int64_t t1_ns, double period_s) {
    return static_cast<double>(t1_ns - t0_ns) * 1e-9 / period_s;
}

/// brmm-like: 500 km, period ~5677 s; tumbling-leo: 520 km, ~5700 s.
constexpr double LEO_PERIOD_S = 5677.0;

// ------------------------------------------------------------------------------------------

TEST(PolicyE2E, ManualCandidateWaitsActivateThenRevertSurvivesRestart) {
    const auto dir = tempDir("manual");
    const auto domain = domainFor(1);
    const auto cfg = writeConfig(dir, domain, std::string(FAST_WINDOWS) + "mode = \"manual\"\n");
    Proc d = spawn(MAGCALD_PATH, daemonArgs(cfg, dir / "state", "tumbling-leo", "1000", "60"), dir,
                   "magcald-1");
    Reaper reaper{d};
    Observer obs(domain, true);
    ASSERT_TRUE(obs.ok());
    waitUp(obs, d);
    const auto v0 = obs.status->active_param_version;
    const magcal_ParamSet set0 = obs.params->param_set;

    // A learned set becomes a candidate and waits: the active version does not move.
    ASSERT_TRUE(obs.waitUntil([&] { return obs.status->candidate_param_version != 0; }, 20s, &d))
        << "no candidate in manual mode:\n"
        << slurp(d.err);
    EXPECT_TRUE(obs.status->flags & magcal_STATUS_CANDIDATE_PENDING);
    EXPECT_EQ(obs.status->mode, magcal_MODE_MANUAL);
    std::this_thread::sleep_for(500ms);
    obs.poll();
    EXPECT_EQ(obs.status->active_param_version, v0) << "manual mode activated by itself";
    EXPECT_GT(obs.status->candidate_param_version, v0);

    // activate: the newest candidate becomes active, as a new, larger version.
    auto r = runCli(dir, with({"command", "activate", "--json"}, domain));
    ASSERT_EQ(r.code, 0) << r.out << r.err;
    const auto ack = ackOf(r);
    ASSERT_TRUE(ack.is_object()) << r.out;
    EXPECT_EQ(ack.value("reason", ""), "ok");
    const auto v1 = ack.value("param_version", 0ULL);
    EXPECT_GT(v1, v0);
    ASSERT_TRUE(obs.waitUntil(
        [&] { return obs.params->version == v1 && obs.status->active_param_version == v1; }, 10s,
        &d))
        << "active v" << obs.status->active_param_version << ", params v" << obs.params->version;
    const magcal_ParamSet set1 = obs.params->param_set;
    EXPECT_GT(maxDiff(set1, set0), 1e-4) << "the activated set equals the old one";
    // The calibrated output uses it.
    ASSERT_TRUE(
        obs.waitUntil([&] { return !obs.cal.empty() && obs.cal.back().version == v1; }, 10s, &d));

    // revert previous: the old set is active again, as a newer version.
    r = runCli(dir, with({"command", "revert", "previous", "--json"}, domain));
    ASSERT_EQ(r.code, 0) << r.out << r.err;
    const auto v2 = ackOf(r).value("param_version", 0ULL);
    EXPECT_GT(v2, v1);
    ASSERT_TRUE(obs.waitUntil([&] { return obs.params->version == v2; }, 10s, &d));
    EXPECT_LT(maxDiff(obs.params->param_set, set0), 1e-9)
        << dumpSet(obs.params->param_set) << " vs " << dumpSet(set0);
    EXPECT_EQ(obs.params->parent_version, v0) << "reverted set should name the set it restores";
    r = runCli(dir, with({"command", "save"}, domain));
    EXPECT_EQ(r.code, 0) << r.out << r.err;

    // Restart on the same state directory: the reverted set is active, under its version.
    ASSERT_EQ(stop(d), 0) << slurp(d.err);
    Proc d2 = spawn(MAGCALD_PATH, daemonArgs(cfg, dir / "state", "tumbling-leo", "1000", "60"), dir,
                    "magcald-2");
    Reaper reaper2{d2};
    Observer obs2(domain, false);
    waitUp(obs2, d2);
    ASSERT_TRUE(obs2.waitUntil([&] { return obs2.params->version >= v2; }, 10s, &d2));
    EXPECT_EQ(obs2.status->active_param_version, v2);
    EXPECT_LT(maxDiff(obs2.params->param_set, set0), 1e-9) << dumpSet(obs2.params->param_set);
    // Versions go on increasing after the restart.
    r = runCli(dir, with({"command", "load", "g=1.01,0.99,1.0;b=10,-20,30", "--json"}, domain));
    EXPECT_EQ(r.code, 0) << r.out << r.err;
    EXPECT_GT(ackOf(r).value("param_version", 0ULL), v2);
    EXPECT_EQ(stop(d2), 0) << slurp(d2.err);
}

TEST(PolicyE2E, OutOfBoundsUploadIsRejectedWithAReasonAndChangesNothing) {
    const auto dir = tempDir("bounds");
    const auto domain = domainFor(2);
    const auto cfg = writeConfig(dir, domain, std::string(FAST_WINDOWS) + "mode = \"frozen\"\n");
    Proc d = spawn(MAGCALD_PATH, daemonArgs(cfg, dir / "state", "tumbling-leo", "200", "60"), dir,
                   "magcald");
    Reaper reaper{d};
    Observer obs(domain, false);
    ASSERT_TRUE(obs.ok());
    waitUp(obs, d);
    const auto active0 = obs.status->active_param_version;
    const auto cand0 = obs.status->candidate_param_version;
    const auto params0 = *obs.params;

    struct Case {
        const char* set;
        const char* names;  // the parameter the reason must name
        const char* bound;  // and the bound
    };
    for (const Case& c : {Case{"g=2.5,1,1;b=0,0,0", "M11", "gain_max"},
                          Case{"g=1,1,1;b=300000,0,0", "o_x", "offset_max"},
                          Case{"M=1,0.3,0,0.3,1,0,0,0,1;o=0,0,0", "M12", "off_diagonal_max"}}) {
        auto r = runCli(dir, with({"command", "load", c.set, "--json"}, domain));
        EXPECT_EQ(r.code, 1) << c.set;
        const auto ack = ackOf(r);
        ASSERT_TRUE(ack.is_object()) << r.out << r.err;
        EXPECT_FALSE(ack.value("accepted", true));
        EXPECT_EQ(ack.value("reason", ""), "out-of-bounds") << r.out;
        const auto msg = ack.value("message", "");
        EXPECT_NE(msg.find(c.names), std::string::npos) << msg;
        EXPECT_NE(msg.find(c.bound), std::string::npos) << msg;
    }
    // A non-finite set never leaves the CLI (exit 1 naming the value).
    auto r = runCli(dir, with({"command", "load", "g=nan,1,1;b=0,0,0"}, domain));
    EXPECT_EQ(r.code, 1);

    std::this_thread::sleep_for(300ms);
    obs.poll();
    EXPECT_EQ(obs.status->active_param_version, active0);
    EXPECT_EQ(obs.status->candidate_param_version, cand0);
    EXPECT_EQ(obs.params->version, params0.version);
    EXPECT_LT(maxDiff(obs.params->param_set, params0.param_set), 1e-12);
    EXPECT_EQ(stop(d), 0) << slurp(d.err);
}

TEST(PolicyE2E, BadUploadWithinBoundsIsRolledBackAutomatically) {
    const auto dir = tempDir("rollback");
    const auto domain = domainFor(3);
    const auto cfg = writeConfig(dir, domain, std::string(FAST_WINDOWS) + "mode = \"manual\"\n");
    Proc d = spawn(MAGCALD_PATH, daemonArgs(cfg, dir / "state", "tumbling-leo", "500", "60"), dir,
                   "magcald");
    Reaper reaper{d};
    Observer obs(domain, true);
    ASSERT_TRUE(obs.ok());
    waitUp(obs, d);
    const auto v0 = obs.status->active_param_version;
    const magcal_ParamSet set0 = obs.params->param_set;

    // Wrong offsets (5, -4, 3 µT): inside offset_max (200 µT) and the change bound (20 µT).
    const char* bad = "g=1,1,1;b=5000,-4000,3000";
    auto r = runCli(dir, with({"command", "load", bad, "--json"}, domain));
    ASSERT_EQ(r.code, 0) << r.out << r.err;
    const auto vBad = ackOf(r).value("param_version", 0ULL);
    ASSERT_GT(vBad, v0);
    r = runCli(dir,
               with({"command", "activate", "--version", std::to_string(vBad), "--json"}, domain));
    ASSERT_EQ(r.code, 0) << r.out << r.err;
    const auto vActive = ackOf(r).value("param_version", 0ULL);
    ASSERT_GT(vActive, vBad);

    // Rolled back: a newer version whose set is the previous one, published and persisted.
    ASSERT_TRUE(obs.waitUntil(
        [&] { return obs.status->active_param_version > vActive && obs.params->version > vActive; },
        20s, &d))
        << "no rollback of v" << vActive << " (active v" << obs.status->active_param_version
        << "):\n"
        << slurp(d.err);
    EXPECT_LT(maxDiff(obs.params->param_set, set0), 1e-9) << dumpSet(obs.params->param_set);
    const auto vBack = obs.params->version;

    // Bounded: the bad set calibrated at most 3·k·W samples (k = 5, W = 40; the policy's bound
    // is k·W accepted samples), counted by seq on magcal/calibrated.
    std::uint64_t firstBad = 0;
    std::uint64_t firstBack = 0;
    for (const auto& c : obs.cal) {
        if (c.version == vActive && firstBad == 0) {
            firstBad = c.seq;
        }
        if (c.version == vBack && firstBack == 0) {
            firstBack = c.seq;
        }
    }
    ASSERT_NE(firstBad, 0U) << "no calibrated sample with the bad set seen";
    ASSERT_NE(firstBack, 0U);
    const auto badSamples = firstBack - firstBad;
    std::fprintf(stderr, "[measured] bad set v%llu calibrated %llu samples before rollback\n",
                 static_cast<unsigned long long>(vActive),
                 static_cast<unsigned long long>(badSamples));
    EXPECT_LE(badSamples, 3U * 5U * 40U);
    ASSERT_TRUE(obs.waitUntil([&] { return fs::exists(dir / "state" / "params.bin"); }, 5s));
    EXPECT_EQ(stop(d), 0) << slurp(d.err);

    // Persisted: a restart comes back with the rolled-back set.
    Proc d2 = spawn(MAGCALD_PATH, daemonArgs(cfg, dir / "state", "tumbling-leo", "200", "30"), dir,
                    "magcald-2");
    Reaper reaper2{d2};
    Observer obs2(domain, false);
    waitUp(obs2, d2);
    EXPECT_GE(obs2.status->active_param_version, vBack);
    EXPECT_LT(maxDiff(obs2.params->param_set, set0), 1e-9) << dumpSet(obs2.params->param_set);
    EXPECT_EQ(stop(d2), 0);
}

/// Write the accepted samples of [t0, t1] as design.md telemetry CSV, calibrated with the
/// existing set (the BRMM downlink form), for `magcal replay --uncalibrate EXISTING`.
std::size_t writeLegCsv(const Observer& obs, std::int64_t t0, std::int64_t t1,
                        const fs::path& csv) {
    // existing: M = diag(g), o = -b
    const double g[3] = {0.84, 0.79, 0.81};
    const double b[3] = {35766.7, -5601.3, 1037.5};
    std::ofstream out(csv);
    out.precision(12);
    out << "t_unix_s,eci_x_m,eci_y_m,eci_z_m,mag_x,mag_y,mag_z\n";
    std::size_t rows = 0;
    for (const auto& c : obs.cal) {
        if (!c.accepted || c.t_ns < t0 || c.t_ns > t1) {
            continue;
        }
        const auto raw = obs.raw.find(c.seq);
        if (raw == obs.raw.end()) {
            continue;
        }
        // Position at the sample time: the simulator publishes adcs/orbit per sample; else
        // interpolate linearly between the neighbours (10 s apart at most here).
        std::array<double, 3> pos{};
        const auto hit = obs.orbit.lower_bound(c.t_ns);
        if (hit != obs.orbit.end() && hit->first == c.t_ns) {
            pos = hit->second;
        } else if (hit != obs.orbit.end() && hit != obs.orbit.begin()) {
            const auto lo = std::prev(hit);
            const double f = static_cast<double>(c.t_ns - lo->first) /
                             static_cast<double>(hit->first - lo->first);
            if (hit->first - lo->first > 30'000'000'000LL) {
                continue;
            }
            for (int i = 0; i < 3; ++i) {
                pos[i] = lo->second[i] + f * (hit->second[i] - lo->second[i]);
            }
        } else {
            continue;
        }
        out << static_cast<double>(c.t_ns) * 1e-9 << "," << pos[0] << "," << pos[1] << ","
            << pos[2];
        for (int i = 0; i < 3; ++i) {
            out << "," << g[i] * (raw->second[i] + b[i]);
        }
        out << "\n";
        ++rows;
    }
    return rows;
}

/// Mean |error| of set `name` over all accepted samples of a replay report (train+val+test).
double replayMean(const json& rep, const std::string& name, std::size_t* n = nullptr) {
    for (const auto& s : rep["sets"]) {
        if (s.value("name", "") != name) {
            continue;
        }
        double sum = 0.0;
        std::size_t count = 0;
        for (const char* split : {"train", "val", "test"}) {
            const auto& m = s["metrics"][split];
            if (m.is_object() && m["n"].get<std::size_t>() > 0) {
                sum += m["mean_abs_nT"].get<double>() * m["n"].get<double>();
                count += m["n"].get<std::size_t>();
            }
        }
        if (n != nullptr) {
            *n = count;
        }
        return count == 0 ? std::nan("") : sum / static_cast<double>(count);
    }
    return std::nan("");
}

TEST(PolicyE2E, AutoOnBrmmLikeLearnsFromExistingSetThenCompareMatchesOfflineReplay) {
    const auto dir = tempDir("auto-compare");
    const auto domain = domainFor(4);
    const auto cfg = writeConfig(dir, domain, std::string(FAST_WINDOWS) + "mode = \"manual\"\n");
    Proc d = spawn(MAGCALD_PATH, daemonArgs(cfg, dir / "state", "brmm-like", "3000", "80"), dir,
                   "magcald");
    Reaper reaper{d};
    Observer obs(domain, true);
    ASSERT_TRUE(obs.ok());
    waitUp(obs, d);

    // Runs over UDP or, when a RouDi is up, over shared memory: both pass (measured with
    // systemd/roudi.toml's 320 B pool; with the old 256 B pool the simulated adcs/* inputs were
    // lost at this rate with TOO_MANY_CHUNKS_HELD_IN_PARALLEL). In simulation the factory set is
    // the scenario's on-board set: for brmm-like the existing analytical set of the paper (M =
    // diag(g), o = -b).
    const auto vExisting = obs.status->active_param_version;
    {
        magcal_ParamSet existing{};
        existing.model = magcal_MODEL_DIAG;
        const double g[3] = {0.84, 0.79, 0.81};
        const double b[3] = {35766.7, -5601.3, 1037.5};
        for (int i = 0; i < 3; ++i) {
            existing.matrix[4 * i] = g[i];
            existing.offset_S_nT[i] = -b[i];
        }
        ASSERT_LT(maxDiff(obs.params->param_set, existing), 1e-9) << dumpSet(obs.params->param_set);
    }

    // Baseline: one orbit of output calibrated with the existing set (manual: nothing else
    // becomes active).
    std::int64_t tBase0 = 0;
    ASSERT_TRUE(obs.waitUntil(
        [&] {
            for (const auto& c : obs.cal) {
                if (c.version == vExisting) {
                    tBase0 = tBase0 == 0 ? c.t_ns : tBase0;
                    return orbitsBetween(tBase0, obs.cal.back().t_ns, LEO_PERIOD_S) >= 1.0;
                }
            }
            return false;
        },
        30s, &d));
    const auto [baseline, nBase] =
        meanAbs(obs.cal, [&](const CalSample& c) { return c.version == vExisting; });
    ASSERT_GT(nBase, 100U);

    // auto: a learned set becomes active within the first few orbits.
    auto r = runCli(dir, with({"command", "set-mode", "auto"}, domain));
    ASSERT_EQ(r.code, 0) << r.out << r.err;
    obs.poll();
    const std::int64_t tAuto = obs.cal.back().t_ns;
    ASSERT_TRUE(obs.waitUntil(
        [&] {
            return obs.params->version > vExisting && obs.params->origin == magcal_ORIGIN_LEARNED &&
                   obs.status->active_param_version == obs.params->version;
        },
        30s, &d))
        << "no learned set activated in auto mode:\n"
        << slurp(d.err);
    std::int64_t tActivated = 0;
    for (const auto& c : obs.cal) {
        if (c.version > vExisting && c.t_ns >= tAuto) {
            tActivated = c.t_ns;
            break;
        }
    }
    ASSERT_NE(tActivated, 0);
    const double orbitsToActivate = orbitsBetween(tAuto, tActivated, LEO_PERIOD_S);
    EXPECT_LE(orbitsToActivate, 3.0);

    // Then the error falls by at least 50 %: mean |error| of the learned sets' output over the
    // last orbit, checked once per orbit for at most MAX_ORBITS orbits after the activation.
    constexpr double MAX_ORBITS = 12.0;
    double learned = std::nan("");
    std::size_t nLearned = 0;
    double orbitsToHalve = 0.0;
    std::string trajectory;
    for (double k = 1.0; k <= MAX_ORBITS; k += 1.0) {
        ASSERT_TRUE(obs.waitUntil(
            [&] { return orbitsBetween(tActivated, obs.cal.back().t_ns, LEO_PERIOD_S) >= k; }, 30s,
            &d));
        const std::int64_t tEnd = obs.cal.back().t_ns;
        std::tie(learned, nLearned) = meanAbs(obs.cal, [&](const CalSample& c) {
            return c.version > vExisting && orbitsBetween(c.t_ns, tEnd, LEO_PERIOD_S) <= 1.0;
        });
        trajectory += " " + std::to_string(static_cast<int>(learned));
        orbitsToHalve = k;
        if (learned <= 0.5 * baseline) {
            break;
        }
    }
    std::fprintf(stderr,
                 "[measured] auto: activated %.2f orbits after set-mode auto; mean |error| "
                 "existing %.1f nT (n=%zu) -> learned %.1f nT (n=%zu, last orbit), %.1f %% lower "
                 "after %.0f orbits; per orbit [nT]:%s\n",
                 orbitsToActivate, baseline, nBase, learned, nLearned,
                 100.0 * (1.0 - learned / baseline), orbitsToHalve, trajectory.c_str());
    EXPECT_GT(nLearned, 100U);
    EXPECT_LE(learned, 0.5 * baseline);

    // compare existing (a file, as `magcal params --json` prints a set) vs learned (the daemon's
    // active set), 3 orbits each, while this process captures the samples.
    const fs::path existingFile = dir / "existing.json";
    std::ofstream(existingFile) << R"({"sensor_id": 0, "set": {"model": "diag", "matrix": )"
                                << R"([0.84,0,0, 0,0.79,0, 0,0,0.81], "offset_S_nT": )"
                                << R"([-35766.7, 5601.3, -1037.5], "hk": []}})";
    obs.poll();
    const auto vLearned = obs.params->version;
    Proc cli = spawn(
        MAGCAL_CLI_PATH,
        {"command", "compare", existingFile.string(), "active", "--orbits", "3", "--json",
         "--domain", std::to_string(domain), "--timeout", "60", "--dds-config", loopbackUri()},
        dir, "compare");
    Reaper cliReaper{cli};
    ASSERT_TRUE(obs.waitUntil([&] { return !running(cli); }, 70s, &d)) << slurp(cli.err);
    const std::string out = slurp(cli.out);
    std::fprintf(stderr, "[cli] compare -> %d\n%s%s", cli.status, out.c_str(),
                 slurp(cli.err).c_str());
    ASSERT_EQ(cli.status, 0);
    const json doc = json::parse(out, nullptr, false);
    ASSERT_TRUE(doc.is_object() && doc.contains("compare")) << out;
    const auto& t = doc["compare"];
    ASSERT_TRUE(t["completed"].get<bool>());
    const auto& a = t["sets"][0];
    const auto& b = t["sets"][1];
    EXPECT_EQ(a["orbits"].get<unsigned>(), 3U);
    EXPECT_EQ(b["orbits"].get<unsigned>(), 3U);
    const double dA = a["mean_abs_magnitude_error_nT"].get<double>();
    const double dB = b["mean_abs_magnitude_error_nT"].get<double>();
    EXPECT_LT(dB, dA) << "the learned set should be better";
    EXPECT_EQ(t["better"], "B");
    // The result carries the sets that ran: B is the learned set `active` resolved to, one of
    // the sets the daemon published as active (auto mode may activate newer ones meanwhile).
    const auto& ranB = doc["result"]["b"]["set"];
    ASSERT_TRUE(ranB["matrix"].is_array() && ranB["matrix"].size() == 9U) << out;
    magcal_ParamSet setB{};
    for (std::size_t i = 0; i < 9; ++i) {
        setB.matrix[i] = ranB["matrix"][i].get<double>();
    }
    for (std::size_t i = 0; i < 3; ++i) {
        setB.offset_S_nT[i] = ranB["offset_S_nT"][i].get<double>();
    }
    bool published = false;
    for (const auto& p : obs.paramsHistory) {
        published = published || (p.version >= vLearned && p.origin == magcal_ORIGIN_LEARNED &&
                                  maxDiff(p.param_set, setB) < 1e-9);
    }
    EXPECT_TRUE(published) << "set B " << dumpSet(setB) << " was never the active learned set";
    EXPECT_EQ(doc["compare"]["sets"][1]["set"], "active");
    // Stderr shows progress from magcal/status.
    EXPECT_NE(slurp(cli.err).find("compare: "), std::string::npos);

    // Offline: the same samples (captured here: magcal/raw by seq, magcal/calibrated for the
    // daemon's screening and time, adcs/orbit for the position) through `magcal replay`.
    const auto leg = [&](const json& s, const std::string& name) {
        const fs::path csv = dir / (name + ".csv");
        const auto rows = writeLegCsv(obs, s["start_time_unix_ns"].get<std::int64_t>(),
                                      s["end_time_unix_ns"].get<std::int64_t>(), csv);
        const fs::path rep = dir / (name + ".json");
        auto rr = runCli(dir,
                         {"replay", csv.string(), "--uncalibrate", BRMM_EXISTING, "--methods",
                          "default", "--compare", "learned=" + dumpSet(setB), "--no-payload-filter",
                          "--json", rep.string(), "--no-progress"},
                         60s);
        EXPECT_EQ(rr.code, 0) << rr.err;
        return std::make_pair(rows, json::parse(slurp(rep), nullptr, false));
    };
    const auto [rowsA, repA] = leg(a, "leg-a");
    const auto [rowsB, repB] = leg(b, "leg-b");
    ASSERT_TRUE(repA.is_object() && repB.is_object());
    std::size_t nA = 0;
    std::size_t nB = 0;
    const double offA = replayMean(repA, "existing", &nA);
    const double offB = replayMean(repB, "learned", &nB);
    std::fprintf(stderr,
                 "[measured] compare: daemon A (existing) %.2f nT n=%u, B (learned) %.2f nT n=%u; "
                 "offline replay A %.2f nT n=%zu (of %zu rows), B %.2f nT n=%zu (of %zu rows); "
                 "angle change mean %.3f deg\n",
                 dA, a["samples"].get<unsigned>(), dB, b["samples"].get<unsigned>(), offA, nA,
                 rowsA, offB, nB, rowsB, t["angle_change_deg"]["mean"].get<double>());
    EXPECT_GT(rowsA, 0.8 * a["samples"].get<double>()) << "samples lost in the capture";
    EXPECT_GT(rowsB, 0.8 * b["samples"].get<double>()) << "samples lost in the capture";
    EXPECT_NEAR(offA, dA, 0.05 * dA);
    EXPECT_NEAR(offB, dB, 0.05 * dB);
    EXPECT_EQ(stop(d), 0) << slurp(d.err);
}

// ------------------------------------------------------------------------------------------

class PolicySecurity : public ::testing::Test {
protected:
    static void SetUpTestSuite() {
        s_dir = tempDir("security-ca");
        const std::string cmd = std::string(MAGCAL_SOURCE_DIR) + "/tools/dds/make-test-ca.sh " +
                                s_dir.string() + " >/dev/null 2>&1";
        s_ok = std::system(cmd.c_str()) == 0;
        // In simulation magcald is also its own ADCS (it publishes adcs/orbit, housekeeping and
        // sun_vector), which the flight permissions do not grant it: re-sign a test copy of
        // systemd/security/permissions.xml that adds adcs/* to magcald's publish list. The
        // operator/observer/intruder grants stay exactly as in flight.
        if (s_ok) {
            const fs::path perm = s_dir / "permissions.xml";
            std::string text = slurp(perm);
            const std::string anchor = "<topic>magcal/raw</topic>";
            const auto at = text.find(anchor);  // the first grant is magcald's
            s_ok = at != std::string::npos;
            if (s_ok) {
                text.insert(at, "<topic>adcs/*</topic>");
                std::ofstream(perm) << text;
                const std::string sign = "cd " + s_dir.string() +
                                         " && openssl smime -sign -text -in permissions.xml "
                                         "-signer ca.pem -inkey ca_key.pem -out permissions.p7s";
                s_ok = std::system(sign.c_str()) == 0;
            }
        }
    }
    void SetUp() override {
        if (!s_ok) {
            GTEST_SKIP() << "test CA not made (openssl missing?)";
        }
    }
    /// Cyclone config for one identity: loopback transport + systemd/security's fragment with
    /// this test CA's files.
    static std::string configFor(const std::string& id) {
        const auto f = [](const std::string& n) { return "file:" + (s_dir / n).string(); };
        const fs::path xml = s_dir / ("sec-" + id + ".xml");
        std::ofstream(xml)
            << "<CycloneDDS><Domain id=\"any\"><Security><Authentication>"
               "<Library path=\"dds_security_auth\" initFunction=\"init_authentication\" "
               "finalizeFunction=\"finalize_authentication\"/>"
            << "<IdentityCA>" << f("ca.pem") << "</IdentityCA><IdentityCertificate>"
            << f(id + ".pem") << "</IdentityCertificate><PrivateKey>" << f(id + "_key.pem")
            << "</PrivateKey></Authentication><AccessControl>"
               "<Library path=\"dds_security_ac\" initFunction=\"init_access_control\" "
               "finalizeFunction=\"finalize_access_control\"/>"
            << "<PermissionsCA>" << f("ca.pem") << "</PermissionsCA><Governance>"
            << f("governance.p7s") << "</Governance><Permissions>" << f("permissions.p7s")
            << "</Permissions></AccessControl><Cryptographic>"
               "<Library path=\"dds_security_crypto\" initFunction=\"init_crypto\" "
               "finalizeFunction=\"finalize_crypto\"/></Cryptographic></Security></Domain>"
               "</CycloneDDS>";
        const fs::path lo = s_dir / "lo.xml";
        std::ofstream(lo) << loopbackXml();
        return "file://" + lo.string() + ",file://" + xml.string();
    }
    static inline fs::path s_dir;
    static inline bool s_ok = false;
};

TEST_F(PolicySecurity, OnlyTheOperatorIdentityIsObeyed) {
    const auto dir = tempDir("security");
    const auto domain = domainFor(5);
    const auto cfg =
        writeConfig(dir, domain, "[policy]\nmode = \"manual\"\n", configFor("magcald"));
    Proc d = spawn(MAGCALD_PATH, daemonArgs(cfg, dir / "state", "tumbling-leo", "100", "40"), dir,
                   "magcald");
    Reaper reaper{d};
    Observer obs(domain, false, configFor("observer"));
    ASSERT_TRUE(obs.ok());
    waitUp(obs, d);
    ASSERT_EQ(obs.status->mode, magcal_MODE_MANUAL);

    // The operator is obeyed. The CLI writes its command again (same id) while no ack has come,
    // which covers a first write lost before the daemon's reader can decrypt it.
    auto r = runCli(dir, with({"command", "set-mode", "frozen"}, domain, configFor("operator")));
    ASSERT_EQ(r.code, 0) << r.out << r.err;
    ASSERT_TRUE(obs.waitUntil([&] { return obs.status->mode == magcal_MODE_FROZEN; }, 5s, &d));
    const auto lastId = obs.status->last_command_id;

    // A valid certificate without the operator grant, and a participant without security: their
    // commands never reach the daemon (the CLI finds no authorised reader and exits 1).
    for (const std::string who : {"intruder", "observer", ""}) {
        std::vector<std::string> args = {
            "command", "set-mode", "auto", "--domain", std::to_string(domain), "--timeout", "4"};
        if (!who.empty()) {
            args.push_back("--dds-config");
            args.push_back(configFor(who));
        } else {
            args.push_back("--dds-config");
            args.push_back("file://" + (s_dir / "lo.xml").string());
        }
        r = runCli(dir, args, 20s);
        EXPECT_EQ(r.code, 1) << (who.empty() ? "unsecured" : who) << ": " << r.out;
        std::this_thread::sleep_for(500ms);
        obs.poll();
        EXPECT_EQ(obs.status->mode, magcal_MODE_FROZEN) << (who.empty() ? "unsecured" : who);
        EXPECT_EQ(obs.status->last_command_id, lastId) << (who.empty() ? "unsecured" : who);
    }
    EXPECT_EQ(stop(d), 0) << slurp(d.err);
}

}  // namespace
}  // namespace magcal::policy_e2e
