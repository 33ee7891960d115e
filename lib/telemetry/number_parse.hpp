#pragma once
/// @file number_parse.hpp
/// @brief The CSV reader's number parse, in a header of its own so that its test and the
/// telemetry bench call exactly what the reader calls. Not part of the reader's interface.
///
/// `parseFloat` is the general parse: fast_float (Debian libfast-float-dev), with the range
/// rule of `std::from_chars` added (fast_float 3.9 returns ±inf for an overflow and 0 for an
/// underflow with no error; `std::from_chars` reports result_out_of_range), so a field reads the
/// same as it did with `std::from_chars` and a value beyond the double range stays a bad field.

#include <cmath>
#include <system_error>

#include <fast_float/fast_float.h>

namespace magcal::telemetry::detail {

/// Result of parseFloat: where the number ended and whether it was read.
struct FloatParse {
    const char* ptr;  ///< one past the number's last character (`first` when none)
    std::errc ec;     ///< {} when read; invalid_argument; result_out_of_range
};

/// `std::from_chars(first, last, v)` (chars_format::general): the longest prefix that is a
/// decimal floating-point number, `inf`, `infinity` or `nan[(...)]` (any case), optional
/// leading '-', no leading '+' or blank. `v` is left unchanged unless the result is {}.
/// A finite number whose value is beyond the double range (overflow, or an underflow to zero)
/// is result_out_of_range.
inline FloatParse parseFloat(const char* first, const char* last, double& v) noexcept {
    double x = 0.0;
    const auto r = fast_float::from_chars(first, last, x);
    if (r.ec != std::errc()) {
        return {r.ptr, r.ec};
    }
    const char* digits = first + (first < last && *first == '-' ? 1 : 0);
    const bool numeral = digits < r.ptr && ((*digits >= '0' && *digits <= '9') || *digits == '.');
    if (numeral && std::isinf(x)) {
        return {r.ptr, std::errc::result_out_of_range};
    }
    if (numeral && x == 0.0) {
        // An underflow to zero: a nonzero digit in the mantissa.
        for (const char* q = digits; q < r.ptr && *q != 'e' && *q != 'E'; ++q) {
            if (*q >= '1' && *q <= '9') {
                return {r.ptr, std::errc::result_out_of_range};
            }
        }
    }
    v = x;
    return {r.ptr, std::errc()};
}

}  // namespace magcal::telemetry::detail
