#pragma once
/// @file reference_error.hpp
/// @brief The reference-error model: the 1σ error of |B_ref| (F) that every sample carries, used
/// to weight samples (floor = sqrt(σ_sensor² + σ_ref²)).
///
/// Defaults are the WMM error-model F figures (calibration-notes.md §4.1, from the official
/// `WMM_UNCERTAINTY_*` constants): WMM2015 152 nT, WMM2020 145 nT, WMM2025 138 nT. Those are
/// built for users near the surface; at LEO the crustal part is small but external fields
/// dominate, so the figure is kept as the per-sample floor. Models without a published figure:
/// WMMHR2025 takes the WMM2025 figure (conservative: WMMHR adds crustal field, which at LEO is
/// only ~3 nT RMS); IGRF and imported models take `other_F_nT` (152 nT, the largest WMM figure).
/// `additional_F_nT` is added in quadrature to all of them, for external or spacecraft fields a
/// scenario knows about.

#include <string_view>

#include "core/result.hpp"

namespace magcal::field {

/// The configurable sigma table. The daemon's TOML config and the replay flags fill it.
struct ReferenceErrorConfig {
    double wmm2015_F_nT{152.0};   ///< [nT] wmm2015, wmm2015v2
    double wmm2020_F_nT{145.0};   ///< [nT] wmm2020
    double wmm2025_F_nT{138.0};   ///< [nT] wmm2025, wmmhr2025
    double other_F_nT{152.0};     ///< [nT] igrf13, igrf14 and any other (imported) model
    double additional_F_nT{0.0};  ///< [nT] added in quadrature to every figure above
};

/// Checks every figure: finite, ≥ 0 and ≤ 1e5 nT. The message names the field and value.
Result<void> validate(const ReferenceErrorConfig& cfg);

/// The 1σ of F [nT] for a model name under `cfg`: the table entry for the name, combined in
/// quadrature with `additional_F_nT`.
double sigmaF_nT(std::string_view modelName, const ReferenceErrorConfig& cfg = {}) noexcept;

}  // namespace magcal::field
