/// @file reference_field_test.cpp
/// @brief ReferenceField against every row of the official test tables in data/wmm, validity
/// checks, NaN/inf, frame conventions, and load errors for missing and corrupt files.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <string>

#include <GeographicLib/Geocentric.hpp>
#include <GeographicLib/MagneticModel.hpp>

#include "core/units.hpp"
#include "field/model_catalogue.hpp"
#include "field/reference_field.hpp"
#include "field_test_support.hpp"

namespace magcal::field {
namespace {

using test::dataDir;
using units::DEG_PER_RAD;

ReferenceField loadOrDie(const std::string& name) {
    auto m = ReferenceField::load(dataDir(), name);
    EXPECT_TRUE(m.has_value()) << (m ? "" : m.error().message);
    if (!m) {
        std::abort();
    }
    return std::move(*m);
}

double num(const test::Row& r, const std::string& key) {
    return std::stod(r.at(key));
}

// --- every row of every WMM test table ----------------------------------------------------

class NoaaTable : public ::testing::TestWithParam<std::string> {};

TEST_P(NoaaTable, EveryRowWithinPublishedPrecision) {
    const std::string model = GetParam();
    const auto table = test::readCsv(dataDir() / (model + "_test_values.csv"));
    ASSERT_GE(table.rows.size(), 12U) << "table of " << model << " is too short";
    const ReferenceField field = loadOrDie(model);
    double maxVec = 0.0, maxAng = 0.0;
    for (std::size_t k = 0; k < table.rows.size(); ++k) {
        const auto& r = table.rows[k];
        SCOPED_TRACE(model + "_test_values.csv line " + std::to_string(table.lineNumbers[k]));
        ASSERT_EQ(r.at("model"), model);
        FieldQuery q{num(r, "decimal_year"),
                     {num(r, "lat_deg"), num(r, "lon_deg"), num(r, "height_km") * 1000.0}};
        FieldSample s;
        ASSERT_EQ(field.at(q, s), FieldStatus::OK);
        EXPECT_EQ(s.warnings, WARN_NONE);
        const double got[] = {s.field_ned_nT[0], s.field_ned_nT[1], s.field_ned_nT[2], s.H_nT,
                              s.F_nT};
        const char* keys[] = {"X_nT", "Y_nT", "Z_nT", "H_nT", "F_nT"};
        for (int c = 0; c < 5; ++c) {
            const std::string& text = r.at(keys[c]);
            const double d = std::fabs(got[c] - std::stod(text));
            maxVec = std::max(maxVec, d);
            EXPECT_LE(d, 0.1) << keys[c];
            if (test::printedUnit(text) <= 1e-3) {  // high-precision sets: much tighter
                EXPECT_LE(d, 0.002) << keys[c] << " (high-precision row)";
            }
        }
        const double dI = std::fabs(s.I_rad * DEG_PER_RAD - num(r, "I_deg"));
        double dD = std::fabs(s.D_rad * DEG_PER_RAD - num(r, "D_deg"));
        dD = std::min(dD, 360.0 - dD);
        maxAng = std::max({maxAng, dI, dD});
        EXPECT_LE(dI, 0.01) << "I_deg";
        EXPECT_LE(dD, 0.01) << "D_deg";
        // Secular variation, to one unit of the printed digit, but not below the agreement
        // data/wmm/README.md reports for the 6-decimal high-precision sets (< 1e-4 nT/yr,
        // < 1e-5 deg/yr): NOAA's printed SV differs from the analytic rate by ~1.5e-6.
        const double sv[] = {s.sv_ned_nT_per_yr[0],
                             s.sv_ned_nT_per_yr[1],
                             s.sv_ned_nT_per_yr[2],
                             s.dH_nT_per_yr,
                             s.dF_nT_per_yr,
                             s.dI_rad_per_yr * DEG_PER_RAD,
                             s.dD_rad_per_yr * DEG_PER_RAD};
        const char* svKeys[] = {"dX_nT_per_yr", "dY_nT_per_yr",  "dZ_nT_per_yr", "dH_nT_per_yr",
                                "dF_nT_per_yr", "dI_deg_per_yr", "dD_deg_per_yr"};
        for (int c = 0; c < 7; ++c) {
            const std::string& text = r.at(svKeys[c]);
            const double floor = c < 5 ? 1e-4 : 1e-5;
            const double tol = std::max(test::printedUnit(text) * 1.0001, floor);
            EXPECT_LE(std::fabs(sv[c] - std::stod(text)), tol)
                << svKeys[c] << " printed " << text << ", got " << sv[c];
        }
    }
    RecordProperty("rows", static_cast<int>(table.rows.size()));
    std::printf("%s: %zu rows, max |dXYZHF| %.4f nT, max |dI|,|dD| %.4f deg\n", model.c_str(),
                table.rows.size(), maxVec, maxAng);
}

INSTANTIATE_TEST_SUITE_P(AllWmmTables, NoaaTable,
                         ::testing::Values("wmm2015", "wmm2015v2", "wmm2020", "wmm2025",
                                           "wmmhr2025"));

// --- IGRF: geocentric test rows ------------------------------------------------------------

class IgrfTable : public ::testing::TestWithParam<std::string> {};

TEST_P(IgrfTable, GeocentricRowsWithinPrintedPrecision) {
    const std::string model = GetParam();
    const auto table = test::readCsv(dataDir() / (model + "_test_values.csv"));
    ASSERT_GE(table.rows.size(), 9U);
    const ReferenceField field = loadOrDie(model);
    const auto& wgs84 = GeographicLib::Geocentric::WGS84();
    for (std::size_t k = 0; k < table.rows.size(); ++k) {
        const auto& r = table.rows[k];
        SCOPED_TRACE(model + "_test_values.csv line " + std::to_string(table.lineNumbers[k]));
        const double theta = num(r, "geocentric_colatitude_deg") * units::RAD_PER_DEG;
        const double lambda = num(r, "lon_deg") * units::RAD_PER_DEG;
        const double radius = num(r, "radius_km") * 1000.0;
        const double X = radius * std::sin(theta) * std::cos(lambda);
        const double Y = radius * std::sin(theta) * std::sin(lambda);
        const double Z = radius * std::cos(theta);
        double lat = 0, lon = 0, h = 0;
        wgs84.Reverse(X, Y, Z, lat, lon, h);
        // Radii of 6300 km are far below the model's -1 km: allowed explicitly, and flagged.
        FieldSample s;
        ASSERT_EQ(field.at({num(r, "decimal_year"), {lat, lon, h}}, s, {false, true}),
                  FieldStatus::OK);
        const bool outside = h < field.info().minHeight_m || h > field.info().maxHeight_m;
        EXPECT_EQ((s.warnings & WARN_HEIGHT_EXTRAPOLATED) != 0, outside);
        // Local geocentric spherical components: X = -B_theta (north), Y = B_phi, Z = -B_r.
        const double rhat[] = {std::sin(theta) * std::cos(lambda),
                               std::sin(theta) * std::sin(lambda), std::cos(theta)};
        const double nhat[] = {-std::cos(theta) * std::cos(lambda),
                               -std::cos(theta) * std::sin(lambda), std::sin(theta)};
        const double ehat[] = {-std::sin(lambda), std::cos(lambda), 0.0};
        const auto& b = s.field_itrs_nT;
        const double bx = b[0] * nhat[0] + b[1] * nhat[1] + b[2] * nhat[2];
        const double by = b[0] * ehat[0] + b[1] * ehat[1] + b[2] * ehat[2];
        const double bz = -(b[0] * rhat[0] + b[1] * rhat[1] + b[2] * rhat[2]);
        // pyIGRF prints 0.01 nT and truncates (data/wmm/README.md): allow one unit plus rounding.
        EXPECT_NEAR(bx, num(r, "X_nT"), 0.0151);
        EXPECT_NEAR(by, num(r, "Y_nT"), 0.0151);
        EXPECT_NEAR(bz, num(r, "Z_nT"), 0.0151);
    }
}

INSTANTIATE_TEST_SUITE_P(BothIgrf, IgrfTable, ::testing::Values("igrf13", "igrf14"));

// --- frame conventions ---------------------------------------------------------------------

TEST(ReferenceFieldFrames, NedIsGeographicLibEnuSwappedWithDownPositive) {
    const ReferenceField field = loadOrDie("wmm2025");
    GeographicLib::MagneticModel raw("wmm2025", dataDir().string());
    double e = 0, n = 0, u = 0;
    raw(2026.5, 45.0, -100.0, 400e3, e, n, u);
    FieldSample s;
    ASSERT_EQ(field.at({2026.5, {45.0, -100.0, 400e3}}, s), FieldStatus::OK);
    EXPECT_EQ(s.field_ned_nT[0], n);
    EXPECT_EQ(s.field_ned_nT[1], e);
    EXPECT_EQ(s.field_ned_nT[2], -u);
    // Physical signs: the field points down (Z > 0) in the north, up in the south.
    ASSERT_EQ(field.at({2025.0, {80.0, 0.0, 0.0}}, s), FieldStatus::OK);
    EXPECT_GT(s.field_ned_nT[0], 0.0);
    EXPECT_GT(s.field_ned_nT[2], 50000.0);
    EXPECT_GT(s.I_rad, 0.0);
    ASSERT_EQ(field.at({2025.0, {-80.0, 240.0, 0.0}}, s), FieldStatus::OK);
    EXPECT_LT(s.field_ned_nT[2], -50000.0);
    EXPECT_LT(s.I_rad, 0.0);
}

TEST(ReferenceFieldFrames, ItrsVectorMatchesGeographicLibFieldGeocentric) {
    const ReferenceField field = loadOrDie("wmm2025");
    GeographicLib::MagneticModel raw("wmm2025", dataDir().string());
    const auto& wgs84 = GeographicLib::Geocentric::WGS84();
    const double pts[][3] = {{0, 0, 0},         {45, -100, 400e3}, {-80, 240, 100e3},
                             {89.9, 10, 850e3}, {-33, 151, 550e3}, {12.5, -179.9, 0},
                             {90, 0, 500e3},    {-90, 0, 500e3}};
    for (const auto& p : pts) {
        FieldSample s;
        ASSERT_EQ(field.at({2027.25, {p[0], p[1], p[2]}}, s), FieldStatus::OK);
        double X = 0, Y = 0, Z = 0;
        wgs84.Forward(p[0], p[1], p[2], X, Y, Z);
        double bx = 0, by = 0, bz = 0, bxt = 0, byt = 0, bzt = 0;
        raw.FieldGeocentric(2027.25, X, Y, Z, bx, by, bz, bxt, byt, bzt);
        EXPECT_NEAR(s.field_itrs_nT[0], bx, 1e-6 * s.F_nT) << p[0] << "," << p[1];
        EXPECT_NEAR(s.field_itrs_nT[1], by, 1e-6 * s.F_nT);
        EXPECT_NEAR(s.field_itrs_nT[2], bz, 1e-6 * s.F_nT);
        EXPECT_NEAR(s.sv_itrs_nT_per_yr[0], bxt, 1e-6 * s.F_nT);
        EXPECT_NEAR(s.sv_itrs_nT_per_yr[1], byt, 1e-6 * s.F_nT);
        EXPECT_NEAR(s.sv_itrs_nT_per_yr[2], bzt, 1e-6 * s.F_nT);
        const double norm = std::hypot(s.field_itrs_nT[0], s.field_itrs_nT[1], s.field_itrs_nT[2]);
        EXPECT_NEAR(norm, s.F_nT, 1e-9 * s.F_nT);
        EXPECT_NEAR(std::hypot(s.field_ned_nT[0], s.field_ned_nT[1]), s.H_nT, 1e-9 * s.F_nT);
    }
}

// --- validity checks -----------------------------------------------------------------------

TEST(ReferenceFieldValidity, TimeAndHeightLimitsAreErrorsNotExtrapolations) {
    const ReferenceField field = loadOrDie("wmm2025");
    FieldSample s;
    s.F_nT = -1.0;
    EXPECT_EQ(field.at({2024.999, {0, 0, 0}}, s), FieldStatus::TIME_BEFORE_MODEL);
    EXPECT_EQ(field.at({2030.001, {0, 0, 0}}, s), FieldStatus::TIME_AFTER_MODEL);
    EXPECT_EQ(field.at({2026.0, {0, 0, 900e3}}, s), FieldStatus::HEIGHT_ABOVE_MODEL);
    EXPECT_EQ(field.at({2026.0, {0, 0, 850000.001}}, s), FieldStatus::HEIGHT_ABOVE_MODEL);
    EXPECT_EQ(field.at({2026.0, {0, 0, -1000.001}}, s), FieldStatus::HEIGHT_BELOW_MODEL);
    EXPECT_EQ(s.F_nT, -1.0) << "a failed call must leave the output untouched";
    // The limits themselves are inside.
    EXPECT_EQ(field.at({2025.0, {0, 0, 850e3}}, s), FieldStatus::OK);
    EXPECT_EQ(field.at({2030.0, {0, 0, -1000.0}}, s), FieldStatus::OK);
    EXPECT_EQ(s.warnings, WARN_NONE);
}

TEST(ReferenceFieldValidity, ExtrapolationOnlyWhenAllowedAndThenFlagged) {
    const ReferenceField field = loadOrDie("wmm2025");
    FieldSample s;
    ASSERT_EQ(field.at({2031.0, {10, 20, 900e3}}, s, {true, true}), FieldStatus::OK);
    EXPECT_EQ(s.warnings, WARN_TIME_EXTRAPOLATED | WARN_HEIGHT_EXTRAPOLATED);
    EXPECT_TRUE(std::isfinite(s.F_nT));
    EXPECT_GT(s.F_nT, 10000.0);
    ASSERT_EQ(field.at({2031.0, {10, 20, 500e3}}, s, {true, false}), FieldStatus::OK);
    EXPECT_EQ(s.warnings, WARN_TIME_EXTRAPOLATED);
    // Allowing time does not allow height, and the reverse.
    EXPECT_EQ(field.at({2026.0, {10, 20, 900e3}}, s, {true, false}),
              FieldStatus::HEIGHT_ABOVE_MODEL);
    EXPECT_EQ(field.at({2031.0, {10, 20, 500e3}}, s, {false, true}), FieldStatus::TIME_AFTER_MODEL);
}

TEST(ReferenceFieldValidity, NanInfAndBadLatitudeAreErrorsEvenWhenExtrapolating) {
    const ReferenceField field = loadOrDie("wmm2025");
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const double inf = std::numeric_limits<double>::infinity();
    const ExtrapolationPolicy all{true, true};
    FieldSample s;
    for (double bad : {nan, inf, -inf}) {
        EXPECT_EQ(field.at({bad, {0, 0, 0}}, s, all), FieldStatus::NON_FINITE_INPUT);
        EXPECT_EQ(field.at({2026, {bad, 0, 0}}, s, all), FieldStatus::NON_FINITE_INPUT);
        EXPECT_EQ(field.at({2026, {0, bad, 0}}, s, all), FieldStatus::NON_FINITE_INPUT);
        EXPECT_EQ(field.at({2026, {0, 0, bad}}, s, all), FieldStatus::NON_FINITE_INPUT);
    }
    EXPECT_EQ(field.at({2026, {90.0001, 0, 0}}, s, all), FieldStatus::LATITUDE_OUT_OF_RANGE);
    EXPECT_EQ(field.at({2026, {-91, 0, 0}}, s, all), FieldStatus::LATITUDE_OUT_OF_RANGE);
    // Any finite longitude is fine (GeographicLib reduces it).
    FieldSample a, b;
    ASSERT_EQ(field.at({2026, {10, 370, 0}}, a), FieldStatus::OK);
    ASSERT_EQ(field.at({2026, {10, 10, 0}}, b), FieldStatus::OK);
    EXPECT_NEAR(a.F_nT, b.F_nT, 1e-6);
}

TEST(ReferenceFieldValidity, DescribeNamesTheValueAndTheRange) {
    const ReferenceField field = loadOrDie("wmm2025");
    const FieldQuery high{2026.0, {0, 0, 900e3}};
    FieldSample s;
    const FieldStatus st = field.at(high, s);
    const Error e = describe(st, high, &field.info());
    EXPECT_EQ(e.code, ErrorCode::OUT_OF_RANGE);
    EXPECT_NE(e.message.find("900000 m"), std::string::npos) << e.message;
    EXPECT_NE(e.message.find("850000"), std::string::npos) << e.message;
    EXPECT_NE(e.message.find("wmm2025"), std::string::npos) << e.message;
    const FieldQuery late{2031.5, {0, 0, 0}};
    const Error t = describe(field.at(late, s), late, &field.info());
    EXPECT_NE(t.message.find("2031.5"), std::string::npos) << t.message;
    EXPECT_NE(t.message.find("2025 .. 2030"), std::string::npos) << t.message;
    const FieldQuery nan{2026.0, {std::nan(""), 0, 0}};
    EXPECT_EQ(describe(field.at(nan, s), nan, &field.info()).code, ErrorCode::INVALID_ARGUMENT);
    EXPECT_EQ(toString(FieldStatus::HEIGHT_BELOW_MODEL), "HEIGHT_BELOW_MODEL");
}

TEST(ReferenceFieldInfo, MetadataAndSigmaAreExposed) {
    ReferenceField field = loadOrDie("wmm2025");
    const ModelInfo& info = field.info();
    EXPECT_EQ(info.name, "wmm2025");
    EXPECT_EQ(info.minTime_year, 2025.0);
    EXPECT_EQ(info.maxTime_year, 2030.0);
    EXPECT_EQ(info.minHeight_m, -1000.0);
    EXPECT_EQ(info.maxHeight_m, 850000.0);
    EXPECT_EQ(info.degree, 12);
    EXPECT_EQ(info.sigmaF_nT, 138.0);
    FieldSample s;
    ASSERT_EQ(field.at({2026.0, {1, 2, 3}}, s), FieldStatus::OK);
    EXPECT_EQ(s.sigmaF_nT, 138.0);
    EXPECT_EQ(s.model, &field.info());
    // The info pointer survives a move of the model.
    const ModelInfo* before = &field.info();
    ReferenceField moved = loadOrDie("igrf14");
    moved = std::move(field);
    EXPECT_EQ(&moved.info(), before);
}

// --- load errors ---------------------------------------------------------------------------

void copyModel(const std::string& name, const std::filesystem::path& to) {
    std::filesystem::copy_file(dataDir() / (name + ".wmm"), to / (name + ".wmm"));
    std::filesystem::copy_file(dataDir() / (name + ".wmm.cof"), to / (name + ".wmm.cof"));
}

TEST(ReferenceFieldLoad, MissingMetadataFileIsNotFoundNamingTheFile) {
    const auto dir = test::freshDir("load");
    auto r = ReferenceField::load(dir, "wmm2025");
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().code, ErrorCode::NOT_FOUND);
    EXPECT_NE(r.error().message.find((dir / "wmm2025.wmm").string()), std::string::npos)
        << r.error().message;
}

TEST(ReferenceFieldLoad, MissingCoefficientFileIsNotFoundNamingTheFile) {
    const auto dir = test::freshDir("load");
    std::filesystem::copy_file(dataDir() / "wmm2025.wmm", dir / "wmm2025.wmm");
    auto r = ReferenceField::load(dir, "wmm2025");
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().code, ErrorCode::NOT_FOUND);
    EXPECT_NE(r.error().message.find((dir / "wmm2025.wmm.cof").string()), std::string::npos)
        << r.error().message;
}

TEST(ReferenceFieldLoad, CorruptCoefficientFilesAreCorruptNamingTheFile) {
    const std::string good = test::readFile(dataDir() / "wmm2025.wmm.cof");
    ASSERT_EQ(good.size(), 2728U);
    const std::string variants[] = {
        good.substr(0, good.size() - 100),  // truncated
        good + std::string(16, '\0'),       // trailing bytes
        "XXXXXXXX" + good.substr(8),        // ID does not match the metadata
        std::string(),                      // empty
    };
    int k = 0;
    for (const auto& bytes : variants) {
        SCOPED_TRACE("variant " + std::to_string(k++));
        const auto dir = test::freshDir("corrupt" + std::to_string(k));
        copyModel("wmm2025", dir);
        test::writeFile(dir / "wmm2025.wmm.cof", bytes);
        auto r = ReferenceField::load(dir, "wmm2025");
        ASSERT_FALSE(r);
        EXPECT_EQ(r.error().code, ErrorCode::CORRUPT);
        EXPECT_NE(r.error().message.find("wmm2025.wmm.cof"), std::string::npos)
            << r.error().message;
    }
}

TEST(ReferenceFieldLoad, CorruptOrIncompleteMetadataIsCorrupt) {
    std::string meta = test::readFile(dataDir() / "wmm2025.wmm");
    const std::string variants[] = {
        "not a model file\n",
        // Without MaxTime the validity check would silently pass everything.
        [&] {
            std::string m = meta;
            const auto p = m.find("MaxTime");
            m.erase(p, m.find('\n', p) - p + 1);
            return m;
        }(),
    };
    int k = 0;
    for (const auto& text : variants) {
        SCOPED_TRACE("variant " + std::to_string(k++));
        const auto dir = test::freshDir("meta" + std::to_string(k));
        copyModel("wmm2025", dir);
        test::writeFile(dir / "wmm2025.wmm", text);
        auto r = ReferenceField::load(dir, "wmm2025");
        ASSERT_FALSE(r);
        EXPECT_EQ(r.error().code, ErrorCode::CORRUPT);
        EXPECT_NE(r.error().message.find("wmm2025.wmm"), std::string::npos) << r.error().message;
    }
}

// Found by fuzzing (tests/fuzz/regressions/wmm_reader/nummodels-int64-max-overflow): NumModels
// 2^63 − 1 overflowed NumModels + NumConstants + 1 before the set count was checked.
TEST(ReferenceFieldLoad, AHugeNumModelsIsCorruptNamingTheValueAndTheBound) {
    const std::string meta = test::readFile(dataDir() / "wmm2025.wmm");
    for (const char* count : {"9223372036854775807", "1001"}) {
        SCOPED_TRACE(count);
        std::string m = meta;
        const auto p = m.find("NumModels");
        ASSERT_NE(p, std::string::npos);
        m.replace(p, m.find('\n', p) - p, std::string("NumModels ") + count);
        const auto dir = test::freshDir(std::string("nummodels") + count);
        copyModel("wmm2025", dir);
        test::writeFile(dir / "wmm2025.wmm", m);
        auto r = ReferenceField::load(dir, "wmm2025");
        ASSERT_FALSE(r);
        EXPECT_EQ(r.error().code, ErrorCode::CORRUPT);
        EXPECT_NE(r.error().message.find(std::string("NumModels '") + count +
                                         "' is not a count from 0 to 1000"),
                  std::string::npos)
            << r.error().message;
    }
}

TEST(ReferenceFieldLoad, BadNamesAreRejectedBeforeAnyFileAccess) {
    for (const char* bad : {"", "../wmm2025", "wmm 2025", ".hidden", "a/b"}) {
        auto r = ReferenceField::load(dataDir(), bad);
        ASSERT_FALSE(r) << bad;
        EXPECT_EQ(r.error().code, ErrorCode::INVALID_ARGUMENT) << bad;
    }
    EXPECT_TRUE(isValidModelName("wmm2015v2"));
    EXPECT_TRUE(isValidModelName("my-model_1.2"));
}

}  // namespace
}  // namespace magcal::field
