#pragma once
/// @file one_pass_sum.hpp
/// @brief The geocentric field of a GeographicLib magnetic model in one Clenshaw pass.
///
/// Why: `GeographicLib::MagneticModel::FieldGeocentric` runs one full spherical-harmonic sum
/// for the main field and a second for its secular variation (a third for a constant part, as
/// in EMM), then adds them as B0 + t·B1. The sums are linear in the coefficients, so the same
/// field is the one sum of the combined coefficients C0 + t·C1. GeographicLib's own
/// `SphericalEngine::Value` with L = 2 coefficient sets (what `SphericalHarmonic1` uses) folds
/// the t·C1 term into the recursion: one Legendre/Clenshaw pass instead of two, about half the
/// work of the reference evaluation. The sum is still GeographicLib's; only the order of the
/// additions differs, so the result equals MagneticModel's to rounding (tested against
/// `FieldGeocentric` for every shipped model; the loader also checks it at load and keeps
/// MagneticModel when it does not agree).
///
/// The model is read from the same `NAME.wmm` + `NAME.wmm.cof` files GeographicLib read
/// (metadata keys and `SphericalEngine::coeff::readcoeffs`, the format of
/// https://geographiclib.sourceforge.io/C++/doc/magnetic.html). Multi-epoch models (IGRF) are
/// linear between epochs, as in MagneticModel: for each interval the loader stores the base
/// set C_n (plus any constant sets) and the rate set (C_{n+1} − C_n)/ΔEpoch, or the secular
/// variation after the last epoch, padded to the larger degree of the two.

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>

#include "core/result.hpp"

namespace magcal::field {

/// The largest |g| or |h| (any set, SV included) imported or loaded [nT, nT/yr]. Earth's largest
/// Gauss coefficient, g(1,0), is about 30 000 nT; a value far above this is a typo or a corrupt
/// file, and near 1e308 it makes the field and its SV overflow to infinity instead of failing.
inline constexpr double MAX_COEFFICIENT_nT = 1e6;
/// The largest `.wmm` metadata file read [bytes] (the shipped ones are about 1.5 kB).
inline constexpr std::uintmax_t MAX_WMM_METADATA_BYTES = 1U << 20;
/// The largest `.wmm.cof` file read [bytes] (wmmhr2025, degree 133, is 0.3 MB).
inline constexpr std::uintmax_t MAX_WMM_COF_BYTES = 64U << 20;

/// Checks the two files' sizes and the `.cof` file's layout before anything allocates what they
/// claim: both at most their cap, every set's (N, M) header a valid degree and order whose
/// coefficients fit in the bytes left, every coefficient finite and within MAX_COEFFICIENT_nT
/// (SV sets too), and NumModels + NumConstants + 1 (from the metadata) at
/// most the number of sets present. GeographicLib's reader would otherwise size its vectors
/// from a corrupt degree or NumModels (gigabytes) before noticing the file is short.
/// @return CORRUPT naming the file, the set and the sizes; NOT_FOUND when a file cannot be read
Result<void> checkModelFiles(const std::filesystem::path& metaPath,
                             const std::filesystem::path& cofPath);

/// The combined coefficient sets of one model, evaluated allocation-free and `const`.
class OnePassSum {
public:
    /// Reads `dir/NAME.wmm` (Radius, NumModels, NumConstants, Epoch, DeltaEpoch, Normalization,
    /// ID, ByteOrder) and `dir/NAME.wmm.cof`. Errors name the file and the bad key or value.
    static Result<OnePassSum> load(const std::filesystem::path& dir, const std::string& name);

    /// The field in geocentric Cartesian (ITRS) axes at an ITRS position [m], at a decimal year:
    /// what MagneticModel::FieldGeocentric returns as (BX, BY, BZ) [nT], from one pass.
    /// Times outside the model's epochs extrapolate as MagneticModel does (the caller checks).
    void fieldGeocentric(double t_year, double x_m, double y_m, double z_m, double& bx_nT,
                         double& by_nT, double& bz_nT) const noexcept;

    OnePassSum(OnePassSum&&) noexcept;
    OnePassSum& operator=(OnePassSum&&) noexcept;
    OnePassSum(const OnePassSum&) = delete;
    OnePassSum& operator=(const OnePassSum&) = delete;
    ~OnePassSum();

private:
    struct Impl;
    explicit OnePassSum(std::unique_ptr<Impl> impl) noexcept;
    std::unique_ptr<Impl> m_impl;
};

}  // namespace magcal::field
