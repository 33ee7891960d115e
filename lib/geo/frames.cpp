#include "geo/frames.hpp"

#include <array>
#include <charconv>
#include <cmath>
#include <string>

#include "core/number_text.hpp"

namespace magcal::geo {
namespace {

std::string number(double v) {
    return numberText(v);
}

std::string lower(std::string_view s) {
    std::string out(s);
    for (char& c : out) {
        if (c >= 'A' && c <= 'Z') {
            c = static_cast<char>(c - 'A' + 'a');
        }
    }
    return out;
}

std::string nameValue(PositionFrame frame, const Eigen::Vector3d& v) {
    if (frame == PositionFrame::GEODETIC) {
        return "geodetic point (lat_deg, lon_deg, alt_m) = (" + number(v.x()) + ", " +
               number(v.y()) + ", " + number(v.z()) + ")";
    }
    return "position (" + number(v.x()) + ", " + number(v.y()) + ", " + number(v.z()) +
           ") m in frame " + std::string(toString(frame));
}

std::string nameTime(double t) {
    auto iso = time::formatIso8601(t, 3);
    if (iso) {
        return *iso + " (t_unix_s " + number(t) + ")";
    }
    return "t_unix_s " + number(t);
}

}  // namespace

std::string_view toString(PositionFrame frame) noexcept {
    switch (frame) {
        case PositionFrame::GCRS:
            return "gcrs";
        case PositionFrame::EME2000:
            return "eme2000";
        case PositionFrame::TEME:
            return "teme";
        case PositionFrame::ITRS:
            return "itrs";
        case PositionFrame::GEODETIC:
            return "geodetic";
    }
    return "unknown";
}

Result<PositionFrame> parsePositionFrame(std::string_view name) {
    const std::string n = lower(name);
    if (n == "gcrs" || n == "eci" || n == "j2000") {
        return PositionFrame::GCRS;
    }
    if (n == "eme2000") {
        return PositionFrame::EME2000;
    }
    if (n == "teme") {
        return PositionFrame::TEME;
    }
    if (n == "itrs" || n == "ecef") {
        return PositionFrame::ITRS;
    }
    if (n == "geodetic" || n == "lla" || n == "wgs84") {
        return PositionFrame::GEODETIC;
    }
    return fail(ErrorCode::INVALID_ARGUMENT,
                "unknown position frame \"" + std::string(name) +
                    "\"; expected one of gcrs, eme2000, teme, itrs, geodetic "
                    "(aliases: eci, j2000 = gcrs; ecef = itrs; lla, wgs84 = geodetic)");
}

std::string_view toString(FrameFault fault) noexcept {
    switch (fault) {
        case FrameFault::NON_FINITE_TIME:
            return "NON_FINITE_TIME";
        case FrameFault::TIME_OUT_OF_RANGE:
            return "TIME_OUT_OF_RANGE";
        case FrameFault::NON_FINITE_POSITION:
            return "NON_FINITE_POSITION";
        case FrameFault::NON_FINITE_VELOCITY:
            return "NON_FINITE_VELOCITY";
        case FrameFault::LATITUDE_OUT_OF_RANGE:
            return "LATITUDE_OUT_OF_RANGE";
        case FrameFault::AT_EARTH_CENTRE:
            return "AT_EARTH_CENTRE";
        case FrameFault::NO_VELOCITY_IN_FRAME:
            return "NO_VELOCITY_IN_FRAME";
        case FrameFault::UNKNOWN_FRAME:
            return "UNKNOWN_FRAME";
    }
    return "UNKNOWN";
}

Error describe(FrameFault fault, PositionFrame frame, double t_unix_s,
               const Eigen::Vector3d& value) {
    switch (fault) {
        case FrameFault::NON_FINITE_TIME:
            return Error{ErrorCode::INVALID_ARGUMENT, "time value " + number(t_unix_s) +
                                                          " (t_unix_s) is not finite, for the " +
                                                          nameValue(frame, value)};
        case FrameFault::TIME_OUT_OF_RANGE: {
            // Recover the precise reason: every time fault except AFTER_LEAP_TABLE is
            // independent of the configuration, so the default configuration reproduces it.
            Error e{ErrorCode::OUT_OF_RANGE, "time out of range"};
            if (auto tai = time::taiMinusUtc_s(t_unix_s); !tai) {
                e = time::describe(tai.error(), t_unix_s);
            }
            e.message += " (converting the " + nameValue(frame, value) + ")";
            return e;
        }
        case FrameFault::NON_FINITE_POSITION:
            return Error{ErrorCode::INVALID_ARGUMENT, "the " + nameValue(frame, value) + " at " +
                                                          nameTime(t_unix_s) + " is not finite"};
        case FrameFault::NON_FINITE_VELOCITY:
            return Error{ErrorCode::INVALID_ARGUMENT,
                         "a velocity component is not finite, for the " + nameValue(frame, value) +
                             " at " + nameTime(t_unix_s)};
        case FrameFault::LATITUDE_OUT_OF_RANGE:
            return Error{ErrorCode::INVALID_ARGUMENT, "latitude " + number(value.x()) +
                                                          " deg is outside [-90, 90] in the " +
                                                          nameValue(frame, value)};
        case FrameFault::AT_EARTH_CENTRE:
            return Error{ErrorCode::DEGENERATE,
                         "the " + nameValue(frame, value) + " at " + nameTime(t_unix_s) +
                             " is within 1 m of the Earth's centre (|r| = " + number(value.norm()) +
                             " m), where no geodetic point is defined; is the position missing?"};
        case FrameFault::NO_VELOCITY_IN_FRAME:
            return Error{ErrorCode::UNSUPPORTED,
                         "velocity cannot be given in frame geodetic; use a Cartesian frame for "
                         "the " +
                             nameValue(frame, value)};
        case FrameFault::UNKNOWN_FRAME:
            return Error{ErrorCode::INVALID_ARGUMENT,
                         "unknown PositionFrame value " + std::to_string(static_cast<int>(frame)) +
                             " for position (" + number(value.x()) + ", " + number(value.y()) +
                             ", " + number(value.z()) + ")"};
    }
    return Error{ErrorCode::INTERNAL, "unknown frame fault"};
}

Result<void> validate(const FrameConfig& cfg) {
    if (auto r = time::validate(cfg.time); !r) {
        return r;
    }
    auto polar = [](const char* name, double v) -> Result<void> {
        if (!std::isfinite(v) || std::fabs(v) > MAX_ABS_POLAR_MOTION_RAD) {
            return fail(ErrorCode::INVALID_ARGUMENT,
                        std::string(name) + " = " + number(v) + " rad (" +
                            number(v / RAD_PER_ARCSEC) +
                            " arcsec) is not a finite polar-motion value within +-2 arcsec; "
                            "convert IERS arcseconds with RAD_PER_ARCSEC");
        }
        return {};
    };
    if (auto r = polar("xp_rad", cfg.xp_rad); !r) {
        return r;
    }
    if (auto r = polar("yp_rad", cfg.yp_rad); !r) {
        return r;
    }
    if (!std::isfinite(cfg.refreshInterval_s) || cfg.refreshInterval_s < 0.0 ||
        cfg.refreshInterval_s > MAX_REFRESH_INTERVAL_S) {
        return fail(
            ErrorCode::INVALID_ARGUMENT,
            "refreshInterval_s = " + number(cfg.refreshInterval_s) + " s is not in [0, 86400]");
    }
    if (!std::isfinite(cfg.anchorInterval_s) ||
        (cfg.anchorInterval_s != 0.0 &&
         (cfg.anchorInterval_s < 1.0 || cfg.anchorInterval_s > MAX_ANCHOR_INTERVAL_S))) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    "anchorInterval_s = " + number(cfg.anchorInterval_s) +
                        " s is neither 0 nor in [1, 21600]");
    }
    return {};
}

}  // namespace magcal::geo
