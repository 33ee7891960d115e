#pragma once
/// @file names.hpp
/// @brief Text names of the IDL enumerations (for logs, `magcal echo --json` and command
/// parsing). Names are the enumerator names without their prefix, lower case, with '-':
/// MODE_AUTO = "auto", REJECT_WMM_MAGNITUDE = "wmm-magnitude", COMMAND_SET_MODE = "set-mode".

#include <optional>
#include <string_view>

#include "idl/magcal.h"

namespace magcal::dds {

std::string_view toString(magcal_ModelKind v) noexcept;
std::string_view toString(magcal_EstimatorKind v) noexcept;
std::string_view toString(magcal_ParamOrigin v) noexcept;
std::string_view toString(magcal_HkChannel v) noexcept;
std::string_view toString(magcal_Mode v) noexcept;
std::string_view toString(magcal_Health v) noexcept;
std::string_view toString(magcal_RejectReason v) noexcept;
std::string_view toString(magcal_CommandKind v) noexcept;
std::string_view toString(magcal_RevertTarget v) noexcept;
std::string_view toString(magcal_AckReason v) noexcept;
std::string_view toString(magcal_OrbitFrame v) noexcept;
std::string_view toString(magcal_OrbitSource v) noexcept;
std::string_view toString(magcal_CompareState v) noexcept;

std::optional<magcal_Mode> modeFromString(std::string_view s) noexcept;
std::optional<magcal_CommandKind> commandKindFromString(std::string_view s) noexcept;
std::optional<magcal_RevertTarget> revertTargetFromString(std::string_view s) noexcept;

/// Copy `text` into a fixed char array, truncating, always NUL-terminated.
template <std::size_t N>
void copyText(char (&dst)[N], std::string_view text) noexcept {
    const std::size_t n = text.size() < N - 1 ? text.size() : N - 1;
    for (std::size_t i = 0; i < n; ++i) {
        dst[i] = text[i];
    }
    for (std::size_t i = n; i < N; ++i) {
        dst[i] = '\0';
    }
}

/// View of a fixed char array up to its first NUL (or its whole length).
template <std::size_t N>
std::string_view textOf(const char (&src)[N]) noexcept {
    std::size_t n = 0;
    while (n < N && src[n] != '\0') {
        ++n;
    }
    return {src, n};
}

}  // namespace magcal::dds
