/// @file one_pass_sum_test.cpp
/// @brief OnePassSum (one Clenshaw pass over main + t·secular variation) against
/// GeographicLib's own MagneticModel::FieldGeocentric (two passes), for every shipped model and
/// every epoch interval of the multi-epoch ones; the loader's self-check and fall-back; errors.

#include <gtest/gtest.h>

#include <GeographicLib/Constants.hpp>
#include <GeographicLib/MagneticModel.hpp>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>

#include "field/one_pass_sum.hpp"
#include "field/reference_field.hpp"
#include "field_test_support.hpp"
#include "geo/geodetic.hpp"

namespace magcal::field {
namespace {

using test::dataDir;

/// Largest |B_one_pass − B_FieldGeocentric| [nT] over random points and times in [t0, t1].
double maxDifference_nT(const std::string& name, double t0, double t1, int points,
                        double& maxField_nT) {
    const GeographicLib::MagneticModel model(name, dataDir().string());
    auto sum = OnePassSum::load(dataDir(), name);
    EXPECT_TRUE(sum) << (sum ? "" : sum.error().message);
    if (!sum) {
        return INFINITY;
    }
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<double> u(-1.0, 1.0), rr(-1000.0, 850000.0), tt(t0, t1);
    const double a = GeographicLib::Constants::WGS84_a();
    double worst = 0.0;
    maxField_nT = 0.0;
    for (int i = 0; i < points; ++i) {
        double x = u(rng), y = u(rng), z = u(rng);
        const double n = std::sqrt(x * x + y * y + z * z);
        const double r = a + rr(rng);
        x *= r / n;
        y *= r / n;
        z *= r / n;
        const double t = tt(rng);
        double bx = 0, by = 0, bz = 0, bxt = 0, byt = 0, bzt = 0;
        model.FieldGeocentric(t, x, y, z, bx, by, bz, bxt, byt, bzt);
        double cx = 0, cy = 0, cz = 0;
        sum->fieldGeocentric(t, x, y, z, cx, cy, cz);
        worst = std::max(worst, std::hypot(std::hypot(bx - cx, by - cy), bz - cz));
        maxField_nT = std::max(maxField_nT, std::hypot(std::hypot(bx, by), bz));
    }
    return worst;
}

TEST(OnePassSum, AgreesWithFieldGeocentricForEveryShippedModel) {
    struct Case {
        const char* name;
        double t0, t1;
    };
    // igrf13/14 span 1900.. with 5-year epochs: 1200 random times cross every interval and
    // the secular-variation tail after the last epoch.
    for (const Case c : {Case{"wmm2015", 2015.0, 2020.0}, Case{"wmm2015v2", 2015.0, 2020.0},
                         Case{"wmm2020", 2020.0, 2025.0}, Case{"wmm2025", 2025.0, 2030.0},
                         Case{"wmmhr2025", 2025.0, 2030.0}, Case{"igrf13", 1900.0, 2025.0},
                         Case{"igrf14", 1900.0, 2030.0}}) {
        SCOPED_TRACE(c.name);
        const int points = std::string(c.name) == "wmmhr2025" ? 200 : 1200;
        double fmax = 0.0;
        const double d = maxDifference_nT(c.name, c.t0, c.t1, points, fmax);
        std::printf("[ %s ] max |B_one_pass - B_FieldGeocentric| = %.3g nT (|B| up to %.0f nT)\n",
                    c.name, d, fmax);
        // The same sum with the additions in another order: rounding of ~60000 nT terms.
        EXPECT_LT(d, 1e-8);
        EXPECT_GT(fmax, 20000.0);  // the points did evaluate a field
    }
}

TEST(OnePassSum, NoaaTestValuesThroughMagnitudeAtItrs) {
    // NOAA's (and BGS's) published F, through the replay's path: geodetic → ITRS → one pass.
    for (const char* name :
         {"wmm2015", "wmm2015v2", "wmm2020", "wmm2025", "wmmhr2025", "igrf13", "igrf14"}) {
        SCOPED_TRACE(name);
        const auto table = test::readCsv(dataDir() / (std::string(name) + "_test_values.csv"));
        ASSERT_GE(table.rows.size(), 9U);
        auto field = ReferenceField::load(dataDir(), name);
        ASSERT_TRUE(field) << field.error().message;
        ASSERT_TRUE(field->info().onePassSum);
        double worst = 0.0;
        int rows = 0;
        for (std::size_t k = 0; k < table.rows.size(); ++k) {
            const auto& r = table.rows[k];
            // WMM tables: geodetic point and F. IGRF tables: geocentric colatitude, longitude,
            // radius and X, Y, Z (below the ellipsoid too, so the height is extrapolated).
            Eigen::Vector3d pos;
            double published = 0.0, tolerance = 0.1;
            ExtrapolationPolicy policy;
            if (r.count("geocentric_colatitude_deg") != 0) {
                const double th = std::stod(r.at("geocentric_colatitude_deg")) * M_PI / 180.0;
                const double ph = std::stod(r.at("lon_deg")) * M_PI / 180.0;
                const double rad = std::stod(r.at("radius_km")) * 1000.0;
                pos = {rad * std::sin(th) * std::cos(ph), rad * std::sin(th) * std::sin(ph),
                       rad * std::cos(th)};
                published = std::hypot(std::hypot(std::stod(r.at("X_nT")), std::stod(r.at("Y_nT"))),
                                       std::stod(r.at("Z_nT")));
                tolerance = 0.02;  // three components printed to 0.01 nT
                policy.allowHeight = true;
            } else {
                const geo::GeodeticPoint p{std::stod(r.at("lat_deg")), std::stod(r.at("lon_deg")),
                                           std::stod(r.at("height_km")) * 1000.0};
                const auto x = geo::geodeticToItrs(p);
                ASSERT_TRUE(x);
                pos = *x;
                published = std::stod(r.at("F_nT"));
            }
            FieldMagnitude m;
            ASSERT_EQ(field->magnitudeAtItrs(std::stod(r.at("decimal_year")), pos, m, policy),
                      FieldStatus::OK)
                << "line " << table.lineNumbers[k];
            const double d = std::fabs(m.F_nT - published);
            worst = std::max(worst, d);
            EXPECT_LE(d, tolerance) << "line " << table.lineNumbers[k];
            ++rows;
        }
        std::printf("[ %s ] %d published rows, max |F - F_published| = %.3g nT\n", name, rows,
                    worst);
        EXPECT_GE(rows, 9);
    }
}

TEST(OnePassSum, MagnitudeAtItrsGivesAtsItrsVector) {
    auto field = ReferenceField::load(dataDir(), "wmm2025");
    ASSERT_TRUE(field) << field.error().message;
    std::mt19937_64 rng(5);
    std::uniform_real_distribution<double> lat(-90.0, 90.0), lon(-180.0, 180.0), alt(0.0, 800000.0),
        year(2025.0, 2030.0);
    double worst = 0.0;
    for (int i = 0; i < 500; ++i) {
        const geo::GeodeticPoint p{lat(rng), lon(rng), alt(rng)};
        const double y = year(rng);
        FieldSample full;
        ASSERT_EQ(field->at(FieldQuery{y, p}, full), FieldStatus::OK);
        FieldMagnitude m;
        ASSERT_EQ(field->magnitudeAtItrs(y, *geo::geodeticToItrs(p), m), FieldStatus::OK);
        for (int k = 0; k < 3; ++k) {
            worst = std::max(worst, std::fabs(m.field_itrs_nT[static_cast<std::size_t>(k)] -
                                              full.field_itrs_nT[static_cast<std::size_t>(k)]));
        }
        EXPECT_NEAR(
            std::hypot(std::hypot(m.field_itrs_nT[0], m.field_itrs_nT[1]), m.field_itrs_nT[2]),
            m.F_nT, 1e-9);
    }
    // at() rotates NED into ITRS with the geodetic DCM; a few ulps of 60000 nT.
    EXPECT_LT(worst, 1e-8) << worst;
    std::printf("[ wmm2025 ] max |B_itrs one-pass - B_itrs at()| = %.3g nT\n", worst);
}

TEST(OnePassSum, TheLoaderUsesItForEveryShippedModel) {
    for (const char* name :
         {"wmm2015", "wmm2015v2", "wmm2020", "wmm2025", "wmmhr2025", "igrf13", "igrf14"}) {
        auto f = ReferenceField::load(dataDir(), name);
        ASSERT_TRUE(f) << f.error().message;
        EXPECT_TRUE(f->info().onePassSum) << name << ": the self-check at load rejected it";
    }
}

TEST(OnePassSum, AFileItDoesNotReadFallsBackToGeographicLib) {
    // GeographicLib strips a trailing "# comment" from a metadata line; OnePassSum's reader does
    // not, so it refuses the Radius below. The model must still load, evaluate with
    // GeographicLib's FieldGeocentric, and give the shipped model's value.
    const auto dir = test::freshDir("one_pass_fallback");
    std::string meta = test::readFile(dataDir() / "wmm2025.wmm");
    const auto at = meta.find("Radius          6371200");
    ASSERT_NE(at, std::string::npos);
    meta.insert(at + 23, "  # metres");
    test::writeFile(dir / "wmm2025.wmm", meta);
    test::writeFile(dir / "wmm2025.wmm.cof", test::readFile(dataDir() / "wmm2025.wmm.cof"));
    ASSERT_FALSE(OnePassSum::load(dir, "wmm2025"));
    auto odd = ReferenceField::load(dir, "wmm2025");
    ASSERT_TRUE(odd) << odd.error().message;
    EXPECT_FALSE(odd->info().onePassSum);
    const auto ref = ReferenceField::load(dataDir(), "wmm2025");
    ASSERT_TRUE(ref) << ref.error().message;
    EXPECT_TRUE(ref->info().onePassSum);
    FieldMagnitude a, b;
    const Eigen::Vector3d pos_m(6.9e6, 1.0e5, 2.0e5);
    ASSERT_EQ(odd->magnitudeAtItrs(2026.0, pos_m, a), FieldStatus::OK);
    ASSERT_EQ(ref->magnitudeAtItrs(2026.0, pos_m, b), FieldStatus::OK);
    EXPECT_NEAR(a.F_nT, b.F_nT, 1e-8);
    EXPECT_GT(a.F_nT, 20000.0);
}

TEST(OnePassSum, LoadErrorsNameTheFileAndTheKey) {
    const auto dir = test::freshDir("one_pass_errors");
    auto missing = OnePassSum::load(dir, "wmm2025");
    ASSERT_FALSE(missing);
    EXPECT_NE(missing.error().message.find("wmm2025.wmm"), std::string::npos)
        << missing.error().message;

    std::string meta = test::readFile(dataDir() / "wmm2025.wmm");
    const std::string cof = test::readFile(dataDir() / "wmm2025.wmm.cof");
    std::string badRadius = meta;
    badRadius.replace(badRadius.find("Radius          6371200"), 23, "Radius          63x1200");
    test::writeFile(dir / "wmm2025.wmm", badRadius);
    test::writeFile(dir / "wmm2025.wmm.cof", cof);
    auto r = OnePassSum::load(dir, "wmm2025");
    ASSERT_FALSE(r);
    EXPECT_NE(r.error().message.find("Radius '63x1200'"), std::string::npos) << r.error().message;

    std::string badId = meta;
    badId.replace(badId.find("ID              WMM2025A"), 24, "ID              WMM2025B");
    test::writeFile(dir / "wmm2025.wmm", badId);
    auto i = OnePassSum::load(dir, "wmm2025");
    ASSERT_FALSE(i);
    EXPECT_NE(i.error().message.find("ID does not match WMM2025B"), std::string::npos)
        << i.error().message;

    test::writeFile(dir / "wmm2025.wmm", meta);
    test::writeFile(dir / "wmm2025.wmm.cof", cof.substr(0, cof.size() / 2));
    auto t = OnePassSum::load(dir, "wmm2025");
    ASSERT_FALSE(t);
    EXPECT_NE(t.error().message.find("wmm2025.wmm.cof"), std::string::npos) << t.error().message;
}

}  // namespace
}  // namespace magcal::field
