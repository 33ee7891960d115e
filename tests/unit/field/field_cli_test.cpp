/// @file field_cli_test.cpp
/// @brief `magcal field` run as a subprocess: JSON keys and values, error messages and exit
/// codes (bad time, 900 km, usage), the CSV stream, import-cof and the model search order.

#include <gtest/gtest.h>

#include <sys/wait.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "field_test_support.hpp"

namespace magcal::field {
namespace {

struct CliRun {
    int status{-1};
    std::string out;
    std::string err;
};

/// Runs `magcal ARGS` through the shell, capturing stdout and stderr.
CliRun magcal(const std::string& args, const std::string& envPrefix = "") {
    const auto dir = test::freshDir("cli");
    const auto errFile = dir / "stderr.txt";
    const std::string cmd =
        envPrefix + " '" MAGCAL_CLI "' " + args + " 2>'" + errFile.string() + "'";
    CliRun r;
    std::FILE* p = ::popen(cmd.c_str(), "r");
    if (p == nullptr) {
        return r;
    }
    char buf[4096];
    std::size_t n = 0;
    while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) {
        r.out.append(buf, n);
    }
    const int raw = ::pclose(p);
    r.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
    r.err = test::readFile(errFile);
    return r;
}

TEST(FieldCli, JsonHasExactlyTheInterfaceKeysAndNoaaValues) {
    // WMM2025 report table: 2025.0, h = 0, (80, 0): X 6521.6, Y 145.9, Z 54791.5, F 55178.5.
    const CliRun r =
        magcal("field --time 2025-01-01T00:00:00Z --frame geodetic --pos 80,0,0 --json");
    ASSERT_EQ(r.status, 0) << r.err;
    const auto j = nlohmann::json::parse(r.out);
    for (const char* key : {"model", "lat_deg", "lon_deg", "alt_m", "north_nT", "east_nT",
                            "down_nT", "H_nT", "F_nT", "I_deg", "D_deg"}) {
        EXPECT_TRUE(j.contains(key)) << key;
    }
    EXPECT_EQ(j["model"], "wmm2025");
    EXPECT_DOUBLE_EQ(j["lat_deg"].get<double>(), 80.0);
    EXPECT_NEAR(j["north_nT"].get<double>(), 6521.6, 0.1);
    EXPECT_NEAR(j["east_nT"].get<double>(), 145.9, 0.1);
    EXPECT_NEAR(j["down_nT"].get<double>(), 54791.5, 0.1);
    EXPECT_NEAR(j["H_nT"].get<double>(), 6523.2, 0.1);
    EXPECT_NEAR(j["F_nT"].get<double>(), 55178.5, 0.1);
    EXPECT_NEAR(j["I_deg"].get<double>(), 83.21, 0.01);
    EXPECT_NEAR(j["D_deg"].get<double>(), 1.28, 0.01);
    EXPECT_TRUE(j["warnings"].empty());
}

TEST(FieldCli, AutoModelFollowsTheDateAndUnixTimeWorks) {
    // 2018-06-01 → wmm2015v2; @1797206400 (2026-12-14) → wmm2025.
    CliRun r =
        magcal("field --time 2018-06-01T12:00:00Z --frame geodetic --pos 10,20,500000 --json");
    ASSERT_EQ(r.status, 0) << r.err;
    EXPECT_EQ(nlohmann::json::parse(r.out)["model"], "wmm2015v2");
    r = magcal("field --time @1797206400 --frame geodetic --pos 10,20,500000 --json");
    ASSERT_EQ(r.status, 0) << r.err;
    EXPECT_EQ(nlohmann::json::parse(r.out)["model"], "wmm2025");
}

TEST(FieldCli, CartesianFramesGiveTheSameFieldAsTheirGeodeticPoint) {
    // An ITRS point on the equator at 400 km: lat 0, lon 0, h 400 km.
    const CliRun itrs =
        magcal("field --time 2026-12-14T00:00:00Z --frame itrs --pos 6778137,0,0 --json");
    ASSERT_EQ(itrs.status, 0) << itrs.err;
    const auto a = nlohmann::json::parse(itrs.out);
    EXPECT_NEAR(a["lat_deg"].get<double>(), 0.0, 1e-9);
    EXPECT_NEAR(a["lon_deg"].get<double>(), 0.0, 1e-9);
    EXPECT_NEAR(a["alt_m"].get<double>(), 400000.0, 1e-3);
    const CliRun geo =
        magcal("field --time 2026-12-14T00:00:00Z --frame geodetic --pos 0,0,400000 --json");
    ASSERT_EQ(geo.status, 0) << geo.err;
    EXPECT_NEAR(a["F_nT"].get<double>(), nlohmann::json::parse(geo.out)["F_nT"].get<double>(),
                1e-6);
    // GCRS and TEME reach a valid geodetic point at the same radius.
    for (const char* frame : {"gcrs", "teme"}) {
        const CliRun r = magcal(std::string("field --time 2026-12-14T00:00:00Z --frame ") + frame +
                                " --pos 6778137,0,0 --json");
        ASSERT_EQ(r.status, 0) << frame << ": " << r.err;
        const auto j = nlohmann::json::parse(r.out);
        EXPECT_NEAR(j["alt_m"].get<double>(), 400000.0, 30000.0) << frame;
        EXPECT_GT(j["F_nT"].get<double>(), 20000.0) << frame;
    }
}

TEST(FieldCli, BadTimeIsExitOneNamingTheText) {
    const CliRun r =
        magcal("field --time 2026-13-40T00:00:00Z --frame geodetic --pos 45,-100,400000");
    EXPECT_EQ(r.status, 1);
    EXPECT_NE(r.err.find("2026-13-40T00:00:00Z"), std::string::npos) << r.err;
    EXPECT_TRUE(r.out.empty());
}

TEST(FieldCli, HeightOf900KmIsExitOneNamingTheValueAndTheLimit) {
    const CliRun r =
        magcal("field --time 2026-12-14T00:00:00Z --frame geodetic --pos 45,-100,900000");
    EXPECT_EQ(r.status, 1);
    EXPECT_NE(r.err.find("900000 m"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("850000"), std::string::npos) << r.err;
    // Allowed explicitly, it is evaluated and flagged.
    const CliRun x = magcal(
        "field --time 2026-12-14T00:00:00Z --frame geodetic --pos 45,-100,900000 --json "
        "--allow-extrapolation");
    ASSERT_EQ(x.status, 0) << x.err;
    EXPECT_EQ(nlohmann::json::parse(x.out)["warnings"][0], "height_extrapolated");
}

TEST(FieldCli, OtherBadInputIsExitOneAndUsageIsExitTwo) {
    EXPECT_EQ(magcal("field --time 2026-12-14T00:00:00Z --frame geodetic --pos 45,inf,0").status,
              1);
    EXPECT_EQ(magcal("field --time 2026-12-14T00:00:00Z --frame geodetic --pos 45,1").status, 1);
    EXPECT_EQ(magcal("field --time 2026-12-14T00:00:00Z --frame mars --pos 45,1,0").status, 1);
    EXPECT_EQ(magcal("field --time 2010-01-01T00:00:00Z --frame geodetic --pos 45,1,0").status, 1)
        << "before every automatic model";
    EXPECT_EQ(magcal("field --time 2026-12-14T00:00:00Z --frame geodetic --pos 91,1,0").status, 1);
    EXPECT_EQ(magcal("field --time 2026-12-14T00:00:00Z --pos 45,1,0").status, 2) << "no --frame";
    EXPECT_EQ(magcal("field --no-such-flag").status, 2);
    const CliRun help = magcal("field --help");
    EXPECT_EQ(help.status, 0);
    for (const char* s : {"--time", "--frame", "--pos", "--model", "--json", "--csv", "--model-dir",
                          "import-cof", "nT", "alt_m"}) {
        EXPECT_NE(help.out.find(s), std::string::npos) << s;
    }
}

TEST(FieldCli, CsvStreamAppendsFieldColumnsAndNamesBadLines) {
    const auto dir = test::freshDir("csv");
    test::writeFile(dir / "in.csv",
                    "t_unix_s,lat_deg,lon_deg,alt_m,mag_x\n"
                    "1735689600,80,0,0,1\n"       // 2025-01-01: the NOAA point
                    "1735689600,80,0,900000,2\n"  // outside the height range
                    "oops,80,0,0,3\n");           // malformed
    const CliRun r = magcal("field --csv '" + (dir / "in.csv").string() + "'");
    ASSERT_EQ(r.status, 0) << r.err;
    const auto lines = [&] {
        std::vector<std::string> v;
        std::size_t s = 0;
        while (s < r.out.size()) {
            const auto e = r.out.find('\n', s);
            v.push_back(r.out.substr(s, e - s));
            s = e == std::string::npos ? r.out.size() : e + 1;
        }
        return v;
    }();
    ASSERT_EQ(lines.size(), 3U) << r.out;
    EXPECT_EQ(lines[0].rfind("t_unix_s,lat_deg,lon_deg,alt_m,mag_x,ref_model,", 0), 0U);
    const auto cols = test::splitCsv(lines[0]);
    const auto row = test::splitCsv(lines[1]);
    ASSERT_EQ(row.size(), cols.size());
    std::map<std::string, std::string> m;
    for (std::size_t i = 0; i < cols.size(); ++i) {
        m[cols[i]] = row[i];
    }
    EXPECT_EQ(m["ref_model"], "wmm2025");
    EXPECT_NEAR(std::stod(m["ref_north_nT"]), 6521.6, 0.1);
    EXPECT_NEAR(std::stod(m["ref_F_nT"]), 55178.5, 0.1);
    EXPECT_EQ(m["ref_status"], "OK");
    EXPECT_EQ(m["mag_x"], "1") << "input columns are carried through";
    EXPECT_NE(lines[2].find("HEIGHT_ABOVE_MODEL"), std::string::npos) << lines[2];
    EXPECT_NE(r.err.find("in.csv:3:"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("in.csv:4:"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("oops"), std::string::npos) << r.err;
    // --strict makes the first problem fatal, naming the line.
    const CliRun strict = magcal("field --strict --csv '" + (dir / "in.csv").string() + "'");
    EXPECT_EQ(strict.status, 1);
    EXPECT_NE(strict.err.find("in.csv:3:"), std::string::npos) << strict.err;
}

TEST(FieldCli, CsvFromStdinWithIsoTimesAndEciPositions) {
    const auto dir = test::freshDir("stdin");
    test::writeFile(dir / "eci.csv",
                    "time_utc,eci_x_m,eci_y_m,eci_z_m\n"
                    "2026-12-14T00:00:00Z,6778137,0,0\n"
                    "2026-12-14T00:01:00.5Z,0,6778137,0\n");
    const CliRun r = magcal("field --csv - < '" + (dir / "eci.csv").string() + "'");
    ASSERT_EQ(r.status, 0) << r.err;
    EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 3) << r.out;
    std::size_t okRows = 0;
    for (auto p = r.out.find(",OK\n"); p != std::string::npos; p = r.out.find(",OK\n", p + 1)) {
        ++okRows;
    }
    EXPECT_EQ(okRows, 2U) << r.out;
}

TEST(FieldCli, ImportCofWritesFilesIdenticalToTheShippedOnesAndTheyAreFound) {
    const auto dir = test::freshDir("import");
    const CliRun r = magcal("field import-cof '" + (test::dataDir() / "WMM2025.COF").string() +
                            "' --out '" + dir.string() + "'");
    ASSERT_EQ(r.status, 0) << r.err;
    EXPECT_EQ(test::readFile(dir / "wmm2025.wmm.cof"),
              test::readFile(test::dataDir() / "wmm2025.wmm.cof"));
    // A second import refuses to overwrite without --force.
    const CliRun again = magcal("field import-cof '" + (test::dataDir() / "WMM2025.COF").string() +
                                "' --out '" + dir.string() + "'");
    EXPECT_EQ(again.status, 1);
    EXPECT_NE(again.err.find("--force"), std::string::npos) << again.err;
    // Under another name, found through --model-dir and through GEOGRAPHICLIB_MAGNETIC_PATH.
    ASSERT_EQ(magcal("field import-cof '" + (test::dataDir() / "WMM2025.COF").string() +
                     "' --out '" + dir.string() + "' --name mywmm")
                  .status,
              0);
    const std::string point = " --time 2026-01-01T00:00:00Z --frame geodetic --pos 10,20,0 --json";
    const CliRun viaFlag = magcal("field --model mywmm --model-dir '" + dir.string() + "'" + point);
    ASSERT_EQ(viaFlag.status, 0) << viaFlag.err;
    EXPECT_EQ(nlohmann::json::parse(viaFlag.out)["model"], "mywmm");
    const CliRun viaEnv =
        magcal("field --model mywmm" + point, "GEOGRAPHICLIB_MAGNETIC_PATH='" + dir.string() + "'");
    ASSERT_EQ(viaEnv.status, 0) << viaEnv.err;
    const CliRun shipped = magcal("field --model wmm2025" + point);
    ASSERT_EQ(shipped.status, 0);
    EXPECT_EQ(nlohmann::json::parse(viaEnv.out)["F_nT"],
              nlohmann::json::parse(shipped.out)["F_nT"]);
    const CliRun missing = magcal("field --model mywmm" + point);
    EXPECT_EQ(missing.status, 1);
    EXPECT_NE(missing.err.find("mywmm.wmm"), std::string::npos) << missing.err;
    // A broken input file names the file and line.
    test::writeFile(dir / "BAD.COF",
                    "    2025.0            WMM-2025        11/13/2024\n  1  0  x\n");
    const CliRun bad = magcal("field import-cof '" + (dir / "BAD.COF").string() + "' --out '" +
                              dir.string() + "'");
    EXPECT_EQ(bad.status, 1);
    EXPECT_NE(bad.err.find("BAD.COF:2:"), std::string::npos) << bad.err;
}

}  // namespace
}  // namespace magcal::field
