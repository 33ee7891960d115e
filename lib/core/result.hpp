#pragma once
/// @file result.hpp
/// @brief Errors as values for the whole project: `Result<T>` is `tl::expected<T, Error>`.
///
/// Policy (see README "Conventions"):
/// - Functions that can fail return `Result<T>`; no exceptions cross a module boundary. Code that
///   calls a throwing library (GeographicLib, toml++, CLI11) catches at the call and converts.
/// - `Error::message` is for humans and names the bad value, file and line where there is one.
/// - Hot-path functions (per sample) must not allocate, so they return a small enum code instead
///   and leave the message to a `describe()` function outside the loop.

#include <string>
#include <string_view>
#include <utility>

#include <tl/expected.hpp>

namespace magcal {

/// Broad error classes. Modules add detail in the message, not new codes, unless a caller must
/// branch on the difference.
enum class ErrorCode : unsigned char {
    INVALID_ARGUMENT,  ///< a value is malformed, non-finite or out of range
    OUT_OF_RANGE,      ///< a valid value outside a model's validity (time, height)
    NOT_FOUND,         ///< a file, device or model is missing
    CORRUPT,           ///< a file or message exists but cannot be decoded or fails a checksum
    IO_ERROR,          ///< an operating-system call failed (errno is in the message)
    TIMEOUT,           ///< a bounded wait ran out
    DEVICE_FAULT,      ///< hardware answered, but wrongly
    NOT_CONVERGED,     ///< an iterative estimator stopped without meeting its criterion
    DEGENERATE,        ///< the data cannot determine the requested quantity
    UNSUPPORTED,       ///< a valid request this build or platform cannot serve
    INTERNAL,          ///< a broken invariant: a bug
};

/// Human-readable name of an error code, e.g. "OUT_OF_RANGE".
constexpr std::string_view toString(ErrorCode code) noexcept {
    switch (code) {
        case ErrorCode::INVALID_ARGUMENT:
            return "INVALID_ARGUMENT";
        case ErrorCode::OUT_OF_RANGE:
            return "OUT_OF_RANGE";
        case ErrorCode::NOT_FOUND:
            return "NOT_FOUND";
        case ErrorCode::CORRUPT:
            return "CORRUPT";
        case ErrorCode::IO_ERROR:
            return "IO_ERROR";
        case ErrorCode::TIMEOUT:
            return "TIMEOUT";
        case ErrorCode::DEVICE_FAULT:
            return "DEVICE_FAULT";
        case ErrorCode::NOT_CONVERGED:
            return "NOT_CONVERGED";
        case ErrorCode::DEGENERATE:
            return "DEGENERATE";
        case ErrorCode::UNSUPPORTED:
            return "UNSUPPORTED";
        case ErrorCode::INTERNAL:
            return "INTERNAL";
    }
    return "UNKNOWN";
}

/// An error: a code to branch on and a message for people.
struct Error {
    ErrorCode code{ErrorCode::INTERNAL};
    std::string message;
};

/// The result type of every fallible, non-hot-path function.
template <typename T>
using Result = tl::expected<T, Error>;

/// Build the unexpected branch: `return fail(ErrorCode::NOT_FOUND, "no file " + path);`
inline tl::unexpected<Error> fail(ErrorCode code, std::string message) {
    return tl::unexpected<Error>(Error{code, std::move(message)});
}

}  // namespace magcal
