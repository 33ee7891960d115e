#pragma once
/// @file number_text.hpp
/// @brief `numberText(v)`: the shortest text that reads back as exactly `v`, for error messages
/// that name a value. Plain decimal for everyday magnitudes ("400000", "0.33", "1797206400.5"),
/// exponent form only for very small or large ones ("1e+300"), "nan"/"inf" for non-finite.

#include <array>
#include <charconv>
#include <cmath>
#include <string>

namespace magcal {

/// Shortest round-trip text of `v` (see the file comment). Allocates; not for the hot path.
inline std::string numberText(double v) {
    std::array<char, 400> buf{};
    const double a = std::fabs(v);
    const bool plain = std::isfinite(v) && (a == 0.0 || (a >= 1e-5 && a < 1e16));
    const auto res =
        plain ? std::to_chars(buf.data(), buf.data() + buf.size(), v, std::chars_format::fixed)
              : std::to_chars(buf.data(), buf.data() + buf.size(), v);
    return std::string(buf.data(), res.ptr);
}

}  // namespace magcal
