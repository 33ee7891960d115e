// Unit tests of the replay's ingest unit (tools/replay/ingest.*): one streaming pass that reads,
// undoes the onboard set, evaluates |B_ref| and screens, on small hand-written CSV files and the
// shipped WMM files.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <Eigen/LU>

#include "calib/calib.hpp"
#include "core/time.hpp"
#include "field/model_catalogue.hpp"
#include "replay/ingest.hpp"

namespace {

namespace fs = std::filesystem;
using namespace magcal;

fs::path sourceDir() {
    return fs::path(MAGCAL_SOURCE_DIR);
}

bool haveModels() {
    return fs::exists(sourceDir() / "data/wmm/wmm2025.wmm");
}

fs::path writeCsv(const std::string& name, const std::string& text) {
    const fs::path d = fs::path(MAGCAL_BINARY_DIR) / "test-work" / "replay-ingest";
    fs::create_directories(d);
    const fs::path f = d / name;
    std::ofstream(f) << text;
    return f;
}

replay::ReplayOptions optionsFor(const fs::path& file) {
    replay::ReplayOptions o;
    o.file = file;
    o.modelDirs = {sourceDir() / "data/wmm"};
    o.fieldModel = "wmm2025";
    return o;
}

/// |B| of WMM2025 at a geodetic point and time [nT].
double refAt(double t_unix_s, double lat_deg, double lon_deg, double alt_m) {
    static const std::vector<fs::path> dirs{sourceDir() / "data/wmm"};
    static const auto models = field::ModelSet::load("wmm2025", dirs);
    EXPECT_TRUE(models) << (models ? "" : models.error().message);
    auto year = time::decimalYear(t_unix_s);
    EXPECT_TRUE(year);
    field::FieldMagnitude fm;
    const geo::GeodeticPoint p{lat_deg, lon_deg, alt_m};
    EXPECT_EQ(models->magnitudeAt(field::FieldQuery{*year, p}, fm), field::FieldStatus::OK);
    return fm.F_nT;
}

/// A unit direction for the written field.
const Eigen::Vector3d DIRECTION(0.6, 0.64, 0.48);

double rowTime(std::size_t i) {
    return 1780272000.0 + 10.0 * static_cast<double>(i);
}
double rowLat(std::size_t i) {
    return 80.0 * std::sin(static_cast<double>(i) / 50.0);
}
double rowLon(std::size_t i) {
    return static_cast<double>(i % 360);
}
/// The downlinked (onboard-calibrated) field of row i: |B_C| = the reference, so that every row
/// passes screening with the onboard set.
Eigen::Vector3d rowCalibrated(std::size_t i) {
    return DIRECTION * refAt(rowTime(i), rowLat(i), rowLon(i), 500000.0);
}

/// A geodetic file of n rows at 10 s from 2026-06-01 (500 km, moving in latitude) with the
/// field rowCalibrated(i).
std::string geodeticCsv(std::size_t n) {
    std::string text = "t_unix_s,lat_deg,lon_deg,alt_m,mag_x,mag_y,mag_z,temp_c,hk_bus_a\n";
    for (std::size_t i = 0; i < n; ++i) {
        const Eigen::Vector3d bc = rowCalibrated(i);
        char line[256];
        std::snprintf(line, sizeof line, "%.1f,%.17g,%.1f,500000,%.6f,%.6f,%.6f,%.1f,%.2f\n",
                      rowTime(i), rowLat(i), rowLon(i), bc.x(), bc.y(), bc.z(),
                      20.0 + static_cast<double>(i % 5), 0.5 * static_cast<double>(i % 3));
        text += line;
    }
    return text;
}

calib::CalibrationParams existingSet() {
    auto p = calib::parseSet("g=0.84,0.79,0.81;b=35766.7,-5601.3,1037.5");
    EXPECT_TRUE(p);
    return *p;
}

TEST(ReplayIngest, UndoesTheOnboardSetAndEvaluatesTheReferenceAtEveryRow) {
    if (!haveModels()) {
        GTEST_SKIP() << "data/wmm model files are missing";
    }
    const auto existing = existingSet();
    const fs::path f = writeCsv("geodetic.csv", geodeticCsv(3000));
    auto opts = optionsFor(f);
    opts.hk = {"temp_c", "hk_bus_a"};
    replay::IngestConfig cfg;
    cfg.existing = existing;
    cfg.screenSet = existing;
    cfg.keepLatitude = true;
    cfg.threads = 2;
    replay::ReplayResult res;
    res.rejects.assign(calib::REJECT_REASON_COUNT, 0);
    auto in = replay::ingest(opts, cfg, res);
    ASSERT_TRUE(in) << in.error().message;
    ASSERT_EQ(res.rows, 3000U);
    ASSERT_EQ(res.data.size(), 3000U);
    EXPECT_EQ(res.modelNames, std::vector<std::string>{"wmm2025"});
    ASSERT_EQ(in->lat.size(), 3000U);
    ASSERT_EQ(res.hkValues.size(), 2U * 3000U);

    for (std::size_t i = 0; i < res.data.size(); i += 97) {
        SCOPED_TRACE(i);
        const replay::Row& row = res.data[i];
        EXPECT_EQ(row.line, i + 2);
        EXPECT_EQ(in->lat[i], rowLat(i)) << "geodetic input: the latitude itself";
        // B_M = M⁻¹·B_C + o undoes the onboard set (to the written 1e-6 nT).
        const Eigen::Vector3d bc = rowCalibrated(i);
        const Eigen::Vector3d raw = existing.matrix.inverse() * bc + existing.offset_nT;
        for (int a = 0; a < 3; ++a) {
            EXPECT_NEAR(row.mag_nT[static_cast<std::size_t>(a)], raw(a), 1e-5);
        }
        // |B_ref| is the model's magnitude at the row.
        EXPECT_NEAR(row.ref_nT, bc.norm(), 1e-6);
        EXPECT_EQ(res.hkValues[2 * i], 20.0 + static_cast<double>(i % 5));
        EXPECT_EQ(res.hkValues[2 * i + 1], 0.5 * static_cast<double>(i % 3));
    }
    // Calibrated with the onboard set, every row's magnitude is its reference: every row passes.
    EXPECT_EQ(res.accepted, 3000U);
    EXPECT_EQ(in->acceptedRow.size(), 3000U);
    EXPECT_EQ(res.rejects[0], 3000U);
    EXPECT_GT(res.floor_nT, res.sensorSigma_nT);

    // One thread gives the same rows (the block's parts are independent).
    cfg.threads = 1;
    replay::ReplayResult one;
    one.rejects.assign(calib::REJECT_REASON_COUNT, 0);
    ASSERT_TRUE(replay::ingest(opts, cfg, one));
    for (std::size_t i = 0; i < res.data.size(); ++i) {
        ASSERT_EQ(one.data[i].ref_nT, res.data[i].ref_nT) << i;
    }
}

TEST(ReplayIngest, EveryRejectHasItsReasonOnItsRow) {
    if (!haveModels()) {
        GTEST_SKIP() << "data/wmm model files are missing";
    }
    // Row 3: no position; row 4: a field 3x the reference (the paper's 25 % rule); row 5:
    // payload current on; row 6: after WMM2025's validity.
    const Eigen::Vector3d b = DIRECTION * refAt(1780272000.0, 10.0, 20.0, 500000.0);
    char field[96], triple[96];
    std::snprintf(field, sizeof field, "%.3f,%.3f,%.3f", b.x(), b.y(), b.z());
    std::snprintf(triple, sizeof triple, "%.3f,%.3f,%.3f", 3 * b.x(), 3 * b.y(), 3 * b.z());
    const std::string f(field), f3(triple);
    const std::string text =
        "t_unix_s,lat_deg,lon_deg,alt_m,mag_x,mag_y,mag_z,payload_current_a\n"
        "1780272000,10,20,500000," +
        f +
        ",0\n"
        "1780272010,nan,20,500000," +
        f +
        ",0\n"
        "1780272020,10,20,500000," +
        f3 +
        ",0\n"
        "1780272030,10,20,500000," +
        f +
        ",0.8\n"
        "1956528000,10,20,500000," +
        f + ",0\n";
    auto opts = optionsFor(writeCsv("reasons.csv", text));
    opts.fieldModel = "auto";
    replay::IngestConfig cfg;
    replay::ReplayResult res;
    res.rejects.assign(calib::REJECT_REASON_COUNT, 0);
    auto in = replay::ingest(opts, cfg, res);
    ASSERT_TRUE(in) << in.error().message;
    ASSERT_EQ(res.data.size(), 5U);
    using R = calib::RejectReason;
    const R want[] = {R::ACCEPTED, R::POSITION_MISSING, R::REFERENCE_MISMATCH,
                      R::PAYLOAD_CURRENT_ON, R::TIME_OUTSIDE_MODEL};
    for (std::size_t i = 0; i < 5; ++i) {
        EXPECT_EQ(res.data[i].reason, static_cast<std::uint8_t>(want[i]))
            << "line " << res.data[i].line << ": "
            << calib::toString(static_cast<R>(res.data[i].reason));
        EXPECT_EQ(res.rejects[static_cast<std::size_t>(want[i])], 1U);
    }
    EXPECT_EQ(in->acceptedRow, std::vector<std::size_t>{0});
    EXPECT_TRUE(in->lat.empty());  // keepLatitude off
}

TEST(ReplayIngest, ErrorsNameTheFile) {
    if (!haveModels()) {
        GTEST_SKIP() << "data/wmm model files are missing";
    }
    replay::IngestConfig cfg;
    auto run = [&](const std::string& name, const std::string& text,
                   const std::vector<std::string>& hk = {}) {
        auto opts = optionsFor(writeCsv(name, text));
        opts.hk = hk;
        replay::ReplayResult res;
        res.rejects.assign(calib::REJECT_REASON_COUNT, 0);
        auto in = replay::ingest(opts, cfg, res);
        EXPECT_FALSE(in) << name;
        return in ? std::string() : in.error().message;
    };
    const std::string header = "t_unix_s,lat_deg,lon_deg,alt_m,mag_x,mag_y,mag_z\n";
    EXPECT_NE(run("empty.csv", header).find("empty.csv: no data rows"), std::string::npos);
    EXPECT_NE(run("none.csv", header + "1780272000,10,20,500000,900000,0,0\n")
                  .find("none.csv: no sample passed screening"),
              std::string::npos);
    const std::string hk = run("hk.csv", header + "1780272000,10,20,500000,30000,0,0\n", {"hk_x"});
    EXPECT_NE(hk.find("hk.csv:1: --hk column 'hk_x' is not in the header (regressors: none)"),
              std::string::npos)
        << hk;
    auto opts = optionsFor(writeCsv("model.csv", header));
    opts.fieldModel = "wmm1900";
    replay::ReplayResult res;
    res.rejects.assign(calib::REJECT_REASON_COUNT, 0);
    auto in = replay::ingest(opts, cfg, res);
    ASSERT_FALSE(in);
    EXPECT_NE(in.error().message.find("wmm1900"), std::string::npos) << in.error().message;
}

}  // namespace
