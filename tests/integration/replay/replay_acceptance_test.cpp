// Acceptance tests of `magcal replay` on small simulated files made with lib/sim:
// brmm-like (SGD and NLLS beat the existing set), tumbling-leo (the best estimator at the floor,
// truth within 3 sigma), the JSON schema, plots, thread determinism, and bad input.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <random>
#include <set>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

#include "calib/params.hpp"
#include "calib/screening.hpp"
#include "replay/replay.hpp"
#include "sim_csv.hpp"

namespace {

using namespace magcal;
namespace fs = std::filesystem;

const char* const EXISTING = "g=0.84,0.79,0.81;b=35766.7,-5601.3,1037.5";

fs::path workDir() {
    static const fs::path d = [] {
        fs::path p = fs::path(MAGCAL_BINARY_DIR) / "replay_acceptance";
        fs::create_directories(p);
        return p;
    }();
    return d;
}

bool haveModels() {
    return fs::exists(replay_test::sourceDir() / "data/wmm/igrf14.wmm") &&
           fs::exists(replay_test::sourceDir() / "data/wmm/wmm2025.wmm");
}

/// A scenario shortened to a few thousand rows, written once per test program.
struct SimFile {
    fs::path csv;
    fs::path truthJson;  ///< STEM.truth.json next to csv (found by the replay itself)
    sim::TruthParams truth;
    sim::Scenario sc;
};

const SimFile& simFile(const std::string& name, double orbits, double interval_s) {
    static std::map<std::string, SimFile> cache;
    auto it = cache.find(name);
    if (it != cache.end()) {
        return it->second;
    }
    SimFile f;
    auto sc = replay_test::loadScenario(name);
    EXPECT_TRUE(sc) << (sc ? "" : sc.error().message);
    f.sc = *sc;
    f.sc.orbits = orbits;
    f.sc.duration_s = 0.0;
    f.sc.sampleInterval_s = interval_s;
    // One file per test case: ctest runs the cases of this binary as parallel processes, which
    // would otherwise write and rename the same file at the same time.
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    const std::string stem = name + "." + (info ? info->name() : "shared");
    f.csv = workDir() / (stem + ".csv");
    f.truthJson = workDir() / (stem + ".truth.json");
    auto r = replay_test::writeSimCsv(f.sc, f.csv, 0, f.truthJson);
    EXPECT_TRUE(r) << (r ? "" : r.error().message);
    if (r) {
        f.truth = r->truth;
    }
    return cache.emplace(name, f).first->second;
}

const replay::SetResult* findSet(const replay::ReplayResult& r, const std::string& name) {
    for (const auto& s : r.sets) {
        if (s.name == name && s.error.empty()) {
            return &s;
        }
    }
    return nullptr;
}

std::string readAll(const fs::path& p) {
    std::ifstream in(p);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

/// Runs the whole command with stdout/stderr captured.
struct CommandRun {
    int code{0};
    std::string out, err;
};
CommandRun runCommand(const replay::ReplayOptions& o) {
    CommandRun r;
    std::FILE* out = std::tmpfile();
    std::FILE* err = std::tmpfile();
    r.code = replay::runReplay(o, out, err);
    for (auto [f, s] : {std::pair{out, &r.out}, std::pair{err, &r.err}}) {
        std::rewind(f);
        char buf[4096];
        std::size_t n = 0;
        while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) {
            s->append(buf, n);
        }
        std::fclose(f);
    }
    return r;
}

TEST(ReplayBrmmLike, SgdAndNllsCutTheTestErrorAgainstTheExistingSet) {
    if (!haveModels()) {
        GTEST_SKIP() << "data/wmm model files are missing";
    }
    const SimFile& f = simFile("brmm-like", 8.0, 10.0);
    replay::ReplayOptions o;
    o.file = f.csv;
    o.uncalibrate = EXISTING;
    o.methods = "sgd-b25s0,sgd-b1sb,nlls";
    auto r = replay::runPipeline(o);
    ASSERT_TRUE(r) << r.error().message;
    const auto* existing = findSet(*r, "existing");
    ASSERT_NE(existing, nullptr);
    ASSERT_GT(r->test().size(), 300U);
    // The paper's screen: payload-current samples and outliers are dropped with their reason.
    EXPECT_GT(r->rejects[static_cast<std::size_t>(calib::RejectReason::PAYLOAD_CURRENT_ON)], 0U);
    // The brmm-like spikes (15 µT on one axis, 0.3 % of samples) that pass the first screen
    // are caught by the second pass on the residuals of a first fit; none is left in the
    // test split afterwards (each would be > 3 µT off).
    EXPECT_GT(r->residualOutliers, 0U);
    {
        const auto* nllsSet = findSet(*r, "nlls");
        ASSERT_NE(nllsSet, nullptr);
        EXPECT_LT(nllsSet->test.max_nT, 2000.0);
        std::size_t marked = 0;
        for (const auto& row : r->data) {
            marked += row.reason == replay::RESIDUAL_OUTLIER_REASON ? 1 : 0;
        }
        EXPECT_EQ(marked, r->residualOutliers);
    }
    for (const char* m : {"sgd-b25s0", "sgd-b1sb", "nlls"}) {
        const auto* s = findSet(*r, m);
        ASSERT_NE(s, nullptr) << m;
        const double cut = 100.0 * (1.0 - s->test.mean_abs_nT / existing->test.mean_abs_nT);
        std::printf(
            "brmm-like: %-10s test mean |error| %8.1f nT vs existing %8.1f nT: %.1f %% "
            "lower\n",
            m, s->test.mean_abs_nT, existing->test.mean_abs_nT, cut);
        EXPECT_LT(s->test.mean_abs_nT, existing->test.mean_abs_nT) << m;
    }
    // NLLS recovers the paper's Table 3 NLLS column (the truth) within 3 sigma.
    const auto* nlls = findSet(*r, "nlls");
    ASSERT_TRUE(nlls->fit && nlls->hasSigma);
    auto paper = calib::toPaper(nlls->params);
    ASSERT_TRUE(paper);
    for (int a = 0; a < 3; ++a) {
        EXPECT_NEAR(paper->g(a), f.truth.gain(a), 3.0 * nlls->fit->sigma(a)) << "g" << a;
        EXPECT_NEAR(paper->b_nT(a), f.truth.bias_nT(a), 3.0 * nlls->fit->sigma(3 + a)) << "b" << a;
    }
    const std::string md = replay::markdownReport(*r);
    EXPECT_NE(md.find("| existing |"), std::string::npos);
    EXPECT_NE(md.find("PAYLOAD_CURRENT_ON"), std::string::npos);
}

TEST(ReplayTumblingLeo, BestEstimatorAtTheFloorAndTruthWithinThreeSigma) {
    if (!haveModels()) {
        GTEST_SKIP() << "data/wmm model files are missing";
    }
    const SimFile& f = simFile("tumbling-leo", 2.0, 2.0);
    replay::ReplayOptions o;
    o.file = f.csv;
    o.model = "sym";
    o.methods = "nlls,twostep,rls,sgd-pre";
    auto r = replay::runPipeline(o);
    ASSERT_TRUE(r) << r.error().message;
    const replay::SetResult* best = nullptr;
    for (const auto& s : r->sets) {
        if (s.origin == "fit" && s.error.empty() &&
            (best == nullptr || s.test.rms_nT < best->test.rms_nT)) {
            best = &s;
        }
    }
    ASSERT_NE(best, nullptr);
    // The floor this data really has: sensor noise and the true reference error
    // (|B_true| - |B_ref|), from the simulation itself, over the test samples.
    std::mt19937_64 rng(f.sc.seed);
    auto fields = sim::loadTruthFields(
        f.sc.field, std::vector<fs::path>{replay_test::sourceDir() / "data/wmm"});
    ASSERT_TRUE(fields);
    auto simr = sim::Simulator::create(f.sc, *fields->main, nullptr, rng);
    ASSERT_TRUE(simr);
    std::vector<double> trueF;
    sim::SimSample s;
    while (simr->next(s) == sim::SimStatus::OK) {
        trueF.push_back(s.fieldTrue_S_nT.norm());
    }
    ASSERT_EQ(trueF.size(), r->data.size());
    double ss = 0.0;
    for (std::size_t i : r->testRows) {
        const double d = trueF[i] - r->data[i].ref_nT;
        ss += d * d;
    }
    const double refErr = std::sqrt(ss / static_cast<double>(r->testRows.size()));
    const double trueFloor = std::sqrt(refErr * refErr + 15.0 * 15.0);
    std::printf(
        "tumbling-leo: best %s test RMS %.1f nT; true floor %.1f nT (ratio %.3f); "
        "reported floor %.1f nT (ratio %.3f)\n",
        best->name.c_str(), best->test.rms_nT, trueFloor, best->test.rms_nT / trueFloor,
        r->floor_nT, best->test.rms_nT / r->floor_nT);
    // The replay's own empirical floor (from the truth file it found next to the CSV) is this
    // figure plus quantisation; the acceptance holds against it, not the nominal WMM floor.
    ASSERT_GT(r->floorEmpirical_nT, 0.0) << "the truth file was not picked up";
    EXPECT_EQ(r->truthSamples, r->testRows.size());
    EXPECT_NEAR(r->truthRefErrorRms_nT, refErr, 1e-6 * refErr);
    EXPECT_NEAR(r->floorEmpirical_nT, trueFloor, 0.02 * trueFloor);
    EXPECT_GT(r->floor_nT, 2.0 * r->floorEmpirical_nT);  // the nominal one is far above
    std::printf("tumbling-leo: empirical floor %.1f nT, best/empirical %.3f\n",
                r->floorEmpirical_nT, best->test.rms_nT / r->floorEmpirical_nT);
    EXPECT_LE(best->test.rms_nT, 1.10 * trueFloor);
    EXPECT_LE(best->test.rms_nT, 1.10 * r->floorEmpirical_nT);
    // Truth within the reported 3 sigma, for every estimated parameter of the best fit.
    ASSERT_TRUE(best->fit && best->hasSigma);
    const auto& names = best->fit->names;
    for (std::size_t k = 0; k < names.size(); ++k) {
        const std::string& n = names[k];
        double truth = 0.0;
        double est = 0.0;
        if (n[0] == 'M') {
            const int i = n[1] - '1';
            const int j = n[2] - '1';
            truth = f.truth.matrix(i, j);
            est = best->params.matrix(i, j);
        } else {
            const int a = n[2] - 'x';
            truth = f.truth.offset_nT(a);
            est = best->params.offset_nT(a);
        }
        const double sig = best->fit->sigma(static_cast<Eigen::Index>(k));
        std::printf("  %-4s truth %12.5f est %12.5f sigma %10.5f (%.2f sigma)\n", n.c_str(), truth,
                    est, sig, std::abs(est - truth) / sig);
        EXPECT_LE(std::abs(est - truth), 3.0 * sig) << n;
    }
}

TEST(ReplayJson, SchemaKeysPresentAndTyped) {
    if (!haveModels()) {
        GTEST_SKIP() << "data/wmm model files are missing";
    }
    const SimFile& f = simFile("brmm-like", 8.0, 10.0);
    replay::ReplayOptions o;
    o.file = f.csv;
    o.uncalibrate = EXISTING;
    o.methods = "sgd-b25s0,nlls";
    o.hk = {"payload_current_a"};
    o.payloadFilter = false;
    o.compare = {"table3-b25s0=g=0.8064,0.8950,0.8759;b=34282.7,-6004.3,-599.3"};
    o.json = workDir() / "out.json";
    fs::remove(o.json);
    const CommandRun run = runCommand(o);
    ASSERT_EQ(run.code, 0) << run.err;
    EXPECT_NE(run.out.find("paper Table 2"), std::string::npos);
    const auto j = nlohmann::json::parse(readAll(o.json));
    ASSERT_TRUE(j["input"]["file"].is_string());
    ASSERT_TRUE(j["input"]["rows"].is_number_integer());
    ASSERT_TRUE(j["input"]["accepted"].is_number_integer());
    ASSERT_TRUE(j["input"]["model_epochs"].is_array());
    EXPECT_EQ(j["input"]["model_epochs"][0], "wmm2025");
    ASSERT_TRUE(j["rejects"].is_object());
    for (const auto& [k, v] : j["rejects"].items()) {
        EXPECT_TRUE(v.is_number_integer()) << k;
    }
    ASSERT_TRUE(j["split"]["kind"].is_string());
    for (const char* k : {"train", "val", "test"}) {
        EXPECT_TRUE(j["split"][k].is_number_integer()) << k;
    }
    ASSERT_TRUE(j["floor_nT"].is_number());
    ASSERT_TRUE(j["sets"].is_array());
    std::set<std::string> names;
    for (const auto& s : j["sets"]) {
        names.insert(s["name"].get<std::string>());
        EXPECT_TRUE(s["model"].is_string());
        ASSERT_EQ(s["params"]["matrix"].size(), 9U);
        ASSERT_EQ(s["params"]["offset_nT"].size(), 3U);
        EXPECT_TRUE(s["params"]["matrix"][0].is_number());
        EXPECT_EQ(s["params"]["paper"]["g"].size(), 3U);
        EXPECT_EQ(s["params"]["paper"]["b_nT"].size(), 3U);
        EXPECT_EQ(s["params"]["paper"]["b_nn_nT"].size(), 3U);
        EXPECT_EQ(s["params"]["hk_nT_per_unit"]["payload_current_a"].size(), 3U);
        if (s["name"] == "nlls") {
            ASSERT_TRUE(s["sigma"].is_object());
            EXPECT_EQ(s["sigma"]["matrix"].size(), 9U);
            EXPECT_EQ(s["sigma"]["offset_nT"].size(), 3U);
            EXPECT_EQ(s["sigma"]["hk_nT_per_unit"]["payload_current_a"].size(), 3U);
            EXPECT_GT(s["sigma"]["offset_nT"][0].get<double>(), 0.0);
        }
        if (s["name"] == "existing") {
            EXPECT_TRUE(s["sigma"].is_null());
        }
        EXPECT_TRUE(s["observability"]["condition_number"].is_number() ||
                    s["observability"]["condition_number"].is_null());
        EXPECT_TRUE(s["observability"]["weak_directions"].is_array());
        for (const char* part : {"train", "val", "test"}) {
            const auto& m = s["metrics"][part];
            EXPECT_TRUE(m["n"].is_number_integer());
            for (const char* k : {"mean_abs_nT", "rms_nT", "max_nT"}) {
                EXPECT_TRUE(m[k].is_number()) << part << " " << k;
            }
        }
        EXPECT_TRUE(s["fit"]["iterations"].is_number_integer());
        EXPECT_TRUE(s["fit"]["converged"].is_boolean());
        EXPECT_TRUE(s["fit"]["reason"].is_string());
    }
    for (const char* n : {"default", "existing", "table3-b25s0", "sgd-b25s0", "nlls"}) {
        EXPECT_EQ(names.count(n), 1U) << n;
    }
    ASSERT_TRUE(j["angles_deg"].is_object());
    ASSERT_TRUE(j["angles_deg"].contains("existing vs nlls"));
    for (const char* k : {"mean", "max", "std"}) {
        EXPECT_TRUE(j["angles_deg"]["existing vs nlls"][k].is_number()) << k;
    }
}

TEST(ReplayThreads, TwoThreadsGiveTheSameResultAsOne) {
    if (!haveModels()) {
        GTEST_SKIP() << "data/wmm model files are missing";
    }
    const SimFile& f = simFile("brmm-like", 8.0, 10.0);
    replay::ReplayOptions o;
    o.file = f.csv;
    o.uncalibrate = EXISTING;
    o.methods = "sgd-b25s0,nlls,twostep";
    o.threads = 1;
    auto one = replay::runPipeline(o);
    o.threads = 2;
    auto two = replay::runPipeline(o);
    ASSERT_TRUE(one && two);
    // The same samples, screens and fits; only the frame cache epochs of the second chunk
    // differ, which moves |B_ref| by far less than a picotesla.
    ASSERT_EQ(one->sets.size(), two->sets.size());
    EXPECT_EQ(one->rejects, two->rejects);
    EXPECT_EQ(one->test().size(), two->test().size());
    for (std::size_t i = 0; i < one->sets.size(); ++i) {
        const auto& a = one->sets[i];
        const auto& b = two->sets[i];
        EXPECT_EQ(a.name, b.name);
        EXPECT_NEAR(a.test.mean_abs_nT, b.test.mean_abs_nT, 1e-6) << a.name;
        EXPECT_LT((a.params.matrix - b.params.matrix).cwiseAbs().maxCoeff(), 1e-9) << a.name;
        EXPECT_LT((a.params.offset_nT - b.params.offset_nT).cwiseAbs().maxCoeff(), 1e-6) << a.name;
    }
}

TEST(ReplayPlots, WritesEveryPngThroughGnuplot) {
    if (!haveModels()) {
        GTEST_SKIP() << "data/wmm model files are missing";
    }
    if (std::system("gnuplot --version >/dev/null 2>&1") != 0) {
        GTEST_SKIP() << "gnuplot is not installed (gnuplot-nox)";
    }
    const SimFile& f = simFile("brmm-like", 8.0, 10.0);
    replay::ReplayOptions o;
    o.file = f.csv;
    o.uncalibrate = EXISTING;
    o.methods = "sgd-b25s0,sgd-b1sb,nlls";
    o.plots = workDir() / "plots";
    fs::remove_all(o.plots);
    const CommandRun run = runCommand(o);
    ASSERT_EQ(run.code, 0) << run.err;
    for (const char* p :
         {"magnitude_vs_time.png", "error_vs_time.png", "angle_histogram.png", "sgd_loss.png",
          "error_histogram_existing.png", "error_histogram_nlls.png"}) {
        const fs::path file = o.plots / p;
        ASSERT_TRUE(fs::exists(file)) << file;
        const std::string head = readAll(file).substr(0, 8);
        EXPECT_EQ(head, std::string("\x89PNG\r\n\x1a\n", 8)) << file;
    }
    for (const auto& e : fs::directory_iterator(o.plots)) {
        EXPECT_EQ(e.path().extension(), ".png") << "left behind: " << e.path();
    }
}

// ---- bad input: exit 1, a message with the line number, nothing written

struct BadCase {
    const char* name;
    std::string text;
    bool strict;
    const char* expect;  ///< substring of the message ("FILE:LINE: ...")
};

class ReplayBadInput : public ::testing::TestWithParam<BadCase> {};

TEST_P(ReplayBadInput, ExitsOneWithTheLineAndWritesNothing) {
    const BadCase& c = GetParam();
    const fs::path csv = workDir() / (std::string("bad_") + c.name + ".csv");
    {
        std::ofstream out(csv, std::ios::binary);
        out << c.text;
    }
    replay::ReplayOptions o;
    o.file = csv;
    o.strict = c.strict;
    o.json = workDir() / (std::string("bad_") + c.name + ".json");
    o.plots = workDir() / (std::string("bad_plots_") + c.name);
    fs::remove(o.json);
    fs::remove_all(o.plots);
    const CommandRun run = runCommand(o);
    EXPECT_EQ(run.code, 1) << run.err;
    EXPECT_NE(run.err.find(csv.string() + ":" + c.expect), std::string::npos) << run.err;
    EXPECT_TRUE(run.out.empty()) << run.out;
    EXPECT_FALSE(fs::exists(o.json));
    EXPECT_FALSE(fs::exists(o.plots));
    for (const auto& e : fs::directory_iterator(workDir())) {
        EXPECT_EQ(e.path().string().find(".tmp."), std::string::npos) << e.path();
    }
}

const std::string HEAD = "t_unix_s,lat_deg,lon_deg,alt_m,mag_x,mag_y,mag_z\n";
std::string rows(int n, double t0 = 1780000000.0) {
    std::string s;
    for (int i = 0; i < n; ++i) {
        char buf[160];
        std::snprintf(buf, sizeof buf, "%.1f,%.3f,%.3f,500000,%.1f,%.1f,%.1f\n", t0 + 10.0 * i,
                      -60.0 + 0.1 * i, 0.2 * i, 20000.0 + i, -5000.0 + 2.0 * i, 30000.0 - i);
        s += buf;
    }
    return s;
}

INSTANTIATE_TEST_SUITE_P(
    Cases, ReplayBadInput,
    ::testing::Values(
        BadCase{"truncated", HEAD + rows(40) + "1780000400.0,12.0,3.0,500000,2000", true,
                "42: truncated row"},
        BadCase{"missing_column", "t_unix_s,lat_deg,lon_deg,alt_m,mag_x,mag_y\n" + rows(3), false,
                "1: missing column mag_z"},
        BadCase{"unknown_unit",
                "t_unix_s,lat_deg,lon_deg,alt_m,mag_x_kT,mag_y_kT,mag_z_kT\n" + rows(3), false,
                "1:"},
        BadCase{"time_not_increasing", HEAD + rows(10) + rows(1, 1780000050.0), true,
                "12: time not increasing"},
        BadCase{"mixed_frames",
                "t_unix_s,lat_deg,lon_deg,alt_m,eci_x_m,eci_y_m,eci_z_m,mag_x,"
                "mag_y,mag_z\n1,2,3,4,5,6,7,8,9,10\n",
                false, "1: mixed position frames"}),
    [](const ::testing::TestParamInfo<BadCase>& i) { return std::string(i.param.name); });

TEST(ReplayBadInputLenient, SkipsAMalformedRowAndNamesItsLine) {
    if (!haveModels()) {
        GTEST_SKIP() << "data/wmm model files are missing";
    }
    // The simulated file with its line 50 repeated after line 201: that row's time goes back.
    const SimFile& f = simFile("brmm-like", 8.0, 10.0);
    const fs::path csv = workDir() / "lenient.csv";
    {
        std::ifstream in(f.csv);
        std::ofstream out(csv, std::ios::binary);
        std::string l;
        std::string line50;
        for (int n = 1; std::getline(in, l); ++n) {
            out << l << "\n";
            if (n == 50) {
                line50 = l;
            }
            if (n == 201) {
                out << line50 << "\n";
            }
        }
    }
    replay::ReplayOptions o;
    o.file = csv;
    o.uncalibrate = EXISTING;
    o.methods = "default";
    const CommandRun run = runCommand(o);
    EXPECT_EQ(run.code, 0) << run.err;
    EXPECT_NE(run.err.find(csv.string() + ":202: time not increasing"), std::string::npos)
        << run.err;
}

TEST(ReplayUsage, BadOptionValuesAreUsageErrors) {
    replay::ReplayOptions o;
    o.file = "/nonexistent.csv";
    for (auto mutate : std::vector<std::function<void(replay::ReplayOptions&)>>{
             [](auto& x) { x.magUnit = "kT"; }, [](auto& x) { x.split = "random:0.7,0.1"; },
             [](auto& x) { x.split = "date:2018-13-45"; }, [](auto& x) { x.methods = "magic"; },
             [](auto& x) { x.model = "full"; }, [](auto& x) { x.uncalibrate = "g=1,2;b=0,0,0"; },
             [](auto& x) { x.compare = {"noequals"}; }}) {
        replay::ReplayOptions b = o;
        mutate(b);
        const CommandRun run = runCommand(b);
        EXPECT_EQ(run.code, 2) << run.err;
        EXPECT_FALSE(run.err.empty());
    }
    const CommandRun missing = runCommand(o);
    EXPECT_EQ(missing.code, 1);
    EXPECT_NE(missing.err.find("/nonexistent.csv"), std::string::npos) << missing.err;
}

}  // namespace
