// SPDX-License-Identifier: MIT
// The simulator with the real truth models (lib/field) and through the telemetry CSV.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "core/time.hpp"
#include "field/model_catalogue.hpp"
#include "geo/geodetic.hpp"
#include "geo/transformer.hpp"
#include "sim/scenario.hpp"
#include "sim/simulator.hpp"
#include "sim/truth_field.hpp"
#include "telemetry/telemetry_csv.hpp"

namespace {

using namespace magcal;
namespace fs = std::filesystem;

sim::Scenario loadScenario(const std::string& name) {
    std::ifstream in(fs::path(MAGCAL_SOURCE_DIR) / "data/scenarios" / (name + ".toml"));
    std::stringstream ss;
    ss << in.rdbuf();
    auto sc = sim::parseScenario(ss.str(), name + ".toml");
    EXPECT_TRUE(sc) << (sc ? "" : sc.error().message);
    return sc ? *sc : sim::Scenario{};
}

std::vector<fs::path> modelDirs() {
    return {fs::path(MAGCAL_SOURCE_DIR) / "data/wmm"};
}

TEST(SimWithModels, TruthDiffersFromTheReferenceByARealisticAmount) {
    if (!fs::exists(fs::path(MAGCAL_SOURCE_DIR) / "data/wmm/igrf14.wmm")) {
        GTEST_SKIP() << "data/wmm/igrf14.wmm is missing";
    }
    sim::Scenario sc = loadScenario("tumbling-leo");
    sc.orbits = 1.0;
    sc.sampleInterval_s = 10.0;
    auto fields = sim::loadTruthFields(sc.field, modelDirs());
    ASSERT_TRUE(fields) << fields.error().message;
    auto ref = field::loadModel("wmm2025", modelDirs());
    ASSERT_TRUE(ref) << ref.error().message;
    std::mt19937_64 rng(sc.seed);
    auto sim = sim::Simulator::create(sc, *fields->main, nullptr, rng);
    ASSERT_TRUE(sim) << sim.error().message;
    const sim::TruthParams& t = sim->truth();
    sim::SimSample s;
    double ssRef = 0.0;
    double ssCal = 0.0;
    std::size_t n = 0;
    while (sim->next(s) == sim::SimStatus::OK) {
        const double F = s.fieldTrue_itrs_nT.norm();
        ASSERT_GT(F, 15000.0);
        ASSERT_LT(F, 60000.0);
        field::FieldSample fsmp;
        ASSERT_EQ(ref->at({*time::decimalYear(s.t_unix_s), s.geodetic}, fsmp),
                  field::FieldStatus::OK);
        const double dRef = F - fsmp.F_nT;  // truth vs reference: main-field model + external
        ssRef += dRef * dRef;
        // The truth parameters applied to the measurement leave sensor noise + reference error.
        const Eigen::Vector3d bc = t.matrix * (s.fieldMeasured_S_nT - t.offset_nT);
        const double dCal = bc.norm() - fsmp.F_nT;
        ssCal += dCal * dCal;
        ++n;
    }
    ASSERT_GT(n, 500u);
    const double refRms = std::sqrt(ssRef / static_cast<double>(n));
    const double calRms = std::sqrt(ssCal / static_cast<double>(n));
    std::printf("tumbling-leo, 1 orbit: |B_true|-|B_wmm2025| RMS %.1f nT, calibrated RMS %.1f nT\n",
                refRms, calRms);
    EXPECT_GT(refRms, 5.0);    // the truth is not the reference
    EXPECT_LT(refRms, 150.0);  // but close: IGRF-14 vs WMM2025 + quiet-time external field
    EXPECT_GT(calRms, 10.0);
    EXPECT_LT(calRms, 170.0);
}

TEST(SimWithModels, CrustalFieldIsAFewNanotesla) {
    if (!fs::exists(fs::path(MAGCAL_SOURCE_DIR) / "data/wmm/wmmhr2025.wmm")) {
        GTEST_SKIP() << "data/wmm/wmmhr2025.wmm is missing";
    }
    sim::FieldSpec spec;
    spec.truthModel = "dipole";
    spec.crustal = true;
    auto fields = sim::loadTruthFields(spec, modelDirs());
    ASSERT_TRUE(fields) << fields.error().message;
    ASSERT_NE(fields->crustal, nullptr);
    double ss = 0;
    int n = 0;
    for (int i = 0; i < 40; ++i) {
        const geo::GeodeticPoint p{-80.0 + 4.0 * i, -170.0 + 8.5 * i, 500e3};
        auto pos = geo::geodeticToItrs(p);
        ASSERT_TRUE(pos);
        Eigen::Vector3d b;
        ASSERT_TRUE(fields->crustal->fieldItrs(1780272000.0, p, *pos, b));
        ss += b.squaredNorm();
        ++n;
    }
    const double rms = std::sqrt(ss / n);
    EXPECT_GT(rms, 0.5);
    EXPECT_LT(rms, 40.0);  // calibration-notes: |ΔF| ≈ 3.4 nT RMS at 500 km
}

TEST(SimWithModels, UnknownTruthModelNamesIt) {
    sim::FieldSpec spec;
    spec.truthModel = "nosuchmodel";
    auto fields = sim::loadTruthFields(spec, modelDirs());
    ASSERT_FALSE(fields);
    EXPECT_NE(fields.error().message.find("nosuchmodel"), std::string::npos);
}

/// Simulates `sc` with `seed` into `p` (every optional column) and returns the file's bytes.
std::string simulateToFile(const sim::Scenario& sc, std::uint64_t seed, const fs::path& p) {
    sim::DipoleField dip(80.8, -72.6, 29733.0);
    std::mt19937_64 rng(seed);
    auto sim = sim::Simulator::create(sc, dip, nullptr, rng);
    EXPECT_TRUE(sim);
    telemetry::Columns cols;
    cols.hasPayloadCurrent = cols.hasEclipse = cols.hasTemp = true;
    cols.hk = {"hk_array_current_a"};
    auto w = telemetry::CsvWriter::create(p, cols);
    EXPECT_TRUE(w);
    std::vector<double> hk(1);
    sim::SimSample s;
    while (sim && w && sim->next(s) == sim::SimStatus::OK) {
        telemetry::Sample row;
        row.t_unix_s = s.t_unix_s;
        row.pos = {s.pos_out.x(), s.pos_out.y(), s.pos_out.z()};
        row.mag_nT = {s.fieldDownlink_S_nT.x(), s.fieldDownlink_S_nT.y(), s.fieldDownlink_S_nT.z()};
        row.payloadCurrent_A = s.payloadCurrent_A;
        row.eclipse = s.eclipse ? 1 : 0;
        row.temp_C = s.temp_C;
        hk[0] = s.arrayCurrent_A;
        row.hk = hk;
        EXPECT_TRUE(w->write(row));
    }
    EXPECT_TRUE(w && w->commit());
    std::ifstream in(p, std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

TEST(SimToCsv, SameSeedGivesIdenticalBytes) {
    sim::Scenario sc = loadScenario("payload-heavy");
    sc.field.truthModel = "dipole";
    sc.duration_s = 4000.0;
    sc.sensor.outlierFraction = 0.01;
    const fs::path dir = fs::path(MAGCAL_BINARY_DIR) / "test-tmp" / "sim";
    fs::create_directories(dir);
    const std::string a = simulateToFile(sc, 99, dir / "a.csv");
    const std::string b = simulateToFile(sc, 99, dir / "b.csv");
    const std::string c = simulateToFile(sc, 100, dir / "c.csv");
    EXPECT_GT(a.size(), 50000u);
    EXPECT_TRUE(a == b) << "same seed, different bytes";
    EXPECT_FALSE(a == c) << "another seed, same bytes";
}

TEST(SimToCsv, WrittenTelemetryReadsBackWithTheSamplesAndPositions) {
    sim::Scenario sc = loadScenario("brmm-like");
    sc.field.truthModel = "dipole";
    sc.duration_s = 3000.0;
    sim::DipoleField dip(80.8, -72.6, 29733.0);
    std::mt19937_64 rng(5);
    auto sim = sim::Simulator::create(sc, dip, nullptr, rng);
    ASSERT_TRUE(sim);
    const fs::path dir = fs::path(MAGCAL_BINARY_DIR) / "test-tmp" / "sim";
    fs::create_directories(dir);
    const fs::path p = dir / "roundtrip.csv";
    telemetry::Columns cols;
    cols.hasPayloadCurrent = true;
    cols.hasEclipse = true;
    auto w = telemetry::CsvWriter::create(p, cols);
    ASSERT_TRUE(w);
    std::vector<sim::SimSample> samples;
    sim::SimSample s;
    while (sim->next(s) == sim::SimStatus::OK) {
        telemetry::Sample row;
        row.t_unix_s = s.t_unix_s;
        row.pos = {s.pos_out.x(), s.pos_out.y(), s.pos_out.z()};
        row.mag_nT = {s.fieldDownlink_S_nT.x(), s.fieldDownlink_S_nT.y(), s.fieldDownlink_S_nT.z()};
        row.payloadCurrent_A = s.payloadCurrent_A;
        row.eclipse = s.eclipse ? 1 : 0;
        ASSERT_TRUE(w->write(row));
        samples.push_back(s);
    }
    ASSERT_TRUE(w->commit());
    ASSERT_EQ(samples.size(), 300u);
    telemetry::ReaderOptions o;
    o.strict = true;
    auto r = telemetry::CsvReader::open(p, o);
    ASSERT_TRUE(r) << r.error().message;
    EXPECT_EQ(r->columns().frame, telemetry::PositionFrame::GCRS);
    geo::FrameTransformer frames;
    telemetry::Sample row;
    for (const auto& want : samples) {
        auto got = r->next(row);
        ASSERT_TRUE(got && *got);
        EXPECT_EQ(row.t_unix_s, want.t_unix_s);
        EXPECT_EQ(row.mag_nT[0], want.fieldDownlink_S_nT.x());
        EXPECT_EQ(row.eclipse, want.eclipse ? 1 : 0);
        // the replay's path back to ITRS lands where the simulator evaluated the truth field
        auto itrs = frames.toItrs(geo::PositionFrame::GCRS, row.t_unix_s,
                                  Eigen::Vector3d(row.pos[0], row.pos[1], row.pos[2]));
        ASSERT_TRUE(itrs);
        EXPECT_LT((*itrs - want.pos_itrs_m).norm(), 0.01);
    }
    auto end = r->next(row);
    ASSERT_TRUE(end);
    EXPECT_FALSE(*end);
}

}  // namespace
