/// @file main.cpp
/// @brief A minimal ground-simulator program built against an installed magcal: loads WMM2025
/// through the installed search path and evaluates the field at a NOAA test point.
/// Exit 0 when the field matches NOAA's value, 1 otherwise (with the reason on stderr).

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "field/model_catalogue.hpp"
#include "field/reference_field.hpp"

int main(int argc, char** argv) {
    namespace field = magcal::field;
    // Where the test installed magcal's data (passed as MAGCAL_MODEL_PATH too, which the search
    // path must honour: this binary lies outside magcal's build tree).
    const std::string expectedDir = argc > 1 ? argv[1] : "";
    if (field::runningFromBuildTree() != field::ProgramLocation::INSTALLED) {
        std::fprintf(stderr, "consumer: expected to run outside magcal's build tree\n");
        return 1;
    }
    const auto dirs = field::modelSearchPath({}, field::SearchEnvironment::from(std::getenv),
                                             field::ProgramLocation::INSTALLED);
    auto dir = field::findModelDir("wmm2025", dirs);
    if (!dir) {
        std::fprintf(stderr, "consumer: %s\n", dir.error().message.c_str());
        return 1;
    }
    if (!expectedDir.empty() && dir->string() != expectedDir) {
        std::fprintf(stderr, "consumer: wmm2025 found in %s, expected %s\n", dir->c_str(),
                     expectedDir.c_str());
        return 1;
    }
    auto model = field::loadModel("wmm2025", dirs);
    if (!model) {
        std::fprintf(stderr, "consumer: %s\n", model.error().message.c_str());
        return 1;
    }
    // NOAA WMM2025 report table (data/wmm/wmm2025_test_values.csv): 2025.0, 0 km, 80 N 0 E:
    // X 6521.6, Y 145.9, Z 54791.5, F 55178.5 nT (rounded to 0.1 nT).
    field::FieldSample s;
    if (model->at({2025.0, {80.0, 0.0, 0.0}}, s) != field::FieldStatus::OK) {
        std::fprintf(stderr, "consumer: evaluation failed\n");
        return 1;
    }
    const double expected[4] = {6521.6, 145.9, 54791.5, 55178.5};
    const double got[4] = {s.field_ned_nT[0], s.field_ned_nT[1], s.field_ned_nT[2], s.F_nT};
    bool ok = true;
    for (int i = 0; i < 4; ++i) {
        ok = ok && std::fabs(got[i] - expected[i]) <= 0.051;
    }
    std::printf(
        "consumer: wmm2025 from %s at 2025.0 80N 0E 0 km: X %.1f Y %.1f Z %.1f F %.1f nT "
        "(NOAA 6521.6 145.9 54791.5 55178.5) %s\n",
        dir->c_str(), got[0], got[1], got[2], got[3], ok ? "ok" : "MISMATCH");
    return ok ? 0 : 1;
}
