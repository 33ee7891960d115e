/// @file model_catalogue.cpp
/// @brief Catalogue, choice by date, data search path and ModelSet (model_catalogue.hpp).

#include "field/model_catalogue.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <iterator>
#include <system_error>
#include <utility>

#ifndef MAGCAL_FIELD_SOURCE_DATA_DIR
#error "MAGCAL_FIELD_SOURCE_DATA_DIR must be defined by lib/field/CMakeLists.txt"
#endif
#ifndef MAGCAL_FIELD_INSTALL_DATA_DIR
#error "MAGCAL_FIELD_INSTALL_DATA_DIR must be defined by lib/field/CMakeLists.txt"
#endif
#ifndef MAGCAL_FIELD_BINARY_DIR
#error "MAGCAL_FIELD_BINARY_DIR must be defined by lib/field/CMakeLists.txt"
#endif

namespace magcal::field {

namespace fs = std::filesystem;

namespace {

// GeographicLib's compiled-in data directory (Debian's libGeographicLib has this string; its
// headers do not export it), the base of its default magnetic path.
constexpr std::string_view GEOGRAPHICLIB_DEFAULT_DATA = "/usr/share/GeographicLib";

constexpr std::array<CatalogueEntry, 7> CATALOGUE{{
    {"igrf13", 1900.0, 2025.0, false, "IGRF-13, 1900-2025 (by name only)"},
    {"igrf14", 1900.0, 2030.0, false, "IGRF-14, 1900-2030 (by name only)"},
    {"wmm2015", 2015.0, 2020.0, false,
     "WMM2015 original release, superseded by wmm2015v2 (by name only)"},
    {"wmm2015v2", 2015.0, 2020.0, true, "WMM2015v2, 2015-2020 (auto)"},
    {"wmm2020", 2020.0, 2025.0, true, "WMM2020, 2020-2025 (auto)"},
    {"wmm2025", 2025.0, 2030.0, true, "WMM2025, 2025-2030 (auto)"},
    {"wmmhr2025", 2025.0, 2030.0, false,
     "WMM High Resolution 2025, degree 133, 2025-2030 (by name only)"},
}};

std::string fmt(double v) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.10g", v);
    return buf;
}

}  // namespace

std::span<const CatalogueEntry> catalogue() noexcept {
    return CATALOGUE;
}

const CatalogueEntry* findCatalogueEntry(std::string_view name) noexcept {
    for (const auto& e : CATALOGUE) {
        if (e.name == name) {
            return &e;
        }
    }
    return nullptr;
}

Result<std::string_view> autoModelName(double t_year) {
    if (!std::isfinite(t_year)) {
        return fail(ErrorCode::INVALID_ARGUMENT, "time " + fmt(t_year) + " is not finite");
    }
    const CatalogueEntry* best = nullptr;
    for (const auto& e : CATALOGUE) {
        if (e.automatic && t_year >= e.validFrom_year && t_year <= e.validTo_year &&
            (best == nullptr || e.validFrom_year > best->validFrom_year)) {
            best = &e;
        }
    }
    if (best == nullptr) {
        return fail(ErrorCode::OUT_OF_RANGE,
                    "no automatic model covers time " + fmt(t_year) +
                        " (decimal year); the automatic models cover 2015.0 .. 2030.0, choose "
                        "one by name (e.g. igrf14 for 1900 .. 2030)");
    }
    return best->name;
}

fs::path installedDataDir() {
    return fs::path(MAGCAL_FIELD_INSTALL_DATA_DIR) / "wmm";
}

fs::path sourceDataDir() {
    return fs::path(MAGCAL_FIELD_SOURCE_DATA_DIR) / "wmm";
}

bool isUnder(const fs::path& executable, const fs::path& binaryDir) {
    const fs::path exe = executable.lexically_normal();
    const fs::path dir = binaryDir.lexically_normal();
    if (dir.empty() || !exe.is_absolute() || !dir.is_absolute()) {
        return false;
    }
    auto e = exe.begin();
    for (auto d = dir.begin(); d != dir.end(); ++d, ++e) {
        // A trailing separator normalises to an empty last element: it matches anything.
        if (d->empty() && std::next(d) == dir.end()) {
            break;
        }
        if (e == exe.end() || *e != *d) {
            return false;
        }
    }
    return e != exe.end();
}

ProgramLocation runningFromBuildTree() {
    std::error_code ec;
    const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
    if (ec) {
        return ProgramLocation::INSTALLED;
    }
    return isUnder(exe, fs::path(MAGCAL_FIELD_BINARY_DIR)) ? ProgramLocation::BUILD_TREE
                                                           : ProgramLocation::INSTALLED;
}

std::vector<fs::path> builtinDataDirs() {
    std::vector<fs::path> out{installedDataDir()};
    if (runningFromBuildTree() == ProgramLocation::BUILD_TREE) {
        out.push_back(sourceDataDir());
    }
    return out;
}

fs::path geographicLibMagneticDir(const SearchEnvironment& env) {
    if (!env.geographicLibMagneticPath.empty()) {
        return env.geographicLibMagneticPath;
    }
    if (!env.geographicLibData.empty()) {
        return fs::path(env.geographicLibData) / "magnetic";
    }
    return fs::path(GEOGRAPHICLIB_DEFAULT_DATA) / "magnetic";
}

std::vector<fs::path> modelSearchPath(std::span<const fs::path> overrides,
                                      const SearchEnvironment& env, ProgramLocation where) {
    std::vector<fs::path> out;
    auto add = [&out](const fs::path& p) {
        if (!p.empty() && std::find(out.begin(), out.end(), p) == out.end()) {
            out.push_back(p);
        }
    };
    for (const auto& p : overrides) {
        add(p);
    }
    add(installedDataDir());
    std::string_view list = env.magcalModelPath;
    while (!list.empty()) {
        const auto colon = list.find(':');
        add(fs::path(list.substr(0, colon)));
        list = colon == std::string_view::npos ? std::string_view{} : list.substr(colon + 1);
    }
    add(geographicLibMagneticDir(env));
    if (where == ProgramLocation::BUILD_TREE) {
        add(sourceDataDir());
    }
    return out;
}

std::vector<fs::path> modelSearchPath(std::span<const fs::path> overrides,
                                      std::string_view envMagneticPath) {
    SearchEnvironment env;
    env.geographicLibMagneticPath = std::string(envMagneticPath);
    return modelSearchPath(overrides, env, runningFromBuildTree());
}

Result<fs::path> findModelDir(std::string_view name, std::span<const fs::path> dirs) {
    if (!isValidModelName(name)) {
        return fail(ErrorCode::INVALID_ARGUMENT, "invalid model name '" + std::string(name) + "'");
    }
    const std::string file = std::string(name) + ".wmm";
    std::string searched;
    for (const auto& d : dirs) {
        std::error_code ec;
        if (fs::is_regular_file(d / file, ec)) {
            return d;
        }
        searched += (searched.empty() ? "" : ", ") + d.string();
    }
    return fail(ErrorCode::NOT_FOUND,
                "model '" + std::string(name) + "' not found: no " + file + " in " +
                    (searched.empty() ? std::string("(no directories)") : searched) +
                    " (set --model-dir DIR or MAGCAL_MODEL_PATH, or install magcal-data)");
}

Result<ReferenceField> loadModel(std::string_view name, std::span<const fs::path> dirs,
                                 const ReferenceErrorConfig& errors) {
    auto dir = findModelDir(name, dirs);
    if (!dir) {
        return tl::unexpected<Error>(dir.error());
    }
    return ReferenceField::load(*dir, name, sigmaF_nT(name, errors));
}

Result<ModelSet> ModelSet::load(std::string_view selection, std::span<const fs::path> dirs,
                                const ReferenceErrorConfig& errors) {
    if (auto v = validate(errors); !v) {
        return tl::unexpected<Error>(v.error());
    }
    ModelSet set;
    if (selection == "auto") {
        set.m_automatic = true;
        for (const auto& e : CATALOGUE) {
            if (!e.automatic) {
                continue;
            }
            auto m = loadModel(e.name, dirs, errors);
            if (!m) {
                return tl::unexpected<Error>(m.error());
            }
            set.m_models.push_back(std::move(*m));
        }
        std::sort(set.m_models.begin(), set.m_models.end(),
                  [](const ReferenceField& a, const ReferenceField& b) {
                      return a.info().minTime_year < b.info().minTime_year;
                  });
    } else {
        auto m = loadModel(selection, dirs, errors);
        if (!m) {
            return tl::unexpected<Error>(m.error());
        }
        set.m_models.push_back(std::move(*m));
    }
    return set;
}

const ReferenceField* ModelSet::select(double t_year, bool allowTime) const noexcept {
    if (m_models.empty()) {
        return nullptr;
    }
    if (!m_automatic) {
        return &m_models.front();
    }
    // Newest first, so that a shared boundary (2020.0, 2025.0) belongs to the new model.
    for (auto it = m_models.rbegin(); it != m_models.rend(); ++it) {
        const ModelInfo& info = it->info();
        if (t_year >= info.minTime_year && t_year <= info.maxTime_year) {
            return &*it;
        }
    }
    if (!allowTime || !std::isfinite(t_year)) {
        return nullptr;
    }
    return t_year < m_models.front().info().minTime_year ? &m_models.front() : &m_models.back();
}

FieldStatus ModelSet::at(const FieldQuery& q, FieldSample& out,
                         const ExtrapolationPolicy& policy) const noexcept {
    if (!std::isfinite(q.t_year)) {
        return FieldStatus::NON_FINITE_INPUT;
    }
    const ReferenceField* model = select(q.t_year, policy.allowTime);
    if (model == nullptr) {
        return FieldStatus::NO_MODEL_FOR_TIME;
    }
    return model->at(q, out, policy);
}

FieldStatus ModelSet::magnitudeAt(const FieldQuery& q, FieldMagnitude& out,
                                  const ExtrapolationPolicy& policy) const noexcept {
    if (!std::isfinite(q.t_year)) {
        return FieldStatus::NON_FINITE_INPUT;
    }
    const ReferenceField* model = select(q.t_year, policy.allowTime);
    if (model == nullptr) {
        return FieldStatus::NO_MODEL_FOR_TIME;
    }
    return model->magnitudeAt(q, out, policy);
}

FieldStatus ModelSet::magnitudeAtItrs(double t_year, const Eigen::Vector3d& pos_itrs_m,
                                      FieldMagnitude& out,
                                      const ExtrapolationPolicy& policy) const noexcept {
    if (!std::isfinite(t_year)) {
        return FieldStatus::NON_FINITE_INPUT;
    }
    const ReferenceField* model = select(t_year, policy.allowTime);
    if (model == nullptr) {
        return FieldStatus::NO_MODEL_FOR_TIME;
    }
    return model->magnitudeAtItrs(t_year, pos_itrs_m, out, policy);
}

Error ModelSet::describe(FieldStatus status, const FieldQuery& q) const {
    const ReferenceField* model = select(q.t_year, true);
    return field::describe(status, q, model != nullptr ? &model->info() : nullptr);
}

}  // namespace magcal::field
