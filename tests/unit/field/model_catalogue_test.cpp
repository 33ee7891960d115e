/// @file model_catalogue_test.cpp
/// @brief Model choice by date, the boundary rule, the data search path, ModelSet and the
/// reference-error (sigma) table.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include "field/model_catalogue.hpp"
#include "field/reference_error.hpp"
#include "field_test_support.hpp"

namespace magcal::field {
namespace {

namespace fs = std::filesystem;
using test::dataDir;

std::string autoName(double t) {
    auto r = autoModelName(t);
    return r ? std::string(*r) : "error: " + r.error().message;
}

TEST(ModelCatalogue, AutoPicksTheModelValidAtTheTime) {
    EXPECT_EQ(autoName(2018.0), "wmm2015v2");
    EXPECT_EQ(autoName(2018.9), "wmm2015v2");
    EXPECT_EQ(autoName(2015.0), "wmm2015v2");
    EXPECT_EQ(autoName(2022.3), "wmm2020");
    EXPECT_EQ(autoName(2026.0), "wmm2025");
    EXPECT_EQ(autoName(2026.95), "wmm2025");
}

TEST(ModelCatalogue, BoundaryBelongsToTheNewModelAndTheLastEndIsInside) {
    EXPECT_EQ(autoName(2020.0), "wmm2020");
    EXPECT_EQ(autoName(2025.0), "wmm2025");
    EXPECT_EQ(autoName(std::nextafter(2025.0, 0.0)), "wmm2020");
    EXPECT_EQ(autoName(2030.0), "wmm2025");
}

TEST(ModelCatalogue, OutsideEveryAutomaticModelIsAnErrorNamingTheYear) {
    for (double t : {2014.99, 2030.01, 1990.0}) {
        auto r = autoModelName(t);
        ASSERT_FALSE(r) << t;
        EXPECT_EQ(r.error().code, ErrorCode::OUT_OF_RANGE);
        EXPECT_NE(r.error().message.find("igrf14"), std::string::npos) << r.error().message;
    }
    EXPECT_NE(autoModelName(2030.01).error().message.find("2030.01"), std::string::npos);
    EXPECT_EQ(autoModelName(std::numeric_limits<double>::quiet_NaN()).error().code,
              ErrorCode::INVALID_ARGUMENT);
}

TEST(ModelCatalogue, EveryEntryIsShippedAndMatchesItsFile) {
    ASSERT_EQ(catalogue().size(), 7U);
    for (const auto& e : catalogue()) {
        SCOPED_TRACE(std::string(e.name));
        auto m = ReferenceField::load(dataDir(), e.name);
        ASSERT_TRUE(m) << m.error().message;
        EXPECT_EQ(m->info().minTime_year, e.validFrom_year);
        EXPECT_EQ(m->info().maxTime_year, e.validTo_year);
        EXPECT_EQ(findCatalogueEntry(e.name), &e);
    }
    EXPECT_EQ(findCatalogueEntry("wmm2030"), nullptr);
    EXPECT_TRUE(findCatalogueEntry("wmm2025")->automatic);
    EXPECT_FALSE(findCatalogueEntry("wmmhr2025")->automatic);
    EXPECT_FALSE(findCatalogueEntry("igrf14")->automatic);
    EXPECT_FALSE(findCatalogueEntry("wmm2015")->automatic);
}

TEST(ModelSearchPath, OrderIsOverridesInstalledMagcalPathGeographicLibThenSourceForBuildTree) {
    const std::vector<fs::path> overrides{"/opt/a", "/opt/b", "/opt/a"};
    SearchEnvironment env;
    env.magcalModelPath = "/m/one::/m/two:/opt/b:";
    env.geographicLibMagneticPath = "/g/magnetic";
    const auto installed = modelSearchPath(overrides, env, ProgramLocation::INSTALLED);
    const std::vector<fs::path> expected{"/opt/a", "/opt/b", installedDataDir(),
                                         "/m/one", "/m/two", "/g/magnetic"};
    EXPECT_EQ(installed, expected)
        << "duplicates and the empty entries of MAGCAL_MODEL_PATH are dropped";
    const auto build = modelSearchPath(overrides, env, ProgramLocation::BUILD_TREE);
    ASSERT_EQ(build.size(), expected.size() + 1);
    EXPECT_TRUE(std::equal(expected.begin(), expected.end(), build.begin()));
    EXPECT_EQ(build.back(), sourceDataDir()) << "the source tree comes last, build tree only";
    EXPECT_EQ(sourceDataDir(), fs::path(MAGCAL_SOURCE_DIR) / "data" / "wmm");
    EXPECT_EQ(installedDataDir().filename(), "wmm");
    EXPECT_EQ(installedDataDir().parent_path().filename(), "magcal");
}

TEST(ModelSearchPath, InstalledProgramNeverSearchesTheSourceTree) {
    const auto path = modelSearchPath({}, SearchEnvironment{}, ProgramLocation::INSTALLED);
    ASSERT_EQ(path.size(), 2U);
    EXPECT_EQ(path[0], installedDataDir());
    EXPECT_EQ(path[1], fs::path("/usr/share/GeographicLib/magnetic"));
    EXPECT_EQ(std::find(path.begin(), path.end(), sourceDataDir()), path.end());
}

TEST(ModelSearchPath, GeographicLibDirectoryFollowsItsOwnVariables) {
    SearchEnvironment env;
    EXPECT_EQ(geographicLibMagneticDir(env), fs::path("/usr/share/GeographicLib/magnetic"));
    env.geographicLibData = "/data/gl";
    EXPECT_EQ(geographicLibMagneticDir(env), fs::path("/data/gl/magnetic"));
    env.geographicLibMagneticPath = "/mag/only";
    EXPECT_EQ(geographicLibMagneticDir(env), fs::path("/mag/only"))
        << "GEOGRAPHICLIB_MAGNETIC_PATH wins over GEOGRAPHICLIB_DATA, as in GeographicLib";
}

TEST(ModelSearchPath, EnvironmentComesFromTheInjectedLookup) {
    const std::map<std::string, std::string> vars{{"MAGCAL_MODEL_PATH", "/x:/y"},
                                                  {"GEOGRAPHICLIB_DATA", "/gd"}};
    const auto env = SearchEnvironment::from([&vars](const char* name) -> const char* {
        auto it = vars.find(name);
        return it == vars.end() ? nullptr : it->second.c_str();
    });
    EXPECT_EQ(env.magcalModelPath, "/x:/y");
    EXPECT_EQ(env.geographicLibMagneticPath, "");
    EXPECT_EQ(env.geographicLibData, "/gd");
}

TEST(ModelSearchPath, BuildTreeIsDecidedByTheExecutablesLocation) {
    EXPECT_TRUE(isUnder("/b/dev/tests/unit/x_test", "/b/dev"));
    EXPECT_TRUE(isUnder("/b/dev/magcal", "/b/dev/"));
    EXPECT_FALSE(isUnder("/b/dev", "/b/dev")) << "the directory itself is not a program in it";
    EXPECT_FALSE(isUnder("/b/dev2/magcal", "/b/dev")) << "a sibling with the same prefix";
    EXPECT_FALSE(isUnder("/usr/bin/magcal", "/b/dev"));
    EXPECT_FALSE(isUnder("/b/dev/../other/magcal", "/b/dev")) << "compared normalised";
    EXPECT_FALSE(isUnder("relative/magcal", "relative")) << "only absolute paths";
    // This test program is built in, and runs from, the build tree.
    EXPECT_EQ(runningFromBuildTree(), ProgramLocation::BUILD_TREE);
    const auto builtin = builtinDataDirs();
    ASSERT_EQ(builtin.size(), 2U);
    EXPECT_EQ(builtin[0], installedDataDir());
    EXPECT_EQ(builtin[1], sourceDataDir());
}

TEST(ModelSearchPath, MagcalModelPathIsSearchedBeforeGeographicLibs) {
    const auto first = test::freshDir("search-magcal-path");
    const auto second = test::freshDir("search-geographiclib");
    for (const auto& dir : {first, second}) {
        fs::copy_file(dataDir() / "wmm2025.wmm.cof", dir / "mymodel.wmm.cof");
        std::string meta = test::readFile(dataDir() / "wmm2025.wmm");
        meta.replace(meta.find("Name            wmm2025"), 23, "Name            mymodel");
        test::writeFile(dir / "mymodel.wmm", meta);
    }
    SearchEnvironment env;
    env.magcalModelPath = first.string();
    env.geographicLibMagneticPath = second.string();
    const auto path = modelSearchPath({}, env, ProgramLocation::INSTALLED);
    auto found = findModelDir("mymodel", path);
    ASSERT_TRUE(found) << found.error().message;
    EXPECT_EQ(*found, first);
    env.magcalModelPath.clear();
    found = findModelDir("mymodel", modelSearchPath({}, env, ProgramLocation::INSTALLED));
    ASSERT_TRUE(found) << found.error().message;
    EXPECT_EQ(*found, second);
}

TEST(ModelSearchPath, FirstDirectoryHoldingTheModelWins) {
    const auto dir = test::freshDir("search");
    // An imported model that exists only in the override directory.
    fs::copy_file(dataDir() / "wmm2025.wmm.cof", dir / "mymodel.wmm.cof");
    std::string meta = test::readFile(dataDir() / "wmm2025.wmm");
    meta.replace(meta.find("Name            wmm2025"), 23, "Name            mymodel");
    test::writeFile(dir / "mymodel.wmm", meta);
    const std::vector<fs::path> overrides{"/nonexistent/magcal", dir};
    const auto path = modelSearchPath(overrides, "");
    auto found = findModelDir("mymodel", path);
    ASSERT_TRUE(found) << found.error().message;
    EXPECT_EQ(*found, dir);
    auto shipped = findModelDir("wmm2020", path);
    ASSERT_TRUE(shipped);
    // From the build tree: the installed directory when this machine has magcal installed
    // there, the source tree otherwise.
    EXPECT_EQ(*shipped, fs::exists(installedDataDir() / "wmm2020.wmm") ? installedDataDir()
                                                                       : sourceDataDir());
    auto missing = findModelDir("wmm2035", path);
    ASSERT_FALSE(missing);
    EXPECT_EQ(missing.error().code, ErrorCode::NOT_FOUND);
    EXPECT_NE(missing.error().message.find("wmm2035.wmm"), std::string::npos);
    EXPECT_NE(missing.error().message.find("/nonexistent/magcal"), std::string::npos);
    auto loaded = loadModel("mymodel", path);
    ASSERT_TRUE(loaded) << loaded.error().message;
    EXPECT_EQ(loaded->info().sigmaF_nT, 152.0) << "an unknown model takes other_F_nT";
}

TEST(ModelSet, AutoChoosesPerSampleByDate) {
    const std::vector<fs::path> dirs{dataDir()};
    auto set = ModelSet::load("auto", dirs);
    ASSERT_TRUE(set) << set.error().message;
    EXPECT_TRUE(set->isAutomatic());
    ASSERT_EQ(set->models().size(), 3U);
    struct Case {
        double t;
        const char* model;
        double sigma;
    };
    for (const Case& c : {Case{2018.0, "wmm2015v2", 152.0}, Case{2020.0, "wmm2020", 145.0},
                          Case{2025.0, "wmm2025", 138.0}, Case{2026.0, "wmm2025", 138.0}}) {
        FieldSample s;
        ASSERT_EQ(set->at({c.t, {10, 20, 500e3}}, s), FieldStatus::OK) << c.t;
        ASSERT_NE(s.model, nullptr);
        EXPECT_EQ(s.model->name, c.model) << c.t;
        EXPECT_EQ(s.sigmaF_nT, c.sigma) << c.t;
    }
    FieldSample s;
    const FieldQuery early{2014.0, {0, 0, 0}};
    EXPECT_EQ(set->at(early, s), FieldStatus::NO_MODEL_FOR_TIME);
    const Error e = set->describe(FieldStatus::NO_MODEL_FOR_TIME, early);
    EXPECT_NE(e.message.find("2014"), std::string::npos) << e.message;
    // Extrapolation in time picks the nearest model and flags it.
    ASSERT_EQ(set->at({2031.0, {0, 0, 0}}, s, {true, false}), FieldStatus::OK);
    EXPECT_EQ(s.model->name, "wmm2025");
    EXPECT_EQ(s.warnings, WARN_TIME_EXTRAPOLATED);
    ASSERT_EQ(set->at({2014.0, {0, 0, 0}}, s, {true, false}), FieldStatus::OK);
    EXPECT_EQ(s.model->name, "wmm2015v2");
    EXPECT_EQ(set->at({2026.0, {0, 0, 900e3}}, s), FieldStatus::HEIGHT_ABOVE_MODEL);
    EXPECT_EQ(set->at({std::nan(""), {0, 0, 0}}, s), FieldStatus::NON_FINITE_INPUT);
}

TEST(ModelSet, NamedModelIsUsedAtEveryTimeItCovers) {
    const std::vector<fs::path> dirs{dataDir()};
    auto set = ModelSet::load("igrf14", dirs);
    ASSERT_TRUE(set) << set.error().message;
    EXPECT_FALSE(set->isAutomatic());
    FieldSample s;
    ASSERT_EQ(set->at({1950.0, {10, 20, 300e3}}, s), FieldStatus::OK);
    EXPECT_EQ(s.model->name, "igrf14");
    EXPECT_EQ(set->at({2031.0, {10, 20, 300e3}}, s), FieldStatus::TIME_AFTER_MODEL);
    EXPECT_EQ(set->at({2026.0, {10, 20, 700e3}}, s), FieldStatus::HEIGHT_ABOVE_MODEL)
        << "igrf14's metadata limits heights to 600 km";
}

TEST(ModelSet, LoadErrorsNameTheFile) {
    const std::vector<fs::path> dirs{"/nonexistent/magcal-data"};
    auto set = ModelSet::load("auto", dirs);
    ASSERT_FALSE(set);
    EXPECT_EQ(set.error().code, ErrorCode::NOT_FOUND);
    EXPECT_NE(set.error().message.find("wmm2015v2.wmm"), std::string::npos) << set.error().message;
    auto bad = ModelSet::load("no/such", std::vector<fs::path>{dataDir()});
    ASSERT_FALSE(bad);
    EXPECT_EQ(bad.error().code, ErrorCode::INVALID_ARGUMENT);
}

TEST(ReferenceError, DefaultsAreTheWmmErrorModelFigures) {
    EXPECT_EQ(sigmaF_nT("wmm2015"), 152.0);
    EXPECT_EQ(sigmaF_nT("wmm2015v2"), 152.0);
    EXPECT_EQ(sigmaF_nT("wmm2020"), 145.0);
    EXPECT_EQ(sigmaF_nT("wmm2025"), 138.0);
    EXPECT_EQ(sigmaF_nT("wmmhr2025"), 138.0);
    EXPECT_EQ(sigmaF_nT("igrf14"), 152.0);
    EXPECT_EQ(sigmaF_nT("anything"), 152.0);
}

TEST(ReferenceError, IsConfigurableAndAddsInQuadrature) {
    ReferenceErrorConfig cfg;
    cfg.wmm2025_F_nT = 90.0;
    cfg.additional_F_nT = 120.0;
    EXPECT_DOUBLE_EQ(sigmaF_nT("wmm2025", cfg), 150.0);
    EXPECT_DOUBLE_EQ(sigmaF_nT("wmm2020", cfg), std::hypot(145.0, 120.0));
    auto set = ModelSet::load("wmm2025", std::vector<fs::path>{dataDir()}, cfg);
    ASSERT_TRUE(set);
    FieldSample s;
    ASSERT_EQ(set->at({2026.0, {0, 0, 0}}, s), FieldStatus::OK);
    EXPECT_DOUBLE_EQ(s.sigmaF_nT, 150.0);
}

TEST(ReferenceError, ValidateNamesTheBadKey) {
    EXPECT_TRUE(validate(ReferenceErrorConfig{}));
    ReferenceErrorConfig cfg;
    cfg.wmm2020_F_nT = -1.0;
    auto r = validate(cfg);
    ASSERT_FALSE(r);
    EXPECT_NE(r.error().message.find("wmm2020_F_nT"), std::string::npos) << r.error().message;
    cfg = {};
    cfg.additional_F_nT = std::numeric_limits<double>::infinity();
    EXPECT_FALSE(validate(cfg));
    EXPECT_FALSE(ModelSet::load("wmm2025", std::vector<fs::path>{dataDir()}, cfg));
}

}  // namespace
}  // namespace magcal::field
