/// @file fuzz_coefficient_import.cpp
/// @brief `magcal field import-cof` (lib/field/coefficient_import.*): NOAA .COF and IAGA .SHC
/// texts through parseCoefficientFile (the file name, from the first byte, picks the format),
/// validate, and the GeographicLib files it writes. A model that validates is written to a
/// scratch directory and loaded back as import-cof does; a model that loads must give a finite
/// field inside its validity (a 1e308 nT coefficient used to import and then print SV = -inf).

#include <cmath>
#include <string>

#include "field/coefficient_import.hpp"
#include "field/reference_field.hpp"
#include "harness.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    using namespace magcal;
    fuzz::Input in(data, size);
    static constexpr const char* NAMES[] = {"WMM.COF", "IGRF14.SHC", "model.txt", "x.shc"};
    const std::uint8_t flags = in.byte();
    const std::string fileName = NAMES[flags % 4U];
    auto model = field::parseCoefficientFile(in.rest(), fileName);
    if (!model) {
        FUZZ_CHECK(fuzz::namesSource(model.error().message, fileName), model.error().message);
        return 0;
    }
    if (auto v = field::validate(*model); !v) {
        FUZZ_CHECK(!v.error().message.empty(), "an empty validation error");
        return 0;
    }
    const std::string cof = field::toWmmCof(*model);
    std::size_t expected = 8;
    for (const auto& s : model->sets) {
        expected += 8 + 8 * (s.C.size() + s.S.size());
    }
    FUZZ_CHECK(cof.size() == expected, "the .cof size does not match the sets");
    FUZZ_CHECK(cof.compare(0, 8, model->id) == 0, "the .cof does not start with the ID");
    const std::string meta = field::toWmmMetadata(*model, "2026-12-21");
    FUZZ_CHECK(meta.find("ID              " + model->id) != std::string::npos,
               "the metadata does not carry the ID");

    // As import-cof: write both files and read them back through GeographicLib.
    const auto& dir = fuzz::scratchDir();
    fuzz::writeFile(dir / (model->name + ".wmm.cof"), cof);
    fuzz::writeFile(dir / (model->name + ".wmm"), meta);
    auto loaded = field::ReferenceField::load(dir, model->name);
    std::error_code ec;
    std::filesystem::remove(dir / (model->name + ".wmm.cof"), ec);
    std::filesystem::remove(dir / (model->name + ".wmm"), ec);
    if (!loaded) {
        FUZZ_CHECK(fuzz::namesSource(loaded.error().message, model->name), loaded.error().message);
        return 0;
    }
    const field::ModelInfo& info = loaded->info();
    const double midYear = 0.5 * (info.minTime_year + info.maxTime_year);
    for (const double lat : {-89.0, 0.0, 45.0}) {
        field::FieldSample s;
        const field::FieldQuery q{midYear, {lat, 10.0, 400000.0}};
        if (loaded->at(q, s) == field::FieldStatus::OK) {
            FUZZ_CHECK(std::isfinite(s.F_nT) && std::isfinite(s.dF_nT_per_yr) &&
                           std::isfinite(s.sv_ned_nT_per_yr[0]),
                       "model " + model->name + " imported, but its field is not finite");
        }
    }
    return 0;
}
