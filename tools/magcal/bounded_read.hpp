#pragma once
/// @file bounded_read.hpp
/// @brief Reading a whole input file with a size cap: every file the CLI slurps goes through
/// here, so a device (`/dev/zero`), a FIFO, a directory or a file far larger than any valid
/// input is refused at once, naming the file and the cap, instead of being read until memory
/// runs out. Header-only: the sources that use it are also compiled into tests on their own.

#include <sys/stat.h>

#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <string>
#include <string_view>

#include "core/result.hpp"

namespace magcal::cli {

/// What stat() says a path is, for messages ("a directory", "a character device", ...).
inline std::string_view fileKind(mode_t mode) noexcept {
    if (S_ISDIR(mode)) {
        return "a directory";
    }
    if (S_ISCHR(mode)) {
        return "a character device";
    }
    if (S_ISBLK(mode)) {
        return "a block device";
    }
    if (S_ISFIFO(mode)) {
        return "a FIFO";
    }
    if (S_ISSOCK(mode)) {
        return "a socket";
    }
    return "not a regular file";
}

/// Reads the regular file `path` whole, refusing anything else and anything above `maxBytes`.
/// @param[in] path      the file
/// @param[in] maxBytes  [bytes] the cap; a larger file is refused before any byte is read
/// @param[in] what      what the file is for messages, e.g. "parameter-set file"
/// @return the bytes, or NOT_FOUND (cannot open), INVALID_ARGUMENT (not a regular file, too
///         large; the message names the path, its size and the cap) or IO_ERROR
inline Result<std::string> readBoundedFile(const std::string& path, std::uint64_t maxBytes,
                                           std::string_view what) {
    struct stat st {};
    if (::stat(path.c_str(), &st) != 0) {
        return fail(ErrorCode::NOT_FOUND,
                    "cannot open " + path + ": " + std::string(std::strerror(errno)));
    }
    if (!S_ISREG(st.st_mode)) {
        return fail(ErrorCode::INVALID_ARGUMENT, path + " is " + std::string(fileKind(st.st_mode)) +
                                                     ", not a regular " + std::string(what));
    }
    const auto tooLarge = [&](std::uint64_t size) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    path + " is " + (size > maxBytes ? std::to_string(size) : "more than") +
                        " bytes, above the " + std::to_string(maxBytes) + "-byte limit of a " +
                        std::string(what));
    };
    if (static_cast<std::uint64_t>(st.st_size) > maxBytes) {
        return tooLarge(static_cast<std::uint64_t>(st.st_size));
    }
    std::FILE* f = std::fopen(path.c_str(), "rb");
    if (f == nullptr) {
        return fail(ErrorCode::NOT_FOUND,
                    "cannot open " + path + ": " + std::string(std::strerror(errno)));
    }
    std::string out(static_cast<std::size_t>(st.st_size), '\0');
    std::size_t got = std::fread(out.data(), 1, out.size(), f);
    // The file may have grown since stat(): read on, but never past the cap.
    char more[4096];
    std::size_t n = 0;
    while (!std::ferror(f) && (n = std::fread(more, 1, sizeof more, f)) > 0) {
        if (got + n > maxBytes) {
            std::fclose(f);
            return tooLarge(got + n);
        }
        out.resize(got);
        out.append(more, n);
        got += n;
    }
    const bool readError = std::ferror(f) != 0;
    std::fclose(f);
    if (readError) {
        return fail(ErrorCode::IO_ERROR, "cannot read " + path);
    }
    out.resize(got);
    return out;
}

}  // namespace magcal::cli
