// The replay's cold start (tools/replay/coldstart.*). Acceptance: `magcal simulate boom-cold`
// telemetry, then `magcal replay` with no --uncalibrate and no start set: the bootstrap path
// runs; at least 95 % of the rows the truth set would accept are accepted; every parameter of
// the nlls fit is within 4 sigma of the truth; the test RMS is within 10 % of the empirical
// floor. Then the start-set path on data the identity explains, degenerate data (too few rows,
// no attitude variation, every row beyond a physical limit) as clear errors, and undetermined
// parameters printed as "undetermined"; and the README's "Reproduce the paper" run held to what
// the README says of it.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "calib/params.hpp"
#include "calib/screening.hpp"
#include "replay/replay.hpp"
#include "sim_csv.hpp"

namespace {

using namespace magcal;
namespace fs = std::filesystem;
using nlohmann::json;

fs::path workDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    fs::path p = fs::path(MAGCAL_BINARY_DIR) / "replay_coldstart" /
                 (info ? std::string(info->name()) : std::string("shared"));
    fs::remove_all(p);
    fs::create_directories(p);
    return p;
}

bool haveModels() {
    return fs::exists(replay_test::sourceDir() / "data/wmm/igrf14.wmm") &&
           fs::exists(replay_test::sourceDir() / "data/wmm/wmm2025.wmm");
}

std::string readAll(const fs::path& p) {
    std::ifstream in(p);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

/// Runs `magcal ARGS` with stdout and stderr to files; returns the exit status.
int magcal(const std::string& args, const fs::path& out, const fs::path& err) {
    const std::string cmd = std::string("'") + MAGCAL_CLI + "' " + args + " >'" + out.string() +
                            "' 2>'" + err.string() + "'";
    const int st = std::system(cmd.c_str());
    return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

/// Rows the truth set would accept: the replay's screen (25 % rule, running outlier test at the
/// default k) against the truth, over the rows that passed the physical checks, in time order.
std::vector<bool> truthAccepts(const replay::ReplayResult& r, const calib::CalibrationParams& t) {
    calib::Screening screen{calib::ScreeningConfig{}};
    calib::ScreenInput in{};
    std::vector<bool> ok(r.data.size(), false);
    for (std::size_t i = 0; i < r.data.size(); ++i) {
        const auto why = static_cast<calib::RejectReason>(r.data[i].reason);
        const bool physical =
            r.data[i].ref_nT > 0.0 && (why == calib::RejectReason::ACCEPTED ||
                                       why == calib::RejectReason::REFERENCE_MISMATCH ||
                                       why == calib::RejectReason::ROBUST_OUTLIER ||
                                       r.data[i].reason == replay::RESIDUAL_OUTLIER_REASON);
        if (!physical) {
            continue;
        }
        in.obs = replay::makeObservation(r, i, r.sensorSigma_nT);
        ok[i] = screen.check(in, t) == calib::RejectReason::ACCEPTED;
    }
    return ok;
}

TEST(ReplayColdStart, BoomColdFromMagcalSimulateWithoutAStartSetReachesTheFloor) {
    if (!haveModels()) {
        GTEST_SKIP() << "data/wmm model files are missing";
    }
    const fs::path dir = workDir();
    const fs::path csv = dir / "boom.csv";
    const fs::path truthFile = dir / "boom.truth.json";
    ASSERT_EQ(magcal("simulate boom-cold --out '" + csv.string() + "' --truth '" +
                         truthFile.string() + "'",
                     dir / "sim.out", dir / "sim.err"),
              0)
        << readAll(dir / "sim.err");
    const fs::path report = dir / "boom.json";
    ASSERT_EQ(magcal("replay '" + csv.string() + "' --model sym --methods nlls --json '" +
                         report.string() + "' --no-progress",
                     dir / "replay.out", dir / "replay.err"),
              0)
        << readAll(dir / "replay.err");
    const std::string md = readAll(dir / "replay.out");
    EXPECT_NE(md.find("## Start set"), std::string::npos) << md;
    EXPECT_NE(md.find("Path: **bootstrap**"), std::string::npos) << md;

    const json j = json::parse(readAll(report));
    const json truth = json::parse(readAll(truthFile));
    const json& st = j.at("start");
    EXPECT_EQ(st.at("path"), "bootstrap");
    EXPECT_EQ(st.at("start_set"), "identity");
    const auto rows = st.at("rows_checked").get<std::uint64_t>();
    const auto byStart = st.at("rejected_by_start_set").get<std::uint64_t>();
    const auto byScreen = st.at("rejected_by_screen_set").get<std::uint64_t>();
    // What the paper's rule against the identity does to this sensor, and what is left.
    EXPECT_GT(byStart, rows / 2) << "the identity must not explain boom-cold";
    EXPECT_LT(byScreen, rows / 100);
    EXPECT_EQ(j.at("rejects").at("REFERENCE_MISMATCH").get<std::uint64_t>(), byScreen);
    EXPECT_EQ(st.at("bootstrap").at("first_set").at("offset_nT").size(), 3U);

    // The nlls fit against the truth, every parameter within 4 sigma.
    const json* nlls = nullptr;
    for (const auto& s : j.at("sets")) {
        if (s.at("name") == "nlls") {
            nlls = &s;
        }
    }
    ASSERT_NE(nlls, nullptr) << j.dump(1);
    const auto& m = nlls->at("params").at("matrix");
    const auto& sm = nlls->at("sigma").at("matrix");
    const auto& tm = truth.at("params").at("matrix");
    for (int i = 0; i < 9; ++i) {
        const double err = m[i].get<double>() - tm[i].get<double>();
        EXPECT_LE(std::abs(err), 4.0 * sm[i].get<double>())
            << "M[" << i << "] " << m[i] << " truth " << tm[i] << " sigma " << sm[i];
    }
    const auto& o = nlls->at("params").at("offset_nT");
    const auto& so = nlls->at("sigma").at("offset_nT");
    const auto& to = truth.at("params").at("offset_nT");
    for (int i = 0; i < 3; ++i) {
        const double err = o[i].get<double>() - to[i].get<double>();
        EXPECT_LE(std::abs(err), 4.0 * so[i].get<double>())
            << "o[" << i << "] " << o[i] << " truth " << to[i] << " sigma " << so[i];
    }
    const double floorEmp = j.at("floor_empirical_nT").get<double>();
    const double testRms = nlls->at("metrics").at("test").at("rms_nT").get<double>();
    EXPECT_LE(testRms, 1.10 * floorEmp) << "test rms " << testRms << ", floor " << floorEmp;

    // The rows the truth set would accept, on the same file through the library (the command's
    // result is the same: the accepted counts agree).
    replay::ReplayOptions opts;
    opts.file = csv;
    opts.model = "sym";
    opts.methods = "nlls";
    auto r = replay::runPipeline(opts);
    ASSERT_TRUE(r) << r.error().message;
    EXPECT_EQ(r->accepted, j.at("input").at("accepted").get<std::uint64_t>());
    calib::CalibrationParams t;
    for (int a = 0; a < 3; ++a) {
        for (int b = 0; b < 3; ++b) {
            t.matrix(a, b) = tm[3 * a + b].get<double>();
        }
        t.offset_nT(a) = to[a].get<double>();
    }
    const std::vector<bool> ok = truthAccepts(*r, t);
    std::size_t truthN = 0, both = 0;
    for (std::size_t i = 0; i < ok.size(); ++i) {
        if (ok[i]) {
            ++truthN;
            both += r->data[i].reason == 0 ? 1U : 0U;
        }
    }
    ASSERT_GT(truthN, 1000U);
    const double share = static_cast<double>(both) / static_cast<double>(truthN);
    EXPECT_GE(share, 0.95) << both << " of " << truthN;
    std::printf(
        "boom-cold replay: %llu rows checked, identity rejects %llu (%.1f %%); accepted %llu; "
        "%.2f %% of the %zu rows the truth accepts; test rms %.1f nT, empirical floor %.1f nT "
        "(%.3f)\n",
        static_cast<unsigned long long>(rows), static_cast<unsigned long long>(byStart),
        100.0 * static_cast<double>(byStart) / static_cast<double>(rows),
        static_cast<unsigned long long>(r->accepted), 100.0 * share, truthN, testRms, floorEmp,
        testRms / floorEmp);
}

/// A boom-cold or tumbling-leo file of `rows` rows (lib/sim, the columns magcal simulate
/// writes), with `edit` applied to the mag_x..z of each data line.
fs::path simulated(const fs::path& dir, const std::string& scenario, std::uint64_t rows,
                   void (*edit)(std::vector<std::string>& cells, std::size_t magX,
                                std::size_t k) = nullptr) {
    auto sc = replay_test::loadScenario(scenario);
    EXPECT_TRUE(sc) << (sc ? "" : sc.error().message);
    const fs::path csv = dir / (scenario + ".csv");
    auto w = replay_test::writeSimCsv(*sc, csv, rows);
    EXPECT_TRUE(w) << (w ? "" : w.error().message);
    if (edit == nullptr) {
        return csv;
    }
    std::ifstream in(csv);
    std::string header, line;
    std::getline(in, header);
    std::vector<std::string> names;
    {
        std::stringstream hs(header);
        std::string c;
        while (std::getline(hs, c, ',')) {
            names.push_back(c);
        }
    }
    std::size_t magX = 0;
    while (magX < names.size() && names[magX] != "mag_x") {
        ++magX;
    }
    EXPECT_LT(magX + 2, names.size()) << header;
    std::ostringstream outText;
    outText << header << '\n';
    for (std::size_t k = 0; std::getline(in, line); ++k) {
        std::vector<std::string> cells;
        std::stringstream ls(line);
        std::string c;
        while (std::getline(ls, c, ',')) {
            cells.push_back(c);
        }
        edit(cells, magX, k);
        for (std::size_t i = 0; i < cells.size(); ++i) {
            outText << (i ? "," : "") << cells[i];
        }
        outText << '\n';
    }
    in.close();
    std::ofstream(csv) << outText.str();
    return csv;
}

TEST(ReplayColdStart, TheStartSetPathWhenTheIdentityExplainsTheData) {
    if (!haveModels()) {
        GTEST_SKIP() << "data/wmm model files are missing";
    }
    const fs::path dir = workDir();
    replay::ReplayOptions o;
    o.file = simulated(dir, "tumbling-leo", 3000);  // offsets of 1-3 µT: the identity explains
    o.methods = "nlls";
    o.model = "sym";
    auto r = replay::runPipeline(o);
    ASSERT_TRUE(r) << r.error().message;
    EXPECT_EQ(r->start.path, calib::StartPath::START_SET);
    EXPECT_EQ(r->start.startSet, "identity");
    EXPECT_LT(r->start.rejectedByStartSet, r->start.rows / 2);
    EXPECT_EQ(r->start.rejectedByScreenSet, r->start.rejectedByStartSet);
    for (const auto& s : r->sets) {
        EXPECT_NE(s.name, "bootstrap") << "no first set on the start-set path";
    }
    const std::string md = replay::markdownReport(*r);
    EXPECT_NE(md.find("Path: **start-set**"), std::string::npos) << md;
    const json j = json::parse(replay::jsonReport(*r));
    EXPECT_EQ(j.at("start").at("path"), "start-set");
    EXPECT_FALSE(j.at("start").contains("bootstrap"));
}

TEST(ReplayColdStart, TooFewRowsIsAnErrorNamingBothCounts) {
    if (!haveModels()) {
        GTEST_SKIP() << "data/wmm model files are missing";
    }
    const fs::path dir = workDir();
    replay::ReplayOptions o;
    o.file = simulated(dir, "boom-cold", 40);
    o.methods = "nlls";
    o.model = "sym";
    auto r = replay::runPipeline(o);
    ASSERT_FALSE(r) << "a silent fit on 40 rows of a 9-parameter model";
    const std::string& msg = r.error().message;
    EXPECT_NE(msg.find(o.file.string()), std::string::npos) << msg;
    EXPECT_NE(msg.find("cold start"), std::string::npos) << msg;
    EXPECT_NE(msg.find("needs at least 90"), std::string::npos) << msg;
}

TEST(ReplayColdStart, NoAttitudeVariationIsAnErrorNamingTheSpreads) {
    if (!haveModels()) {
        GTEST_SKIP() << "data/wmm model files are missing";
    }
    const fs::path dir = workDir();
    replay::ReplayOptions o;
    // The raw field along one fixed direction (a sensor that never rotates relative to the
    // field), its magnitude following the row index; offsets of boom-cold size.
    o.file = simulated(dir, "boom-cold", 600,
                       [](std::vector<std::string>& c, std::size_t x, std::size_t k) {
                           const double s = 30000.0 + 20.0 * static_cast<double>(k % 500);
                           c[x] = std::to_string(28500.0 + 0.6 * s);
                           c[x + 1] = std::to_string(-35200.0 + 0.64 * s);
                           c[x + 2] = std::to_string(21800.0 + 0.48 * s);
                       });
    o.methods = "nlls";
    auto r = replay::runPipeline(o);
    ASSERT_FALSE(r);
    EXPECT_NE(r.error().message.find("no attitude variation"), std::string::npos)
        << r.error().message;
    EXPECT_NE(r.error().message.find("principal spreads"), std::string::npos) << r.error().message;
}

TEST(ReplayColdStart, EveryRowBeyondAPhysicalLimitIsAnErrorNamingTheReasons) {
    if (!haveModels()) {
        GTEST_SKIP() << "data/wmm model files are missing";
    }
    const fs::path dir = workDir();
    replay::ReplayOptions o;
    o.file = simulated(dir, "boom-cold", 300,
                       [](std::vector<std::string>& c, std::size_t x, std::size_t) {
                           c[x] = "900000";  // beyond the RM3100's ±800 µT: saturated
                       });
    o.methods = "nlls";
    auto r = replay::runPipeline(o);
    ASSERT_FALSE(r);
    EXPECT_NE(r.error().message.find("no row passed the physical checks"), std::string::npos)
        << r.error().message;
    EXPECT_NE(r.error().message.find("SATURATED 300"), std::string::npos) << r.error().message;
}

// The README's "Reproduce the paper" run, as printed there: `magcal simulate brmm-like` (its
// full length), then the replay with the existing set undone and the paper's date split. What
// the README claims is asserted: every method cuts the test mean |error| against the existing set
// by at least 98 %, and every NLLS parameter (paper form g, b) is within 4 sigma of the truth.
TEST(ReplayPaper, TheReadmeRunCutsTheErrorNinetyEightPercentAndNllsIsWithinFourSigma) {
    if (!haveModels()) {
        GTEST_SKIP() << "data/wmm model files are missing";
    }
    const fs::path dir = workDir();
    const fs::path csv = dir / "brmm-like.csv";
    const fs::path truthFile = dir / "brmm-like.truth.json";
    ASSERT_EQ(magcal("simulate brmm-like --out '" + csv.string() + "' --truth '" +
                         truthFile.string() + "'",
                     dir / "sim.out", dir / "sim.err"),
              0)
        << readAll(dir / "sim.err");
    const fs::path report = dir / "out.json";
    ASSERT_EQ(magcal("replay '" + csv.string() +
                         "' --uncalibrate 'g=0.84,0.79,0.81;b=35766.7,-5601.3,1037.5' "
                         "--split date:2026-06-03 --methods sgd-b25s0,sgd-b1sb,nlls "
                         "--compare 'paper-b25s0=g=0.8064,0.8950,0.8759;b=34282.7,-6004.3,-599.3' "
                         "--json '" +
                         report.string() + "' --no-progress",
                     dir / "replay.out", dir / "replay.err"),
              0)
        << readAll(dir / "replay.err");
    const json j = json::parse(readAll(report));
    const json truth = json::parse(readAll(truthFile));
    EXPECT_EQ(j.at("start").at("path"), "start-set") << "the existing set explains the data";
    auto set = [&](const std::string& name) -> const json& {
        for (const auto& s : j.at("sets")) {
            if (s.at("name") == name) {
                return s;
            }
        }
        ADD_FAILURE() << "no set " << name;
        return j;
    };
    const double existing = set("existing").at("metrics").at("test").at("mean_abs_nT");
    ASSERT_GT(existing, 1000.0);
    for (const char* m : {"sgd-b25s0", "sgd-b1sb", "nlls"}) {
        const double fit = set(m).at("metrics").at("test").at("mean_abs_nT");
        EXPECT_LE(fit, 0.02 * existing) << m << ": " << fit << " nT against " << existing;
    }
    const json& nlls = set("nlls");
    const auto& g = nlls.at("params").at("paper").at("g");
    const auto& b = nlls.at("params").at("paper").at("b_nT");
    const auto& sm = nlls.at("sigma").at("matrix");
    const auto& so = nlls.at("sigma").at("offset_nT");
    const auto& tg = truth.at("params").at("paper").at("g");
    const auto& tb = truth.at("params").at("paper").at("b_nT");
    for (int a = 0; a < 3; ++a) {
        // σ(g_a) = σ(M_aa); σ(b_a) = σ(o_a) (b = −o for a diagonal M).
        EXPECT_LE(std::abs(g[a].get<double>() - tg[a].get<double>()), 4.0 * sm[4 * a].get<double>())
            << "g[" << a << "] " << g[a] << " truth " << tg[a] << " sigma " << sm[4 * a];
        EXPECT_LE(std::abs(b[a].get<double>() - tb[a].get<double>()), 4.0 * so[a].get<double>())
            << "b[" << a << "] " << b[a] << " truth " << tb[a] << " sigma " << so[a];
    }
}

TEST(ReplayReport, UndeterminedParametersPrintAsUndeterminedNotAsANumber) {
    replay::ReplayResult r;
    r.options.model = "diag";
    replay::SetResult s;
    s.name = "twostep";
    s.origin = "fit";
    s.model = calib::ModelSpec{calib::ModelKind::DIAG, 0};
    s.params.matrix(2, 2) = 1.10515;
    s.params.offset_nT(2) = 123.0;
    s.hasSigma = true;
    calib::FitReport f;
    f.names = calib::paramNames(s.model);
    f.sigma = Eigen::VectorXd::Constant(6, 3.0);
    f.sigma(2) = 448708527.7;  // M33
    f.sigma(5) = 4.5e13;       // o_z
    f.observability.undetermined = {false, false, true, false, false, true};
    f.observability.undeterminedParameters = {"M33", "o_z"};
    f.params = s.params;
    s.fit = f;
    r.sets.push_back(s);
    const std::string md = replay::markdownReport(r);
    EXPECT_NE(md.find("| gz | undetermined |"), std::string::npos) << md;
    EXPECT_NE(md.find("| bz (nT) | undetermined |"), std::string::npos) << md;
    EXPECT_EQ(md.find("448708527"), std::string::npos) << md;
    EXPECT_NE(md.find("± 3.0"), std::string::npos) << "determined parameters keep their sigma";
    const json j = json::parse(replay::jsonReport(r));
    EXPECT_EQ(j.at("sets")[0].at("observability").at("undetermined_parameters"),
              (std::vector<std::string>{"M33", "o_z"}));
}

}  // namespace
