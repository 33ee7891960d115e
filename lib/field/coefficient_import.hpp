#pragma once
/// @file coefficient_import.hpp
/// @brief NOAA WMM `.COF` and IAGA `.SHC` coefficient texts → GeographicLib's `.wmm` metadata
/// and `.wmm.cof` binary, so that users can install the next model release themselves.
///
/// Pure: parsing takes the text, serialising returns bytes; the tool (`magcal field
/// import-cof`) reads and writes the files (temp file, then rename).
///
/// Format (data/wmm/README.md, "How the GeographicLib files were made"; GeographicLib's
/// "magneticformat" documentation): `.wmm.cof` is the 8-byte ID, then `NumModels + 1` sets of
/// `int32 N, int32 M`, the cosine coefficients C(n,m) for m = 0..M, n = m..N (C(0,0) = 0), and
/// the sine coefficients S(n,m) for m = 1..M, n = m..N, little-endian doubles; the last set is
/// the secular variation in nT/yr. Gauss coefficients are Schmidt semi-normalised already
/// (GeographicLib's default), so g → C and h → S unchanged; decimal text → nearest double.
/// - `.COF`: one main field and its SV; both sets have the file's full degree (as the shipped
///   wmm and wmmhr files).
/// - `.SHC`: one main field per epoch column except the last; the last column is the predicted
///   field at the end of the SV interval, and the SV is (last − previous) / Δt, computed in exact
///   decimal arithmetic when Δt divides a power of ten (Δt = 5 for IGRF). Each set's degree is
///   the largest degree with a nonzero coefficient (as GeographicLib stores IGRF).

#include <string>
#include <string_view>
#include <vector>

#include "core/result.hpp"
#include "field/one_pass_sum.hpp"

namespace magcal::field {

// MAX_COEFFICIENT_nT (one_pass_sum.hpp): the largest |g| or |h| imported, and loaded.
/// The largest |dg/dt| or |dh/dt| accepted [nT/yr]; Earth's are below 100 nT/yr.
inline constexpr double MAX_SECULAR_VARIATION_nT_per_yr = 1e4;

/// One set of Schmidt semi-normalised coefficients in GeographicLib's storage order.
struct CoefficientSet {
    int degree{0};          ///< N = M
    std::vector<double> C;  ///< [nT or nT/yr] (N+1)(N+2)/2 values, m-major: m = 0..N, n = m..N
    std::vector<double> S;  ///< [nT or nT/yr] N(N+1)/2 values: m = 1..N, n = m..N
};

/// A model ready to be written as GeographicLib files.
struct ImportedModel {
    std::string name;              ///< file stem, e.g. "wmm2025"
    std::string id;                ///< exactly 8 characters, shared by `.wmm` and `.wmm.cof`
    std::string description;       ///< metadata Description
    std::string url;               ///< metadata URL
    std::string publisher;         ///< metadata Publisher
    std::string releaseDate;       ///< YYYY-MM-DD or empty
    std::string sourceFile;        ///< the original file name, for the metadata comment
    std::string sourceHeader;      ///< the original header line, for the metadata comment
    double epoch_year{0.0};        ///< [yr] Epoch (first model)
    double deltaEpoch_year{5.0};   ///< [yr] DeltaEpoch between models
    double minTime_year{0.0};      ///< [yr] MinTime
    double maxTime_year{0.0};      ///< [yr] MaxTime
    double minHeight_m{-1000.0};   ///< [m] MinHeight
    double maxHeight_m{850000.0};  ///< [m] MaxHeight
    int numModels{1};              ///< NumModels: `sets` holds numModels + 1 sets (last is SV)
    std::vector<CoefficientSet> sets;
};

/// Parses NOAA's WMM coefficient text (`WMM.COF`, also WMMHR): a header line
/// `EPOCH MODEL-NAME MM/DD/YYYY`, rows `n m g h dg dh` and a closing row of 9s. Name and ID are
/// derived from the model token (`WMM-2025` → `wmm2025`/`WMM2025A`, `WMM-2015v2` →
/// `wmm2015v2`/`WMM2015B`, `WMMHR-2025` → `wmmhr2025`/`WMMHR25A`); validity is the epoch + 5 yr,
/// heights −1 km … 850 km.
/// @param[in] text the file's bytes
/// @param[in] fileName used in messages and the metadata comment
/// @return the model, or CORRUPT naming the file, line and text at fault
Result<ImportedModel> parseWmmCof(std::string_view text, std::string_view fileName);

/// Parses an IAGA `.SHC` text (IGRF-13/14 style): `#` comments, a line `NMIN NMAX NTIMES
/// ORDER STEPS TSTART TEND`, a line of NTIMES epochs, then rows `n m v1..vNTIMES` (a second row
/// for the same n, m > 0, or a row with negative m, holds h). The name defaults to the file stem
/// in lower case (`IGRF14.SHC` → `igrf14`, ID `IGRF14-A`); heights −1 km … 600 km.
Result<ImportedModel> parseIagaShc(std::string_view text, std::string_view fileName);

/// Parses either format, by the file name's extension (`.shc` case-insensitive) or content.
Result<ImportedModel> parseCoefficientFile(std::string_view text, std::string_view fileName);

/// Checks a model before writing: name valid, ID exactly 8 printable characters, sets =
/// numModels + 1, vector sizes match the degrees, all values finite and within
/// MAX_COEFFICIENT_nT (the last set, the SV: MAX_SECULAR_VARIATION_nT_per_yr), times ordered.
Result<void> validate(const ImportedModel& model);

/// The `.wmm` metadata text (format WMMF-2). `conversionDate` (YYYY-MM-DD, may be empty) is
/// passed in because lib/ has no clock.
std::string toWmmMetadata(const ImportedModel& model, std::string_view conversionDate);

/// The `.wmm.cof` bytes.
std::string toWmmCof(const ImportedModel& model);

}  // namespace magcal::field
