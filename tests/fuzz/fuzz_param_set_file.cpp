/// @file fuzz_param_set_file.cpp
/// @brief What `magcal command load FILE[#SELECTOR]` reads (tools/magcal/param_set_file.*): the
/// replay report JSON, `magcal params --json` output (one object or an array), a bare ParamSet
/// object, or a SET string, through paramSetFromText, the function loadParamSetFile calls on
/// the file's bytes. The first bytes choose the selector and --sensor.
/// Invariants: no exception escapes (a JSON type error was "internal error"), an error names the
/// file, and an accepted set has finite numbers, a known model and at most HK_MAX_TERMS terms.

#include <cmath>
#include <optional>
#include <string>

#include "harness.hpp"
#include "param_set_file.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    using namespace magcal;
    fuzz::Input in(data, size);
    const std::uint8_t flags = in.byte();
    const std::string selector(in.text(flags & 15U));  // 0..15 bytes after '#'
    std::optional<std::uint32_t> sensor;
    if ((flags & 16U) != 0) {
        sensor = in.byte() % 4U;
    }
    const std::string name = "fuzz.json";
    auto set = cli::paramSetFromText(in.rest(), selector, sensor, name);
    if (!set) {
        FUZZ_CHECK(fuzz::namesSource(set.error().message, name), set.error().message);
        return 0;
    }
    FUZZ_CHECK(set->model == magcal_MODEL_BIAS || set->model == magcal_MODEL_DIAG ||
                   set->model == magcal_MODEL_SYM,
               "an accepted set without a known model");
    for (double v : set->matrix) {
        FUZZ_CHECK(std::isfinite(v), "an accepted set with a non-finite matrix entry");
    }
    for (double v : set->offset_S_nT) {
        FUZZ_CHECK(std::isfinite(v), "an accepted set with a non-finite offset");
    }
    for (double v : set->hk_coeff_S_nT_per_unit) {
        FUZZ_CHECK(std::isfinite(v), "an accepted set with a non-finite hk coefficient");
    }
    return 0;
}
