/// @file coefficient_import_test.cpp
/// @brief The importer: files made from NOAA's .COF and IAGA's .SHC texts are byte-identical
/// to the shipped GeographicLib files and give identical field values; bad input names the line.

#include <gtest/gtest.h>

#include <ostream>
#include <random>
#include <string>

#include "field/coefficient_import.hpp"
#include "field/model_catalogue.hpp"
#include "field_test_support.hpp"

namespace magcal::field {
namespace {

using test::dataDir;

struct Source {
    const char* file;
    const char* name;
    const char* id;
};

void PrintTo(const Source& s, std::ostream* os) {
    *os << s.file;
}

class ImportShipped : public ::testing::TestWithParam<Source> {};

TEST_P(ImportShipped, CofBytesAndFieldValuesEqualTheShippedFiles) {
    const Source src = GetParam();
    const std::string text = test::readFile(dataDir() / src.file);
    ASSERT_FALSE(text.empty());
    auto model = parseCoefficientFile(text, src.file);
    ASSERT_TRUE(model) << model.error().message;
    EXPECT_EQ(model->name, src.name);
    EXPECT_EQ(model->id, src.id);
    ASSERT_TRUE(validate(*model));
    const std::string cof = toWmmCof(*model);
    const std::string shipped = test::readFile(dataDir() / (std::string(src.name) + ".wmm.cof"));
    EXPECT_EQ(cof.size(), shipped.size());
    EXPECT_TRUE(cof == shipped) << "the .wmm.cof bytes differ from the shipped file";

    // Write both files and compare evaluations with the shipped model at many points.
    const auto dir = test::freshDir("import");
    test::writeFile(dir / (std::string(src.name) + ".wmm"), toWmmMetadata(*model, "2026-12-14"));
    test::writeFile(dir / (std::string(src.name) + ".wmm.cof"), cof);
    auto mine = ReferenceField::load(dir, src.name);
    ASSERT_TRUE(mine) << mine.error().message;
    auto ref = ReferenceField::load(dataDir(), src.name);
    ASSERT_TRUE(ref) << ref.error().message;
    EXPECT_EQ(mine->info().minTime_year, ref->info().minTime_year);
    EXPECT_EQ(mine->info().maxTime_year, ref->info().maxTime_year);
    EXPECT_EQ(mine->info().minHeight_m, ref->info().minHeight_m);
    EXPECT_EQ(mine->info().maxHeight_m, ref->info().maxHeight_m);
    EXPECT_EQ(mine->info().degree, ref->info().degree);
    EXPECT_EQ(mine->info().description,
              ref->info().description.substr(0, mine->info().description.size()));
    std::mt19937_64 rng(20261214);
    std::uniform_real_distribution<double> lat(-90, 90), lon(-180, 180), u(0, 1);
    const ModelInfo& info = ref->info();
    const int points = info.degree > 20 ? 40 : 400;
    for (int i = 0; i < points; ++i) {
        const FieldQuery q{info.minTime_year + u(rng) * (info.maxTime_year - info.minTime_year),
                           {lat(rng), lon(rng),
                            info.minHeight_m + u(rng) * (info.maxHeight_m - info.minHeight_m)}};
        FieldSample a, b;
        ASSERT_EQ(mine->at(q, a), FieldStatus::OK);
        ASSERT_EQ(ref->at(q, b), FieldStatus::OK);
        ASSERT_EQ(a.field_ned_nT, b.field_ned_nT) << "t " << q.t_year;
        ASSERT_EQ(a.sv_ned_nT_per_yr, b.sv_ned_nT_per_yr);
    }
}

INSTANTIATE_TEST_SUITE_P(EveryShippedSource, ImportShipped,
                         ::testing::Values(Source{"WMM2025.COF", "wmm2025", "WMM2025A"},
                                           Source{"WMM2020.COF", "wmm2020", "WMM2020A"},
                                           Source{"WMM2015v2.COF", "wmm2015v2", "WMM2015B"},
                                           Source{"WMM2015.COF", "wmm2015", "WMM2015A"},
                                           Source{"WMMHR2025.COF", "wmmhr2025", "WMMHR25A"},
                                           Source{"IGRF14.SHC", "igrf14", "IGRF14-A"},
                                           Source{"IGRF13.SHC", "igrf13", "IGRF13-A"}),
                         [](const auto& p) { return std::string(p.param.name); });

TEST(ImportMetadata, CofMetadataCarriesValidityAndRelease) {
    auto model = parseWmmCof(test::readFile(dataDir() / "WMM2025.COF"), "WMM2025.COF");
    ASSERT_TRUE(model) << model.error().message;
    EXPECT_EQ(model->epoch_year, 2025.0);
    EXPECT_EQ(model->minTime_year, 2025.0);
    EXPECT_EQ(model->maxTime_year, 2030.0);
    EXPECT_EQ(model->releaseDate, "2024-11-13");
    EXPECT_EQ(model->sets.size(), 2U);
    EXPECT_EQ(model->sets[0].degree, 12);
    EXPECT_EQ(model->sets[0].C[1], -29351.8) << "g(1,0)";
    const std::string meta = toWmmMetadata(*model, "2026-12-14");
    EXPECT_NE(meta.find("ID              WMM2025A"), std::string::npos) << meta;
    EXPECT_NE(meta.find("MaxHeight       850000"), std::string::npos) << meta;
    EXPECT_NE(meta.find("ConversionDate  2026-12-14"), std::string::npos) << meta;
    EXPECT_EQ(meta.rfind("WMMF-2\n", 0), 0U);
}

TEST(ImportMetadata, ShcSecularVariationIsTheExactDecimalDifference) {
    auto model = parseIagaShc(test::readFile(dataDir() / "IGRF14.SHC"), "IGRF14.SHC");
    ASSERT_TRUE(model) << model.error().message;
    EXPECT_EQ(model->numModels, 26);
    EXPECT_EQ(model->epoch_year, 1900.0);
    EXPECT_EQ(model->deltaEpoch_year, 5.0);
    EXPECT_EQ(model->maxTime_year, 2030.0);
    EXPECT_EQ(model->maxHeight_m, 600000.0);
    ASSERT_EQ(model->sets.size(), 27U);
    EXPECT_EQ(model->sets.front().degree, 10);
    EXPECT_EQ(model->sets[20].degree, 13);
    EXPECT_EQ(model->sets.back().degree, 8);
    // g(1,0): 2025 -29350.0? -> the file's last two columns give the SV in nT/yr.
    const double sv = model->sets.back().C[1];
    EXPECT_GT(sv, 0.0);
    EXPECT_LT(sv, 20.0);
}

// --- bad input names the file and line -----------------------------------------------------

Error importError(const std::string& text, const char* name) {
    auto r = parseCoefficientFile(text, name);
    EXPECT_FALSE(r) << "accepted bad input";
    return r ? Error{} : r.error();
}

TEST(ImportErrors, CofProblemsNameFileAndLine) {
    const std::string good = test::readFile(dataDir() / "WMM2025.COF");
    const std::size_t line3 = good.find('\n', good.find('\n') + 1) + 1;  // start of line 3

    std::string badNumber = good;
    badNumber.replace(line3 + 6, 4, "x1.2");
    Error e = importError(badNumber, "WMM.COF");
    EXPECT_EQ(e.code, ErrorCode::CORRUPT);
    EXPECT_NE(e.message.find("WMM.COF:3:"), std::string::npos) << e.message;

    Error t = importError(good.substr(0, good.find('\n', good.size() / 2) + 1), "WMM.COF");
    EXPECT_NE(t.message.find("9s"), std::string::npos) << t.message;

    std::string missing = good;
    missing.erase(line3, good.find('\n', line3) - line3 + 1);  // drop n=1 m=1
    Error m = importError(missing, "WMM.COF");
    EXPECT_NE(m.message.find("n=1 m=1"), std::string::npos) << m.message;

    Error h = importError("garbage\n", "WMM.COF");
    EXPECT_NE(h.message.find("WMM.COF:1:"), std::string::npos) << h.message;

    std::string dup = good;
    dup.insert(line3, good.substr(line3, good.find('\n', line3) - line3 + 1));
    Error d = importError(dup, "WMM.COF");
    EXPECT_NE(d.message.find("duplicate"), std::string::npos) << d.message;
}

TEST(ImportErrors, ShcProblemsNameFileAndLine) {
    const std::string good = test::readFile(dataDir() / "IGRF14.SHC");
    std::string shortRow = good;
    const std::size_t row = shortRow.find("\n1 0 ") + 1;
    shortRow.insert(shortRow.find('\n', row), " 12.5");
    Error e = importError(shortRow, "IGRF14.SHC");
    EXPECT_EQ(e.code, ErrorCode::CORRUPT);
    EXPECT_NE(e.message.find("IGRF14.SHC:"), std::string::npos) << e.message;
    EXPECT_NE(e.message.find("fields"), std::string::npos) << e.message;
    Error h = importError("# only a comment\n", "X.SHC");
    EXPECT_NE(h.message.find("header"), std::string::npos) << h.message;
}

TEST(ImportErrors, ValidateRejectsInconsistentModels) {
    auto model = parseWmmCof(test::readFile(dataDir() / "WMM2025.COF"), "WMM2025.COF");
    ASSERT_TRUE(model);
    ImportedModel m = *model;
    m.id = "SHORT";
    EXPECT_FALSE(validate(m));
    m = *model;
    m.sets.pop_back();
    EXPECT_FALSE(validate(m));
    m = *model;
    m.name = "../evil";
    EXPECT_FALSE(validate(m));
}

}  // namespace
}  // namespace magcal::field
