/// @file reference_field.cpp
/// @brief ReferenceField: GeographicLib MagneticModel behind a loader that returns errors as
/// values and a const, allocation-free evaluation with validity checks.

#include "field/reference_field.hpp"

#include <cmath>
#include <cstdio>
#include <exception>
#include <optional>
#include <system_error>
#include <utility>

#include <GeographicLib/Constants.hpp>
#include <GeographicLib/MagneticModel.hpp>

#include "core/units.hpp"
#include "field/one_pass_sum.hpp"
#include "field/reference_error.hpp"
#include "geo/geodetic.hpp"

namespace magcal::field {

namespace fs = std::filesystem;

struct ReferenceField::Impl {
    Impl(const std::string& name, const std::string& dir) : model(name, dir) {}
    GeographicLib::MagneticModel model;
    ModelInfo info;
    std::optional<OnePassSum> onePass;  ///< set when it agreed with `model` at load
};

namespace {

/// The one place where GeographicLib's (east, north, up) becomes (north, east, down).
constexpr std::array<double, 3> enuToNed(double east, double north, double up) noexcept {
    return {north, east, -up};
}

std::array<double, 3> rotate(const Eigen::Matrix3d& m, const std::array<double, 3>& v) noexcept {
    std::array<double, 3> r{};
    for (int i = 0; i < 3; ++i) {
        r[static_cast<std::size_t>(i)] = m(i, 0) * v[0] + m(i, 1) * v[1] + m(i, 2) * v[2];
    }
    return r;
}

std::string fmt(double v) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.10g", v);
    return buf;
}

bool fileExists(const fs::path& p) {
    std::error_code ec;
    return fs::is_regular_file(p, ec);
}

/// The load self-check of the one-pass sum: 8 points from 1 km below the ellipsoid to 850 km
/// above, over both hemispheres, at 13 evenly spaced times of the model's validity (for IGRF
/// that samples some of its epoch intervals; field_one_pass_test covers every one). Agreement
/// to 1e-6 nT or 1e-12 of |B|.
bool agreesWithMagneticModel(const GeographicLib::MagneticModel& model, const OnePassSum& sum,
                             const ModelInfo& info) {
    const double a = GeographicLib::Constants::WGS84_a();
    constexpr int TIMES = 13;
    for (int it = 0; it < TIMES; ++it) {
        const double t =
            info.minTime_year + (info.maxTime_year - info.minTime_year) * it / (TIMES - 1.0);
        for (int ip = 0; ip < 8; ++ip) {
            const double r = a - 1000.0 + 851000.0 * ip / 7.0;
            const double lat = -1.4 + 0.4 * ip, lon = 0.8 * ip - 3.0;
            const double x = r * std::cos(lat) * std::cos(lon),
                         y = r * std::cos(lat) * std::sin(lon), z = r * std::sin(lat);
            double bx = 0, by = 0, bz = 0, bxt = 0, byt = 0, bzt = 0;
            model.FieldGeocentric(t, x, y, z, bx, by, bz, bxt, byt, bzt);
            double cx = 0, cy = 0, cz = 0;
            sum.fieldGeocentric(t, x, y, z, cx, cy, cz);
            const double d = std::hypot(std::hypot(bx - cx, by - cy), bz - cz);
            const double f = std::hypot(std::hypot(bx, by), bz);
            if (!(d <= 1e-6 || d <= 1e-12 * f)) {
                return false;
            }
        }
    }
    return true;
}

}  // namespace

std::string_view toString(FieldStatus status) noexcept {
    switch (status) {
        case FieldStatus::OK:
            return "OK";
        case FieldStatus::NON_FINITE_INPUT:
            return "NON_FINITE_INPUT";
        case FieldStatus::LATITUDE_OUT_OF_RANGE:
            return "LATITUDE_OUT_OF_RANGE";
        case FieldStatus::TIME_BEFORE_MODEL:
            return "TIME_BEFORE_MODEL";
        case FieldStatus::TIME_AFTER_MODEL:
            return "TIME_AFTER_MODEL";
        case FieldStatus::HEIGHT_BELOW_MODEL:
            return "HEIGHT_BELOW_MODEL";
        case FieldStatus::HEIGHT_ABOVE_MODEL:
            return "HEIGHT_ABOVE_MODEL";
        case FieldStatus::NO_MODEL_FOR_TIME:
            return "NO_MODEL_FOR_TIME";
    }
    return "UNKNOWN";
}

bool isValidModelName(std::string_view name) noexcept {
    if (name.empty() || name.size() > 64 || name.front() == '.') {
        return false;
    }
    for (char c : name) {
        const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') ||
                        (c >= '0' && c <= '9') || c == '_' || c == '-' || c == '.';
        if (!ok) {
            return false;
        }
    }
    return true;
}

Result<ReferenceField> ReferenceField::load(const fs::path& dir, std::string_view name,
                                            double sigma_nT) {
    if (!isValidModelName(name)) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    "invalid model name '" + std::string(name) +
                        "' (use letters, digits, '_', '-', '.'; at most 64 characters)");
    }
    const std::string nameStr(name);
    const fs::path meta = dir / (nameStr + ".wmm");
    const fs::path cof = dir / (nameStr + ".wmm.cof");
    if (!fileExists(meta)) {
        return fail(ErrorCode::NOT_FOUND,
                    "model '" + nameStr + "': metadata file " + meta.string() + " does not exist");
    }
    if (!fileExists(cof)) {
        return fail(ErrorCode::NOT_FOUND, "model '" + nameStr + "': coefficient file " +
                                              cof.string() + " does not exist");
    }
    if (sigma_nT < 0.0) {
        sigma_nT = sigmaF_nT(name);
    }
    if (!std::isfinite(sigma_nT)) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    "model '" + nameStr + "': sigma of F " + fmt(sigma_nT) + " nT is not finite");
    }
    if (auto sizes = checkModelFiles(meta, cof); !sizes) {
        return fail(sizes.error().code, "model '" + nameStr + "': " + sizes.error().message);
    }
    std::unique_ptr<Impl> impl;
    try {
        // GeographicLib reads both files here and throws GeographicErr when either is missing,
        // unreadable or corrupt (bad ID, wrong size, trailing bytes, bad metadata).
        impl = std::make_unique<Impl>(nameStr, dir.string());
    } catch (const std::exception& e) {
        return fail(ErrorCode::CORRUPT, "model '" + nameStr + "': cannot read " + meta.string() +
                                            " / " + cof.string() + ": " + e.what());
    }
    const auto& m = impl->model;
    ModelInfo& info = impl->info;
    info.name = nameStr;
    info.description = m.Description();
    info.releaseDate = m.DateTime();
    info.file = meta;
    info.minTime_year = m.MinTime();
    info.maxTime_year = m.MaxTime();
    info.minHeight_m = m.MinHeight();
    info.maxHeight_m = m.MaxHeight();
    info.degree = m.Degree();
    info.sigmaF_nT = sigma_nT;
    // GeographicLib fills missing limits with NaN or +-inf; NaN would make every range check
    // pass silently, so demand finite, ordered limits.
    if (!(std::isfinite(info.minTime_year) && std::isfinite(info.maxTime_year) &&
          info.minTime_year < info.maxTime_year)) {
        return fail(ErrorCode::CORRUPT, "model '" + nameStr + "': " + meta.string() +
                                            " has no valid MinTime/MaxTime (" +
                                            fmt(info.minTime_year) + ", " + fmt(info.maxTime_year) +
                                            ")");
    }
    if (!(std::isfinite(info.minHeight_m) && std::isfinite(info.maxHeight_m) &&
          info.minHeight_m < info.maxHeight_m)) {
        return fail(ErrorCode::CORRUPT, "model '" + nameStr + "': " + meta.string() +
                                            " has no valid MinHeight/MaxHeight (" +
                                            fmt(info.minHeight_m) + ", " + fmt(info.maxHeight_m) +
                                            ")");
    }
    // The one-pass sum reads the files GeographicLib just read; it is kept only when it agrees
    // with GeographicLib (a file our reader takes differently falls back to FieldGeocentric).
    if (auto sum = OnePassSum::load(dir, nameStr);
        sum && agreesWithMagneticModel(impl->model, *sum, info)) {
        impl->onePass.emplace(std::move(*sum));
        info.onePassSum = true;
    }
    return ReferenceField(std::move(impl));
}

ReferenceField::ReferenceField(std::unique_ptr<Impl> impl) noexcept : m_impl(std::move(impl)) {}
ReferenceField::ReferenceField(ReferenceField&&) noexcept = default;
ReferenceField& ReferenceField::operator=(ReferenceField&&) noexcept = default;
ReferenceField::~ReferenceField() = default;

const ModelInfo& ReferenceField::info() const noexcept {
    return m_impl->info;
}

FieldStatus ReferenceField::check(const FieldQuery& q, const ExtrapolationPolicy& policy,
                                  std::uint8_t& warnings) const noexcept {
    const auto& p = q.point;
    if (!(std::isfinite(q.t_year) && std::isfinite(p.lat_deg) && std::isfinite(p.lon_deg) &&
          std::isfinite(p.alt_m))) {
        return FieldStatus::NON_FINITE_INPUT;
    }
    if (p.lat_deg < -90.0 || p.lat_deg > 90.0) {
        return FieldStatus::LATITUDE_OUT_OF_RANGE;
    }
    const ModelInfo& info = m_impl->info;
    std::uint8_t w = WARN_NONE;
    if (q.t_year < info.minTime_year || q.t_year > info.maxTime_year) {
        if (!policy.allowTime) {
            return q.t_year < info.minTime_year ? FieldStatus::TIME_BEFORE_MODEL
                                                : FieldStatus::TIME_AFTER_MODEL;
        }
        w |= WARN_TIME_EXTRAPOLATED;
    }
    if (p.alt_m < info.minHeight_m || p.alt_m > info.maxHeight_m) {
        if (!policy.allowHeight) {
            return p.alt_m < info.minHeight_m ? FieldStatus::HEIGHT_BELOW_MODEL
                                              : FieldStatus::HEIGHT_ABOVE_MODEL;
        }
        w |= WARN_HEIGHT_EXTRAPOLATED;
    }
    warnings = w;
    return FieldStatus::OK;
}

FieldStatus ReferenceField::at(const FieldQuery& q, FieldSample& out,
                               const ExtrapolationPolicy& policy) const noexcept {
    std::uint8_t warnings = WARN_NONE;
    const FieldStatus status = check(q, policy, warnings);
    if (status != FieldStatus::OK) {
        return status;
    }
    const auto& p = q.point;
    double bx = 0.0, by = 0.0, bz = 0.0, bxt = 0.0, byt = 0.0, bzt = 0.0;  // east, north, up
    m_impl->model(q.t_year, p.lat_deg, p.lon_deg, p.alt_m, bx, by, bz, bxt, byt, bzt);
    double h = 0.0, f = 0.0, d = 0.0, i = 0.0, ht = 0.0, ft = 0.0, dt = 0.0, it = 0.0;
    GeographicLib::MagneticModel::FieldComponents(bx, by, bz, bxt, byt, bzt, h, f, d, i, ht, ft, dt,
                                                  it);
    out.field_ned_nT = enuToNed(bx, by, bz);
    out.sv_ned_nT_per_yr = enuToNed(bxt, byt, bzt);
    const Eigen::Matrix3d dcm = geo::dcmItrsNed(p);
    out.field_itrs_nT = rotate(dcm, out.field_ned_nT);
    out.sv_itrs_nT_per_yr = rotate(dcm, out.sv_ned_nT_per_yr);
    out.F_nT = f;
    out.H_nT = h;
    out.I_rad = i * units::RAD_PER_DEG;  // GeographicLib: degrees, positive down
    out.D_rad = d * units::RAD_PER_DEG;  // GeographicLib: degrees, positive east
    out.dF_nT_per_yr = ft;
    out.dH_nT_per_yr = ht;
    out.dI_rad_per_yr = it * units::RAD_PER_DEG;
    out.dD_rad_per_yr = dt * units::RAD_PER_DEG;
    out.sigmaF_nT = m_impl->info.sigmaF_nT;
    out.warnings = warnings;
    out.model = &m_impl->info;
    return FieldStatus::OK;
}

FieldStatus ReferenceField::magnitudeAt(const FieldQuery& q, FieldMagnitude& out,
                                        const ExtrapolationPolicy& policy) const noexcept {
    std::uint8_t warnings = WARN_NONE;
    const FieldStatus status = check(q, policy, warnings);
    if (status != FieldStatus::OK) {
        return status;
    }
    const auto& p = q.point;
    // GeographicLib's field-only overload runs the same sums as the field + rate one (the rate
    // is only left un-rotated), and F is FieldComponents' hypot(hypot(east, north), up).
    double bx = 0.0, by = 0.0, bz = 0.0;  // east, north, up
    m_impl->model(q.t_year, p.lat_deg, p.lon_deg, p.alt_m, bx, by, bz);
    out.F_nT = std::hypot(std::hypot(bx, by), bz);
    out.sigmaF_nT = m_impl->info.sigmaF_nT;
    out.warnings = warnings;
    out.model = &m_impl->info;
    return FieldStatus::OK;
}

FieldStatus ReferenceField::magnitudeAtItrs(double t_year, const Eigen::Vector3d& pos_itrs_m,
                                            FieldMagnitude& out,
                                            const ExtrapolationPolicy& policy) const noexcept {
    if (!std::isfinite(t_year) || !pos_itrs_m.allFinite()) {
        return FieldStatus::NON_FINITE_INPUT;
    }
    const double r = pos_itrs_m.norm();
    if (r < geo::MIN_GEODETIC_RADIUS_M) {
        return FieldStatus::NON_FINITE_INPUT;  // no geodetic point: at() could not be asked
    }
    const ModelInfo& info = m_impl->info;
    std::uint8_t warnings = WARN_NONE;
    // Every point of the ellipsoid lies between b and a from the centre, so the height (the
    // signed distance to the nearest such point) is within [r - a, r - b]. When that interval
    // is inside the model's height range (1 m margin for rounding) the exact height cannot
    // fail the check; otherwise ask at()'s check with the exact geodetic point.
    const double a = GeographicLib::Constants::WGS84_a();
    const double b = a * (1.0 - GeographicLib::Constants::WGS84_f());
    if (r - a >= info.minHeight_m + 1.0 && r - b <= info.maxHeight_m - 1.0) {
        if (t_year < info.minTime_year || t_year > info.maxTime_year) {
            if (!policy.allowTime) {
                return t_year < info.minTime_year ? FieldStatus::TIME_BEFORE_MODEL
                                                  : FieldStatus::TIME_AFTER_MODEL;
            }
            warnings |= WARN_TIME_EXTRAPOLATED;
        }
    } else {
        auto g = geo::itrsToGeodetic(pos_itrs_m);
        if (!g) {
            return FieldStatus::NON_FINITE_INPUT;
        }
        const FieldStatus status = check(FieldQuery{t_year, *g}, policy, warnings);
        if (status != FieldStatus::OK) {
            return status;
        }
    }
    double bx = 0.0, by = 0.0, bz = 0.0;  // geocentric X, Y, Z
    if (m_impl->onePass) {
        m_impl->onePass->fieldGeocentric(t_year, pos_itrs_m.x(), pos_itrs_m.y(), pos_itrs_m.z(), bx,
                                         by, bz);
    } else {
        double bxt = 0.0, byt = 0.0, bzt = 0.0;
        m_impl->model.FieldGeocentric(t_year, pos_itrs_m.x(), pos_itrs_m.y(), pos_itrs_m.z(), bx,
                                      by, bz, bxt, byt, bzt);
    }
    out.F_nT = std::sqrt(bx * bx + by * by + bz * bz);
    out.field_itrs_nT = {bx, by, bz};
    out.sigmaF_nT = info.sigmaF_nT;
    out.warnings = warnings;
    out.model = &info;
    return FieldStatus::OK;
}

Error describe(FieldStatus status, const FieldQuery& q, const ModelInfo* info) {
    const auto& p = q.point;
    const std::string model = info != nullptr ? info->name : std::string("the model");
    switch (status) {
        case FieldStatus::OK:
            return Error{ErrorCode::INTERNAL, "no error"};
        case FieldStatus::NON_FINITE_INPUT:
            return Error{ErrorCode::INVALID_ARGUMENT, "non-finite input: time " + fmt(q.t_year) +
                                                          " yr, latitude " + fmt(p.lat_deg) +
                                                          " deg, longitude " + fmt(p.lon_deg) +
                                                          " deg, height " + fmt(p.alt_m) + " m"};
        case FieldStatus::LATITUDE_OUT_OF_RANGE:
            return Error{ErrorCode::INVALID_ARGUMENT,
                         "latitude " + fmt(p.lat_deg) + " deg is outside -90 .. 90 deg"};
        case FieldStatus::TIME_BEFORE_MODEL:
        case FieldStatus::TIME_AFTER_MODEL: {
            std::string msg = "time " + fmt(q.t_year) + " (decimal year) is " +
                              (status == FieldStatus::TIME_BEFORE_MODEL ? "before " : "after ") +
                              model + "'s validity";
            if (info != nullptr) {
                msg += " " + fmt(info->minTime_year) + " .. " + fmt(info->maxTime_year);
            }
            return Error{ErrorCode::OUT_OF_RANGE, msg};
        }
        case FieldStatus::HEIGHT_BELOW_MODEL:
        case FieldStatus::HEIGHT_ABOVE_MODEL: {
            std::string msg =
                "height " + fmt(p.alt_m) + " m (" + fmt(p.alt_m / 1000.0) + " km) is " +
                (status == FieldStatus::HEIGHT_BELOW_MODEL ? "below " : "above ") + model + "'s ";
            if (info != nullptr) {
                msg += (status == FieldStatus::HEIGHT_BELOW_MODEL
                            ? "minimum " + fmt(info->minHeight_m)
                            : "maximum " + fmt(info->maxHeight_m)) +
                       " m (valid " + fmt(info->minHeight_m) + " .. " + fmt(info->maxHeight_m) +
                       " m above the WGS84 ellipsoid)";
            } else {
                msg += "height range";
            }
            return Error{ErrorCode::OUT_OF_RANGE, msg};
        }
        case FieldStatus::NO_MODEL_FOR_TIME:
            return Error{ErrorCode::OUT_OF_RANGE,
                         "no automatic model covers time " + fmt(q.t_year) +
                             " (decimal year); the automatic models cover 2015.0 .. 2030.0, "
                             "choose one by name (e.g. igrf14 for 1900 .. 2030)"};
    }
    return Error{ErrorCode::INTERNAL, "unknown field status"};
}

}  // namespace magcal::field
