/// @file findings_test.cpp
/// @brief Every CLI finding of the outside probe (and of these fuzzers) that needs the real
/// program: `magcal` run as a subprocess on the reproducer, asserting a clear error (naming the
/// file, line, field or limit), a non-zero exit and no crash, hang or "internal error". The
/// parser-level reproducers are also inputs in regressions/ (replayed by fuzz_regression_*).

#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

namespace {

namespace fs = std::filesystem;

struct CliRun {
    int status{-1};  ///< exit status; -1 when killed by a signal
    std::string out;
    std::string err;
    double seconds{0.0};
};

class Findings : public ::testing::Test {
protected:
    void SetUp() override {
        m_dir = fs::temp_directory_path() /
                ("magcal-findings-" + std::to_string(::getpid()) + "-" +
                 ::testing::UnitTest::GetInstance()->current_test_info()->name());
        fs::remove_all(m_dir);
        fs::create_directories(m_dir);
    }
    void TearDown() override {
        std::error_code ec;
        fs::remove_all(m_dir, ec);
    }

    fs::path file(const std::string& name, const std::string& text) const {
        const fs::path p = m_dir / name;
        std::ofstream(p, std::ios::binary) << text;
        return p;
    }

    /// Runs `magcal ARGS` (a `timeout` bounds a hang), capturing stdout and stderr.
    CliRun magcal(const std::string& args) const {
        const fs::path errFile = m_dir / "stderr.txt";
        const std::string cmd =
            "timeout -s KILL 60 '" MAGCAL_CLI "' " + args + " 2>'" + errFile.string() + "'";
        CliRun r;
        const auto start = std::chrono::steady_clock::now();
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
        r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        r.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
        std::ifstream in(errFile);
        r.err.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
        return r;
    }

    /// A refusal: exit 1 (bad input), the message contains `needle`, no crash or internal error.
    static void expectRefused(const CliRun& r, const std::string& needle) {
        EXPECT_EQ(r.status, 1) << r.err;
        EXPECT_NE(r.err.find(needle), std::string::npos)
            << "expected '" << needle << "' in: " << r.err;
        EXPECT_EQ(r.err.find("internal error"), std::string::npos) << r.err;
    }

    std::string path(const fs::path& p) const { return "'" + p.string() + "'"; }

    /// A telemetry CSV from the simulator (one orbit of nadir-leo, 2026-03-01).
    fs::path simulatedCsv() const {
        const fs::path csv = m_dir / "sim.csv";
        const CliRun r = magcal("simulate nadir-leo --orbits 1 --out " + path(csv));
        EXPECT_EQ(r.status, 0) << r.err;
        return csv;
    }

    fs::path m_dir;
};

const std::string GOOD_SET =
    R"({"model": "diag", "matrix": [1,0,0,0,1,0,0,0,1], "offset_S_nT": [0,0,0]})";

// ---- magcal command load: the JSON it reads ------------------------------------------------

TEST_F(Findings, DeeplyNestedMatrixIsRefusedWithoutAStackOverflow) {
    // The probe's 160 KB file: "matrix" nested 80 000 deep crashed in nlohmann dump().
    const std::string deep = R"({"model": "diag", "matrix": )" + std::string(80000, '[') +
                             std::string(80000, ']') + R"(, "offset_S_nT": [0,0,0]})";
    const CliRun r = magcal("command load " + path(file("deep.json", deep)) + " --timeout 1");
    expectRefused(r, "nested deeper than 64 levels");
    EXPECT_NE(r.err.find("deep.json:1"), std::string::npos) << r.err;
}

TEST_F(Findings, JsonTypeErrorsNameTheKeyInsteadOfInternalError) {
    CliRun r = magcal("command load " + path(file("a.json", R"({"sets":[5]})")) + " --timeout 1");
    expectRefused(r, "a.json: sets[0] must be an object, got 5");
    r = magcal("command load " + path(file("b.json", R"({"sets":[{"name":5}]})")) + " --timeout 1");
    expectRefused(r, "b.json: sets[0].name must be a string, got 5");
    r = magcal("command load " +
               path(file("c.json", R"({"sensor_id":"zero","set":)" + GOOD_SET + "}")) +
               " --timeout 1");
    expectRefused(r, "c.json: sensor_id = \"zero\" is not an integer");
    r = magcal("command load " +
               path(file("d.json", R"([{"sensor_id":-1,"set":)" + GOOD_SET + "}]")) +
               " --sensor 0 --timeout 1");
    expectRefused(r, "d.json: [0].sensor_id = -1 is not an integer");
    r = magcal("command load " +
               path(file("e.json", R"({"model":"diag","matrix":[1,0,0,0,1,0,0,0,1],)"
                                   R"("offset_S_nT":[0,0,0],"hk":{"a":1}})")) +
               " --timeout 1");
    expectRefused(r, "e.json: hk must be an array");
}

TEST_F(Findings, DevicesDirectoriesAndHugeFilesAreRefusedAtOnce) {
    // /dev/zero hung (read until memory ran out).
    CliRun r = magcal("command load /dev/zero --timeout 1");
    expectRefused(r, "/dev/zero is a character device, not a regular parameter-set file");
    EXPECT_LT(r.seconds, 30.0);
    r = magcal("command load " + path(m_dir) + " --timeout 1");
    expectRefused(r, "is a directory");
    // 17 MiB (sparse): above the 16 MiB cap, refused before reading, naming the cap.
    const fs::path big = m_dir / "big.json";
    { std::ofstream(big) << "{"; }
    fs::resize_file(big, 17U << 20);
    r = magcal("command load " + path(big) + " --timeout 1");
    expectRefused(r, "above the 16777216-byte limit of a parameter-set file");
}

// ---- magcal field ---------------------------------------------------------------------------

TEST_F(Findings, ShortModelTokenInACofHeaderDoesNotCrashTheImport) {
    // basic_string::substr on a model token of 1-2 characters (libFuzzer: 779 executions).
    const std::string cof =
        "    2025.0            W             11/13/2024\n"
        "  1  0  -29351.8       0.0       12.0        0.0\n"
        "  1  1   -1410.8    4545.4        9.7      -21.5\n"
        "999999999999999999999999999999999999999999999999\n";
    const CliRun r = magcal("field import-cof " + path(file("SHORT.COF", cof)) + " --out " +
                            path(m_dir / "models"));
    EXPECT_EQ(r.status, 0) << r.err;
    EXPECT_NE(r.out.find("model w (ID W------A)"), std::string::npos) << r.out;
    EXPECT_EQ(r.err.find("basic_string"), std::string::npos) << r.err;
}

TEST_F(Findings, HugeCoefficientIsRefusedByTheImportAndByTheLoader) {
    // 1e308 nT was imported; `field` then printed SV -inf with exit 0.
    const std::string cof =
        "    2025.0            WMM-2025      11/13/2024\n"
        "  1  0  -29351.8       0.0       12.0        0.0\n"
        "  1  1   1e308      4545.4        9.7      -21.5\n"
        "999999999999999999999999999999999999999999999999\n";
    CliRun r = magcal("field import-cof " + path(file("HUGE.COF", cof)) + " --out " +
                      path(m_dir / "models"));
    expectRefused(r, "HUGE.COF:3: coefficient 1e308 nT in field 3 exceeds 1000000 in magnitude");
    EXPECT_FALSE(fs::exists(m_dir / "models" / "wmm2025.wmm"));

    // The same value written straight into a GeographicLib file (by hand, or by an older
    // import) is refused when the model is loaded.
    const std::string good =
        "    2025.0            WMM-2025      11/13/2024\n"
        "  1  0  -29351.8       0.0       12.0        0.0\n"
        "  1  1   -1410.8    4545.4        9.7      -21.5\n"
        "999999999999999999999999999999999999999999999999\n";
    r = magcal("field import-cof " + path(file("GOOD.COF", good)) + " --out " +
               path(m_dir / "models"));
    ASSERT_EQ(r.status, 0) << r.err;
    const fs::path cofFile = m_dir / "models" / "wmm2025.wmm.cof";
    {
        std::fstream f(cofFile, std::ios::in | std::ios::out | std::ios::binary);
        const double huge = 1e308;
        f.seekp(8 + 8 + 8);  // after the ID, N, M (int32 each) and C(0,0): C(1,0)
        f.write(reinterpret_cast<const char*>(&huge), sizeof huge);
    }
    r = magcal("field --model wmm2025 --model-dir " + path(m_dir / "models") +
               " --time 2026-01-01T00:00:00Z --frame geodetic --pos 10,20,400000");
    expectRefused(r, "holds 1e+308, not a finite value within 1e+06 nT");
    EXPECT_EQ(r.out.find("inf"), std::string::npos) << r.out;
}

TEST_F(Findings, LongitudeOutsideItsRangeIsRefusedNotWrapped) {
    for (const char* lon : {"400", "1e9", "-181"}) {
        const CliRun r = magcal(std::string("field --time 2026-01-01T00:00:00Z --frame geodetic "
                                            "--pos 10,") +
                                lon + ",400000");
        expectRefused(r, "--pos: longitude");
        EXPECT_NE(r.err.find("outside [-180, 360]"), std::string::npos) << r.err;
    }
    CliRun r = magcal("field --time 2026-01-01T00:00:00Z --frame geodetic --pos 91,0,400000");
    expectRefused(r, "--pos: latitude 91 deg is outside [-90, 90]");
    // Both conventions stay accepted.
    r = magcal("field --time 2026-01-01T00:00:00Z --frame geodetic --pos 10,350,400000");
    EXPECT_EQ(r.status, 0) << r.err;
    // In the CSV stream a bad row is reported with its line and skipped (or fatal with --strict).
    const fs::path csv = file("ll.csv",
                              "t_unix_s,lat_deg,lon_deg,alt_m\n"
                              "1767225600,10,20,400000\n"
                              "1767225601,10,400,400000\n");
    r = magcal("field --csv " + path(csv));
    EXPECT_EQ(r.status, 0) << r.err;
    EXPECT_NE(r.err.find("ll.csv:3: lat_deg/lon_deg: longitude 400 deg is outside"),
              std::string::npos)
        << r.err;
    r = magcal("field --strict --csv " + path(csv));
    expectRefused(r, "ll.csv:3: lat_deg/lon_deg: longitude 400");
}

TEST_F(Findings, CsvWithoutLineEndsIsRefusedAfterTheRowLimit) {
    // 2 GB of zero bytes took 13.8 s and 6.3 GB before a refusal; now the read stops at the
    // 1 MiB row limit. 64 MiB here (sparse) shows it stops early without a 2 GB file.
    const fs::path zeros = m_dir / "zeros.csv";
    { std::ofstream(zeros) << ""; }
    fs::resize_file(zeros, 64U << 20);
    CliRun r = magcal("field --csv " + path(zeros));
    expectRefused(r, "zeros.csv:1: line longer than 1048576 bytes, the limit of a CSV row");
    r = magcal("field --csv /dev/zero");
    expectRefused(r, "/dev/zero:1: line longer than 1048576 bytes");
    r = magcal("field --csv " + path(m_dir));
    expectRefused(r, "is a directory, not a telemetry CSV");
    // A long row after a good header: refused naming its line.
    const fs::path longRow =
        file("long.csv", "t_unix_s,lat_deg,lon_deg,alt_m\n" + std::string(2U << 20, '1') + "\n");
    r = magcal("field --csv " + path(longRow));
    expectRefused(r, "long.csv:2: line longer than 1048576 bytes");
}

TEST_F(Findings, ImportRefusesDevicesAndOversizedFiles) {
    CliRun r = magcal("field import-cof /dev/zero --out " + path(m_dir / "models"));
    expectRefused(r, "import-cof: /dev/zero is a character device");
    const fs::path big = m_dir / "BIG.COF";
    { std::ofstream(big) << ""; }
    fs::resize_file(big, 65U << 20);
    r = magcal("field import-cof " + path(big) + " --out " + path(m_dir / "models"));
    expectRefused(r, "above the 67108864-byte limit of a coefficient file");
}

// ---- magcal replay ----------------------------------------------------------------------------

TEST_F(Findings, NoSampleScreenedPrintsTheRejectCounts) {
    const fs::path csv = simulatedCsv();
    // wmm2015 ends in 2020: every 2026 sample is outside the model.
    const CliRun r = magcal("replay " + path(csv) + " --field-model wmm2015 --methods nlls");
    expectRefused(r, "no sample passed screening (");
    EXPECT_NE(r.err.find("TIME_OUTSIDE_MODEL "), std::string::npos) << r.err;
    EXPECT_EQ(r.err.find("see the reject counts"), std::string::npos) << r.err;
}

TEST_F(Findings, DateSplitAfterTheDataAndNegativeSigmasAreRefused) {
    const fs::path csv = simulatedCsv();
    CliRun r = magcal("replay " + path(csv) + " --split date:2099-01-01 --methods nlls");
    expectRefused(r, "the test set would be empty");
    for (const char* opt :
         {"--ref-sigma -5", "--sensor-sigma 0", "--outlier-k -1", "--threads 0"}) {
        r = magcal("replay " + path(csv) + " " + opt);
        EXPECT_EQ(r.status, 2) << opt << ": " << r.err;  // a usage error, before any work
        const std::string flag = std::string(opt).substr(0, std::string(opt).find(' '));
        EXPECT_NE(r.err.find(flag), std::string::npos) << r.err;
    }
}

}  // namespace
