/// @file fuzz_wmm_reader.cpp
/// @brief The model loader (lib/field/reference_field.* and one_pass_sum.*: GeographicLib's
/// MagneticModel plus our one-pass reader, both over NAME.wmm + NAME.wmm.cof). The input is
/// u16 n, then n bytes of `.wmm` metadata text, then the `.wmm.cof` bytes; both are written to a
/// scratch directory and loaded. Invariants: no crash, no exception, no allocation of what a
/// corrupt header claims (libFuzzer's malloc limit); an error names the model; a model that
/// loads gives a finite field at points inside its validity.

#include <cmath>
#include <string>

#include "field/reference_field.hpp"
#include "harness.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    using namespace magcal;
    fuzz::Input in(data, size);
    const std::size_t metaBytes = in.byte() | static_cast<std::size_t>(in.byte()) << 8U;
    const std::string_view meta = in.text(metaBytes);
    const std::string_view cof = in.rest();
    const std::string name = "fuzzmodel";
    const auto& dir = fuzz::scratchDir();
    fuzz::writeFile(dir / (name + ".wmm"), meta);
    fuzz::writeFile(dir / (name + ".wmm.cof"), cof);
    auto model = field::ReferenceField::load(dir, name);
    if (!model) {
        FUZZ_CHECK(fuzz::namesSource(model.error().message, name), model.error().message);
        return 0;
    }
    const field::ModelInfo& info = model->info();
    FUZZ_CHECK(info.minTime_year < info.maxTime_year && info.minHeight_m < info.maxHeight_m,
               "a model with empty validity loaded");
    const double years[] = {info.minTime_year, 0.5 * (info.minTime_year + info.maxTime_year),
                            info.maxTime_year};
    for (const double t : years) {
        for (const double lat : {-90.0, -30.0, 0.0, 60.0, 90.0}) {
            const double alt = std::fmax(info.minHeight_m, std::fmin(400000.0, info.maxHeight_m));
            field::FieldSample s;
            if (model->at({t, {lat, 120.0, alt}}, s) != field::FieldStatus::OK) {
                continue;
            }
            FUZZ_CHECK(std::isfinite(s.F_nT) && std::isfinite(s.field_itrs_nT[0]) &&
                           std::isfinite(s.dF_nT_per_yr),
                       "a loaded model gives a non-finite field inside its validity");
            field::FieldMagnitude m;
            if (model->magnitudeAt({t, {lat, 120.0, alt}}, m) == field::FieldStatus::OK) {
                FUZZ_CHECK(m.F_nT == s.F_nT, "magnitudeAt and at() disagree on F");
            }
        }
    }
    return 0;
}
