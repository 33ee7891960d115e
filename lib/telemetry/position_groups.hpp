#pragma once
/// @file position_groups.hpp
/// @brief The column names of each position group, shared by the CSV reader (which recognises
/// them) and the writer (which writes them), so both spell them once. Internal to
/// lib/telemetry.

#include "telemetry/telemetry_csv.hpp"

namespace magcal::telemetry::detail {

/// One position group of the format: its frame and its three column names.
struct PositionGroup {
    PositionFrame frame;
    const char* names[3];
};

/// Every group, in PositionFrame order.
inline constexpr PositionGroup POSITION_GROUPS[] = {
    {PositionFrame::GCRS, {"eci_x_m", "eci_y_m", "eci_z_m"}},
    {PositionFrame::TEME, {"teme_x_m", "teme_y_m", "teme_z_m"}},
    {PositionFrame::ITRS, {"ecef_x_m", "ecef_y_m", "ecef_z_m"}},
    {PositionFrame::GEODETIC, {"lat_deg", "lon_deg", "alt_m"}},
};

}  // namespace magcal::telemetry::detail
