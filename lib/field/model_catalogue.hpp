#pragma once
/// @file model_catalogue.hpp
/// @brief Which model to use: the catalogue of shipped models, the choice by date, where the
/// data files are searched, and `ModelSet`, the loaded models a stream of samples uses.
///
/// **Choice by date (`--model auto`).** The automatic candidates are the main-field WMM
/// releases `wmm2015v2` [2015.0, 2020.0], `wmm2020` [2020.0, 2025.0] and `wmm2025`
/// [2025.0, 2030.0]. The *newest* release whose closed interval contains the time wins, so a
/// boundary belongs to the new model: exactly 2020.0 → wmm2020, exactly 2025.0 → wmm2025; and
/// 2030.0 (the end of the last interval) → wmm2025. 2018 → wmm2015v2 (the better model of the
/// field; `wmm2015`, the original release, is available by name to reproduce 2018 software),
/// 2026 → wmm2025. Before 2015.0 or after 2030.0 no automatic model exists: choose one by name
/// (`igrf14` covers 1900–2030). `wmmhr2025`, `igrf13` and `igrf14` are chosen by name only.
///
/// **Search order of the data directory** (first directory holding `NAME.wmm` wins, per model):
///   1. the explicit overrides, in the caller's order (CLI `--model-dir DIR`, then the daemon's
///      config key);
///   2. the installed data directory (`<prefix>/share/magcal/wmm`, package magcal-data), so an
///      installed program uses the models it was installed with;
///   3. `$MAGCAL_MODEL_PATH`, directories separated by ':' (models the package does not ship);
///   4. GeographicLib's magnetic directory: `$GEOGRAPHICLIB_MAGNETIC_PATH`, else
///      `$GEOGRAPHICLIB_DATA/magnetic`, else GeographicLib's compiled-in default
///      (`/usr/share/GeographicLib/magnetic` on Debian, where geographiclib-get-magnetic puts
///      models);
///   5. the source tree's `data/wmm`, only for a program running from this build tree (its
///      executable lies under the CMake binary directory), so the build tree works with no
///      install step and an installed program never reads a source tree.
/// lib/ reads no environment: the caller passes the variables' values in (`SearchEnvironment`,
/// filled by an injected lookup such as `std::getenv`). Where the program runs from is read
/// from `/proc/self/exe` (`runningFromBuildTree`): locating the model files is part of loading
/// them, the only I/O lib/field does.

#include <cstdint>
#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "core/result.hpp"
#include "field/reference_error.hpp"
#include "field/reference_field.hpp"

namespace magcal::field {

/// One model the project knows by name.
struct CatalogueEntry {
    std::string_view name;         ///< file stem, e.g. "wmm2025"
    double validFrom_year;         ///< [yr] start of validity (informational; files rule)
    double validTo_year;           ///< [yr] end of validity
    bool automatic;                ///< candidate for `auto`
    std::string_view description;  ///< one line for `--help` and docs
};

/// Every model shipped in data/wmm, oldest first.
std::span<const CatalogueEntry> catalogue() noexcept;

/// The catalogue entry of `name`, or null.
const CatalogueEntry* findCatalogueEntry(std::string_view name) noexcept;

/// The automatic model for a decimal year (boundary rule in the file comment).
/// @return the name, or OUT_OF_RANGE naming the year and the covered span (NaN/inf:
///         INVALID_ARGUMENT)
Result<std::string_view> autoModelName(double t_year);

/// The environment variables of the search path, as read by the caller.
struct SearchEnvironment {
    std::string magcalModelPath;            ///< $MAGCAL_MODEL_PATH: directories separated by ':'
    std::string geographicLibMagneticPath;  ///< $GEOGRAPHICLIB_MAGNETIC_PATH: one directory
    std::string geographicLibData;          ///< $GEOGRAPHICLIB_DATA: its `magnetic/` is searched

    /// Fills the three fields with `lookup(NAME)` (null or empty = unset), e.g.
    /// `SearchEnvironment::from(std::getenv)` in a program, a map in a test.
    template <class Lookup>
    static SearchEnvironment from(Lookup&& lookup) {
        auto get = [&lookup](const char* name) {
            const char* v = lookup(name);
            return std::string(v != nullptr ? v : "");
        };
        return {get("MAGCAL_MODEL_PATH"), get("GEOGRAPHICLIB_MAGNETIC_PATH"),
                get("GEOGRAPHICLIB_DATA")};
    }
};

/// Where the running program lies, which decides whether the source tree is searched.
enum class ProgramLocation : std::uint8_t {
    INSTALLED,   ///< anywhere but the build tree: never the source tree
    BUILD_TREE,  ///< under the CMake binary directory: the source tree's data/wmm last
};

/// The search path of the file comment: `overrides` (in order), the installed data directory,
/// `$MAGCAL_MODEL_PATH`, GeographicLib's magnetic directory, and the source tree's data/wmm for
/// a build-tree program. Duplicates and empty entries are dropped; nothing is checked for
/// existence here.
std::vector<std::filesystem::path> modelSearchPath(std::span<const std::filesystem::path> overrides,
                                                   const SearchEnvironment& env,
                                                   ProgramLocation where);

/// `modelSearchPath(overrides, {"", envMagneticPath, ""}, runningFromBuildTree())`: the form for
/// callers that read only GEOGRAPHICLIB_MAGNETIC_PATH (they do not see MAGCAL_MODEL_PATH; the
/// three-argument form with `SearchEnvironment::from(std::getenv)` does).
std::vector<std::filesystem::path> modelSearchPath(std::span<const std::filesystem::path> overrides,
                                                   std::string_view envMagneticPath);

/// GeographicLib's magnetic directory for `env` (item 4 of the search order).
std::filesystem::path geographicLibMagneticDir(const SearchEnvironment& env);

/// The installed data directory compiled in: `<prefix>/share/magcal/wmm`.
std::filesystem::path installedDataDir();

/// The source tree's data directory compiled in: `<source>/data/wmm` (build-tree programs only).
std::filesystem::path sourceDataDir();

/// True when `executable` lies lexically under `binaryDir` (both absolute).
bool isUnder(const std::filesystem::path& executable, const std::filesystem::path& binaryDir);

/// Where this process's executable (`/proc/self/exe`) lies relative to the CMake binary
/// directory compiled in; INSTALLED when it cannot be read.
ProgramLocation runningFromBuildTree();

/// The compiled-in data directories this program searches: {installed} or, from the build
/// tree, {installed, source tree}.
std::vector<std::filesystem::path> builtinDataDirs();

/// The first directory of `dirs` that holds `name.wmm`.
/// @return it, or NOT_FOUND listing every directory searched
Result<std::filesystem::path> findModelDir(std::string_view name,
                                           std::span<const std::filesystem::path> dirs);

/// Finds and loads one model by name (`findModelDir` + `ReferenceField::load`), with the sigma
/// of `errors`.
Result<ReferenceField> loadModel(std::string_view name, std::span<const std::filesystem::path> dirs,
                                 const ReferenceErrorConfig& errors = {});

/// The models a stream uses: either all automatic models (`auto`), chosen per sample by date,
/// or one model by name. Move-only; `at()` is const, noexcept and allocation-free.
class ModelSet {
public:
    /// @param[in] selection "auto" or a model name (catalogued or not, e.g. an imported file)
    /// @param[in] dirs the search path (`modelSearchPath`)
    /// @param[in] errors the sigma table
    /// @return the set, or the first load error (which names the file)
    static Result<ModelSet> load(std::string_view selection,
                                 std::span<const std::filesystem::path> dirs,
                                 const ReferenceErrorConfig& errors = {});

    /// The model for a decimal year: with `auto` the newest whose [MinTime, MaxTime] contains
    /// it; outside all of them, null unless `allowTime` is set, in which case the nearest one
    /// (earliest before, newest after). A named set always returns its model.
    [[nodiscard]] const ReferenceField* select(double t_year,
                                               bool allowTime = false) const noexcept;

    /// Evaluates with the selected model (see `ReferenceField::at`). NO_MODEL_FOR_TIME when
    /// `auto` has no model for the time.
    FieldStatus at(const FieldQuery& q, FieldSample& out,
                   const ExtrapolationPolicy& policy = {}) const noexcept;

    /// `ReferenceField::magnitudeAt` with the selected model (F bit-identical to `at()`).
    FieldStatus magnitudeAt(const FieldQuery& q, FieldMagnitude& out,
                            const ExtrapolationPolicy& policy = {}) const noexcept;

    /// `ReferenceField::magnitudeAtItrs` with the model selected for `t_year`.
    FieldStatus magnitudeAtItrs(double t_year, const Eigen::Vector3d& pos_itrs_m,
                                FieldMagnitude& out,
                                const ExtrapolationPolicy& policy = {}) const noexcept;

    /// The message for a status returned by `at(q, ...)`.
    [[nodiscard]] Error describe(FieldStatus status, const FieldQuery& q) const;

    /// True for an `auto` set.
    [[nodiscard]] bool isAutomatic() const noexcept { return m_automatic; }

    /// The loaded models, oldest first.
    [[nodiscard]] const std::vector<ReferenceField>& models() const noexcept { return m_models; }

private:
    ModelSet() = default;
    std::vector<ReferenceField> m_models;
    bool m_automatic{false};
};

}  // namespace magcal::field
