// Unit tests of tools/replay: the three splits, the screen's count per reason (including the
// second, fitted-set pass), the JSON keys of interfaces.md, atomic output on failure, and the
// progress line (rows/s, ETA) on a terminal but not on a pipe.
#include <fcntl.h>
#include <pty.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "../../integration/replay/sim_csv.hpp"
#include "replay/replay.hpp"

namespace {

namespace fs = std::filesystem;
using namespace magcal;

fs::path workDir() {
    const fs::path d = fs::path(MAGCAL_BINARY_DIR) / "test-work" / "replay-unit";
    fs::create_directories(d);
    return d;
}

bool haveModels() {
    return fs::exists(replay_test::sourceDir() / "data/wmm/wmm2025.wmm");
}

/// A simulated file of `name` (orbits at interval_s), one per test case (ctest runs cases as
/// parallel processes).
fs::path simCsv(const std::string& name, double orbits, double interval_s,
                std::uint64_t maxRows = 0) {
    auto sc = replay_test::loadScenario(name);
    EXPECT_TRUE(sc) << (sc ? "" : sc.error().message);
    sc->orbits = orbits;
    sc->duration_s = 0.0;
    sc->sampleInterval_s = interval_s;
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    const fs::path f = workDir() / (name + "." + info->name() + ".csv");
    auto r = replay_test::writeSimCsv(*sc, f, maxRows);
    EXPECT_TRUE(r) << (r ? "" : r.error().message);
    return f;
}

std::vector<std::string> readLines(const fs::path& f) {
    std::ifstream in(f);
    std::vector<std::string> out;
    for (std::string l; std::getline(in, l);) {
        out.push_back(l);
    }
    return out;
}

void writeLines(const fs::path& f, const std::vector<std::string>& lines) {
    std::ofstream out(f);
    for (const auto& l : lines) {
        out << l << '\n';
    }
}

/// Replaces field `col` (0-based) of a CSV line.
std::string setField(const std::string& line, std::size_t col, const std::string& v) {
    std::vector<std::string> f;
    std::stringstream ss(line);
    for (std::string x; std::getline(ss, x, ',');) {
        f.push_back(x);
    }
    f.at(col) = v;
    std::string out;
    for (std::size_t i = 0; i < f.size(); ++i) {
        out += (i ? "," : "") + f[i];
    }
    return out;
}

TEST(ReplaySplit, RandomSharesDateBoundaryAndWholeOrbits) {
    if (!haveModels()) {
        GTEST_SKIP() << "data/wmm model files are missing";
    }
    const fs::path f = simCsv("tumbling-leo", 20.0, 60.0);  // ~31 h: two calendar days
    replay::ReplayOptions o;
    o.file = f;
    o.methods = "nlls";
    o.residualScreen = false;
    o.split = "random:0.6,0.2,0.2,seed=3";
    auto r = replay::runPipeline(o);
    ASSERT_TRUE(r) << r.error().message;
    const double n = static_cast<double>(r->accepted);
    EXPECT_NEAR(static_cast<double>(r->train().size()), 0.6 * n, 1.0);
    EXPECT_NEAR(static_cast<double>(r->val().size()), 0.2 * n, 1.0);
    EXPECT_EQ(r->train().size() + r->val().size() + r->test().size(), r->accepted);
    // every split in time order, and no sample in two splits
    std::set<std::size_t> seen(r->trainValRows.begin(), r->trainValRows.end());
    for (std::size_t i : r->testRows) {
        EXPECT_TRUE(seen.insert(i).second) << "row " << i << " in two splits";
    }
    EXPECT_TRUE(
        std::is_sorted(r->test().begin(), r->test().end(),
                       [](const auto& a, const auto& b) { return a.t_unix_s < b.t_unix_s; }));

    // date: train and val before the date, test from it on; val = 10 % of before
    const double mid = r->data.back().t_unix_s;  // its day starts ~24 h into the file
    auto day = time::formatIso8601(mid, 0);
    ASSERT_TRUE(day);
    o.split = "date:" + day->substr(0, 10);
    auto d = replay::runPipeline(o);
    ASSERT_TRUE(d) << d.error().message;
    auto dayStart = time::parseIso8601(day->substr(0, 10) + "T00:00:00Z");
    ASSERT_TRUE(dayStart);
    for (const auto& ob : d->train()) {
        EXPECT_LT(ob.t_unix_s, *dayStart);
    }
    for (const auto& ob : d->test()) {
        EXPECT_GE(ob.t_unix_s, *dayStart);
    }
    if (!d->train().empty()) {
        const double before = static_cast<double>(d->train().size() + d->val().size());
        EXPECT_NEAR(static_cast<double>(d->val().size()), 0.1 * before, 1.0);
    }

    // orbit:1,1,1: whole orbits in time order; later orbits unused
    o.split = "orbit:1,1,1";
    auto ob = replay::runPipeline(o);
    ASSERT_TRUE(ob) << ob.error().message;
    ASSERT_FALSE(ob->train().empty());
    ASSERT_FALSE(ob->val().empty());
    ASSERT_FALSE(ob->test().empty());
    EXPECT_LT(ob->train().back().t_unix_s, ob->val().front().t_unix_s);
    EXPECT_LT(ob->val().back().t_unix_s, ob->test().front().t_unix_s);
    EXPECT_LT(ob->train().size() + ob->val().size() + ob->test().size(), ob->accepted)
        << "20 orbits, 3 used";
    const double period_s = 5700.0;  // ~500 km: each split spans about one orbit
    EXPECT_NEAR(ob->train().back().t_unix_s - ob->train().front().t_unix_s, period_s,
                0.2 * period_s);
}

TEST(ReplayScreen, CountsEveryReasonIncludingTheResidualPass) {
    if (!haveModels()) {
        GTEST_SKIP() << "data/wmm model files are missing";
    }
    const fs::path src = simCsv("tumbling-leo", 2.0, 10.0);
    auto lines = readLines(src);
    ASSERT_GT(lines.size(), 400U);
    ASSERT_EQ(lines[0].substr(0, 30), "t_unix_s,eci_x_m,eci_y_m,eci_z");
    // columns: t, eci x y z, mag x y z, ...
    lines[100] = setField(lines[100], 4, "900000");  // SATURATED (±800 µT)
    lines[200] = setField(setField(setField(lines[200], 1, "0"), 2, "0"), 3, "0");  // no position
    for (int c = 4; c <= 6; ++c) {  // |B| doubled: the 25 % rule
        const double v = std::stod(lines[300].substr(0, 0) + [&] {
            std::stringstream ss(lines[300]);
            std::string x;
            for (int i = 0; i <= c; ++i) {
                std::getline(ss, x, ',');
            }
            return x;
        }());
        lines[300] = setField(lines[300], static_cast<std::size_t>(c), std::to_string(2.0 * v));
    }
    {  // a 5 µT spike on x: inside 25 % and the running screen, caught by the second pass
        std::stringstream ss(lines[350]);
        std::string x;
        for (int i = 0; i <= 4; ++i) {
            std::getline(ss, x, ',');
        }
        lines[350] = setField(lines[350], 4, std::to_string(std::stod(x) + 5000.0));
    }
    const fs::path f = workDir() / "screen.csv";
    writeLines(f, lines);
    replay::ReplayOptions o;
    o.file = f;
    o.model = "sym";
    o.methods = "nlls";
    auto r = replay::runPipeline(o);
    ASSERT_TRUE(r) << r.error().message;
    auto count = [&](calib::RejectReason why) { return r->rejects[static_cast<std::size_t>(why)]; };
    EXPECT_EQ(count(calib::RejectReason::SATURATED), 1U);
    EXPECT_EQ(count(calib::RejectReason::POSITION_MISSING), 1U);
    EXPECT_EQ(count(calib::RejectReason::REFERENCE_MISMATCH), 1U);
    EXPECT_GE(r->residualOutliers, 1U);
    auto reasonOfLine = [&](std::uint64_t line) {
        for (const auto& row : r->data) {
            if (row.line == line) {
                return static_cast<int>(row.reason);
            }
        }
        return -1;
    };
    // lines[k] is file line k + 1
    EXPECT_EQ(reasonOfLine(101), static_cast<int>(calib::RejectReason::SATURATED));
    EXPECT_EQ(reasonOfLine(201), static_cast<int>(calib::RejectReason::POSITION_MISSING));
    EXPECT_EQ(reasonOfLine(301), static_cast<int>(calib::RejectReason::REFERENCE_MISMATCH));
    EXPECT_EQ(reasonOfLine(351), static_cast<int>(replay::RESIDUAL_OUTLIER_REASON));
    std::uint64_t total = r->accepted + r->residualOutliers;
    for (std::size_t i = 1; i < r->rejects.size(); ++i) {
        total += r->rejects[i];
    }
    EXPECT_EQ(total, r->rows);
    // The JSON has a count per reason, the second pass under its own key.
    const auto j = nlohmann::json::parse(replay::jsonReport(*r));
    EXPECT_EQ(j["rejects"]["SATURATED"], 1);
    EXPECT_EQ(j["rejects"]["REFERENCE_MISMATCH"], 1);
    EXPECT_EQ(j["rejects"]["RESIDUAL_OUTLIER"], r->residualOutliers);
    // Without the second pass the spike is accepted.
    o.residualScreen = false;
    auto r2 = replay::runPipeline(o);
    ASSERT_TRUE(r2);
    EXPECT_EQ(r2->residualOutliers, 0U);
    EXPECT_EQ(r2->accepted, r->accepted + r->residualOutliers);
}

TEST(ReplayJson, KeysExactlyAsInterfacesMd) {
    if (!haveModels()) {
        GTEST_SKIP() << "data/wmm model files are missing";
    }
    replay::ReplayOptions o;
    o.file = simCsv("tumbling-leo", 2.0, 20.0);
    o.methods = "nlls,sgd-b25s0";
    auto r = replay::runPipeline(o);
    ASSERT_TRUE(r) << r.error().message;
    const auto j = nlohmann::json::parse(replay::jsonReport(*r));
    for (const char* k : {"input", "rejects", "split", "floor_nT", "sets", "angles_deg"}) {
        EXPECT_TRUE(j.contains(k)) << k;
    }
    for (const char* k : {"file", "rows", "accepted", "model_epochs"}) {
        EXPECT_TRUE(j["input"].contains(k)) << "input." << k;
    }
    EXPECT_TRUE(j["input"]["model_epochs"].is_array());
    for (const char* k : {"kind", "train", "val", "test"}) {
        EXPECT_TRUE(j["split"].contains(k)) << "split." << k;
    }
    EXPECT_EQ(j["split"]["kind"], "random");
    EXPECT_TRUE(j["floor_nT"].is_number());
    ASSERT_TRUE(j["sets"].is_array());
    ASSERT_GE(j["sets"].size(), 3U);
    for (const auto& s : j["sets"]) {
        const std::string name = s["name"];
        for (const char* k :
             {"name", "model", "params", "sigma", "observability", "metrics", "fit"}) {
            EXPECT_TRUE(s.contains(k)) << name << "." << k;
        }
        ASSERT_TRUE(s["params"]["matrix"].is_array());
        EXPECT_EQ(s["params"]["matrix"].size(), 9U);
        EXPECT_EQ(s["params"]["offset_nT"].size(), 3U);
        if (s["model"] == "diag") {
            for (const char* k : {"g", "b_nT", "b_nn_nT"}) {
                EXPECT_EQ(s["params"]["paper"][k].size(), 3U) << name << ".paper." << k;
            }
        }
        EXPECT_TRUE(s["observability"].contains("condition_number"));
        EXPECT_TRUE(s["observability"]["weak_directions"].is_array());
        for (const char* part : {"train", "val", "test"}) {
            for (const char* k : {"n", "mean_abs_nT", "rms_nT", "max_nT"}) {
                EXPECT_TRUE(s["metrics"][part].contains(k)) << name << "." << part << "." << k;
            }
        }
        for (const char* k : {"iterations", "converged", "reason"}) {
            EXPECT_TRUE(s["fit"].contains(k)) << name << ".fit." << k;
        }
        if (name == "nlls") {
            ASSERT_TRUE(s["sigma"].is_object());
            EXPECT_EQ(s["sigma"]["matrix"].size(), 9U);
            EXPECT_EQ(s["sigma"]["offset_nT"].size(), 3U);
        }
        if (name == "default") {
            EXPECT_TRUE(s["sigma"].is_null());
        }
    }
    ASSERT_TRUE(j["angles_deg"].is_object());
    ASSERT_TRUE(j["angles_deg"].contains("default vs nlls"));
    for (const char* k : {"mean", "max", "std"}) {
        EXPECT_TRUE(j["angles_deg"]["default vs nlls"][k].is_number()) << k;
    }
}

TEST(ReplayOutput, NothingHalfWrittenOnFailure) {
    // writeFileAtomic onto a directory: the rename fails, the directory is untouched and no
    // temporary file is left.
    const fs::path dir = workDir() / "atomic";
    fs::remove_all(dir);
    fs::create_directories(dir / "target.json");
    auto w = replay::writeFileAtomic(dir / "target.json", "{}");
    ASSERT_FALSE(w);
    EXPECT_NE(w.error().message.find("target.json"), std::string::npos);
    EXPECT_TRUE(fs::is_directory(dir / "target.json"));
    std::size_t entries = 0;
    for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) {
        ++entries;
    }
    EXPECT_EQ(entries, 1U) << "a temporary file was left";
    // A successful write replaces the file whole.
    ASSERT_TRUE(replay::writeFileAtomic(dir / "ok.json", "{\"a\": 1}"));
    EXPECT_EQ(readLines(dir / "ok.json").at(0), "{\"a\": 1}");

    if (!haveModels()) {
        GTEST_SKIP() << "data/wmm model files are missing (rest of the test)";
    }
    // A replay that fails on its input writes neither the JSON nor the plots directory.
    auto lines = readLines(simCsv("tumbling-leo", 1.0, 20.0));
    lines.at(50) = lines.at(50).substr(0, lines.at(50).size() / 2);  // truncated row
    const fs::path bad = dir / "bad.csv";
    writeLines(bad, lines);
    replay::ReplayOptions o;
    o.file = bad;
    o.strict = true;
    o.methods = "nlls";
    o.json = dir / "out.json";
    o.plots = dir / "plots";
    std::FILE* out = std::tmpfile();
    std::FILE* err = std::tmpfile();
    EXPECT_EQ(replay::runReplay(o, out, err), 1);
    std::rewind(err);
    char buf[512] = {};
    const std::size_t got = std::fread(buf, 1, sizeof buf - 1, err);
    EXPECT_NE(std::string(buf, got).find("bad.csv:51:"), std::string::npos) << buf;
    EXPECT_EQ(std::ftell(out), 0L) << "no report on stdout";
    std::fclose(out);
    std::fclose(err);
    EXPECT_FALSE(fs::exists(o.json));
    EXPECT_FALSE(fs::exists(o.plots));
    for (const auto& e : fs::directory_iterator(dir)) {
        EXPECT_EQ(e.path().string().find(".tmp."), std::string::npos) << e.path();
    }
}

/// Runs `magcal replay FILE --methods nlls` with stderr on a pseudo-terminal (tty = true) or
/// on a pipe, and returns what it wrote there.
std::string replayStderr(const fs::path& csv, bool tty, int& status) {
    const std::string cli = MAGCAL_CLI;
    const std::string file = csv.string();
    int fd = -1;
    pid_t pid = -1;
    int pipeFd[2] = {-1, -1};
    if (tty) {
        pid = forkpty(&fd, nullptr, nullptr, nullptr);
    } else {
        if (::pipe(pipeFd) != 0) {
            return "pipe failed";
        }
        pid = fork();
        fd = pipeFd[0];
    }
    if (pid == 0) {
        if (!tty) {
            ::dup2(pipeFd[1], STDERR_FILENO);
            ::close(pipeFd[0]);
            ::close(pipeFd[1]);
        }
        const int devnull = ::open("/dev/null", O_WRONLY);
        ::dup2(devnull, STDOUT_FILENO);
        ::execl(cli.c_str(), cli.c_str(), "replay", file.c_str(), "--methods", "nlls",
                static_cast<char*>(nullptr));
        _exit(127);
    }
    if (!tty) {
        ::close(pipeFd[1]);
    }
    std::string text;
    char buf[4096];
    for (;;) {
        const ssize_t n = ::read(fd, buf, sizeof buf);
        if (n <= 0) {
            break;  // EOF, or EIO on the pty master once the child has exited
        }
        text.append(buf, static_cast<std::size_t>(n));
    }
    ::close(fd);
    ::waitpid(pid, &status, 0);
    return text;
}

TEST(ReplayProgress, RowsPerSecondAndEtaOnATerminalQuietOnAPipe) {
    if (!haveModels()) {
        GTEST_SKIP() << "data/wmm model files are missing";
    }
    // 30000 rows: four 8192-row blocks, so the progress callback runs more than once.
    const fs::path csv = simCsv("tumbling-leo", 6.0, 1.0, 30000);
    int status = -1;
    const std::string onTty = replayStderr(csv, true, status);
    ASSERT_TRUE(WIFEXITED(status)) << onTty;
    EXPECT_EQ(WEXITSTATUS(status), 0) << onTty;
    EXPECT_NE(onTty.find("rows/s"), std::string::npos) << onTty;
    EXPECT_NE(onTty.find("ETA"), std::string::npos) << onTty;
    EXPECT_NE(onTty.find('\r'), std::string::npos) << "progress rewrites one line";
    const std::string onPipe = replayStderr(csv, false, status);
    ASSERT_TRUE(WIFEXITED(status));
    EXPECT_EQ(WEXITSTATUS(status), 0) << onPipe;
    EXPECT_EQ(onPipe.find("rows/s"), std::string::npos) << onPipe;
    EXPECT_EQ(onPipe.find("ETA"), std::string::npos) << onPipe;
}

}  // namespace
