/// @file reference_error.cpp
/// @brief The sigma table of |B_ref| (reference_error.hpp).

#include "field/reference_error.hpp"

#include <cmath>
#include <cstdio>
#include <string>

namespace magcal::field {

namespace {
constexpr double MAX_SIGMA_NT = 1.0e5;

Result<void> checkOne(const char* key, double v) {
    if (!std::isfinite(v) || v < 0.0 || v > MAX_SIGMA_NT) {
        char buf[160];
        std::snprintf(buf, sizeof buf, "reference error %s = %.10g nT is not in 0 .. %.0f nT", key,
                      v, MAX_SIGMA_NT);
        return tl::unexpected<Error>(Error{ErrorCode::INVALID_ARGUMENT, buf});
    }
    return {};
}
}  // namespace

Result<void> validate(const ReferenceErrorConfig& cfg) {
    for (const auto& [key, v] :
         {std::pair{"wmm2015_F_nT", cfg.wmm2015_F_nT}, std::pair{"wmm2020_F_nT", cfg.wmm2020_F_nT},
          std::pair{"wmm2025_F_nT", cfg.wmm2025_F_nT}, std::pair{"other_F_nT", cfg.other_F_nT},
          std::pair{"additional_F_nT", cfg.additional_F_nT}}) {
        if (auto r = checkOne(key, v); !r) {
            return r;
        }
    }
    return {};
}

double sigmaF_nT(std::string_view name, const ReferenceErrorConfig& cfg) noexcept {
    double base = cfg.other_F_nT;
    if (name == "wmm2015" || name == "wmm2015v2") {
        base = cfg.wmm2015_F_nT;
    } else if (name == "wmm2020") {
        base = cfg.wmm2020_F_nT;
    } else if (name == "wmm2025" || name == "wmmhr2025") {
        base = cfg.wmm2025_F_nT;
    }
    return std::hypot(base, cfg.additional_F_nT);
}

}  // namespace magcal::field
