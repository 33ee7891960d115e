#pragma once
/// @file number_parse.hpp
/// @brief The CSV reader's number parsing, in a header of its own so that its test and the
/// telemetry bench call exactly what the reader calls. Not part of the reader's interface.
///
/// `parseFloat` is the general parse: fast_float (Debian libfast-float-dev), with the range
/// rule of `std::from_chars` added (fast_float 3.9 returns ±inf for an overflow and 0 for an
/// underflow with no error; `std::from_chars` reports result_out_of_range), so a field reads the
/// same as it did with `std::from_chars` and a value beyond the double range stays a bad field.
/// `plainDecimal` is the exact fast path for the short plain decimals of fixed-format telemetry.

#include <cmath>
#include <cstdint>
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

/// Clinger's fast path for plain decimals: `-?[0-9]+(\.[0-9]+)?` with at most 19 digits whose
/// integer mantissa m is at most 2^53 and with k ≤ 22 fraction digits, ending at `e` or a ','.
/// Then m and 10^k are exact doubles and m / 10^k is one correctly rounded division: the
/// double parseFloat returns (tested against it). Anything else (exponent, more digits, 'inf',
/// a bad character) returns nullptr and the caller asks parseFloat.
/// @return one past the number, or nullptr
inline const char* plainDecimal(const char* p, const char* e, double& v) noexcept {
    static constexpr double POW10[23] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,
                                         1e8,  1e9,  1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
                                         1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};
    const bool negative = p < e && *p == '-';
    p += negative ? 1 : 0;
    std::uint64_t m = 0;
    int digits = 0, fraction = 0;
    const char* q = p;
    for (; q < e && *q >= '0' && *q <= '9'; ++q, ++digits) {
        m = m * 10U + static_cast<std::uint64_t>(*q - '0');
        if (digits >= 19) {
            return nullptr;
        }
    }
    if (q == p) {
        return nullptr;
    }
    if (q < e && *q == '.') {
        const char* f = ++q;
        for (; q < e && *q >= '0' && *q <= '9'; ++q, ++digits) {
            m = m * 10U + static_cast<std::uint64_t>(*q - '0');
            if (digits >= 19) {
                return nullptr;
            }
        }
        fraction = static_cast<int>(q - f);
        if (fraction == 0) {
            return nullptr;
        }
    }
    if ((q < e && *q != ',') || m > (std::uint64_t{1} << 53) || fraction > 22) {
        return nullptr;
    }
    const double x = static_cast<double>(m) / POW10[fraction];
    v = negative ? -x : x;
    return q;
}

}  // namespace magcal::telemetry::detail
