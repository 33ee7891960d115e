#pragma once
/// @file units.hpp
/// @brief Unit constants. Quantities carry their unit in their name (`field_S_nT`, `alt_m`);
/// these constants are the only place conversion factors are written.

namespace magcal::units {

inline constexpr double NT_PER_T = 1.0e9;   ///< nanotesla per tesla
inline constexpr double NT_PER_UT = 1.0e3;  ///< nanotesla per microtesla
inline constexpr double NT_PER_MG = 100.0;  ///< nanotesla per milligauss
inline constexpr double NT_PER_G = 1.0e5;   ///< nanotesla per gauss
inline constexpr double PI = 3.14159265358979323846;
inline constexpr double RAD_PER_DEG = PI / 180.0;
inline constexpr double DEG_PER_RAD = 180.0 / PI;
inline constexpr double M_PER_KM = 1000.0;
inline constexpr double S_PER_DAY = 86400.0;

}  // namespace magcal::units
