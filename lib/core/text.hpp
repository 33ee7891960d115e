#pragma once
/// @file text.hpp
/// @brief Small text helpers shared by the parsers (CSV reader, SET strings, model files, CLI
/// lists). Header-only, allocation-free, `noexcept`: they only move the ends of a view.

#include <string_view>

namespace magcal::text {

/// The C locale's `isspace` set: space, tab, newline, vertical tab, form feed, carriage return.
inline constexpr std::string_view ASCII_SPACE = " \t\n\v\f\r";
/// Space and tab: the blanks inside one line (a CLI list, a CSV field once its line end is off).
inline constexpr std::string_view SPACE_TAB = " \t";
/// Space, tab and carriage return: the blanks of a line read from a file that may be CRLF.
inline constexpr std::string_view SPACE_TAB_CR = " \t\r";

/// `s` without leading and trailing characters of `blanks`. Each parser passes the set its
/// format allows, so one helper serves them without widening what any of them accepts.
/// @param[in] s      text (a view; the result views the same storage)
/// @param[in] blanks characters to strip from both ends (default: ASCII_SPACE)
/// @return the trimmed view (empty when `s` has only blanks)
[[nodiscard]] constexpr std::string_view trim(std::string_view s,
                                              std::string_view blanks = ASCII_SPACE) noexcept {
    const std::size_t b = s.find_first_not_of(blanks);
    if (b == std::string_view::npos) {
        return {};
    }
    const std::size_t e = s.find_last_not_of(blanks);
    return s.substr(b, e - b + 1);
}

}  // namespace magcal::text
