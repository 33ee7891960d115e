// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file file_system.hpp
/// @brief The few file operations the state store needs, behind an interface so tests can
/// inject failures (ENOSPC, EIO) that cannot be produced for real on this machine.

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "core/result.hpp"

namespace magcal::daemon {

/// File operations; every failure is a value whose message names the path and errno text.
class FileSystem {
public:
    virtual ~FileSystem() = default;
    /// Whole file. NOT_FOUND if it does not exist, IO_ERROR otherwise.
    virtual Result<std::vector<std::uint8_t>> readFile(const std::string& path) = 0;
    /// Create or truncate `path` (mode 0640), write all bytes, fsync, close.
    virtual Result<void> writeFileSynced(const std::string& path,
                                         std::span<const std::uint8_t> bytes) = 0;
    /// rename(2): atomic replacement of `to`.
    virtual Result<void> rename(const std::string& from, const std::string& to) = 0;
    /// fsync the directory so a rename in it is durable.
    virtual Result<void> syncDir(const std::string& dir) = 0;
    /// mkdir -p (mode 0750); succeeds if it exists as a directory.
    virtual Result<void> makeDirs(const std::string& dir) = 0;
    /// unlink(2); succeeds if the file does not exist.
    virtual Result<void> remove(const std::string& path) = 0;
};

/// The real thing: POSIX calls, EINTR retried, short writes continued.
class PosixFileSystem final : public FileSystem {
public:
    Result<std::vector<std::uint8_t>> readFile(const std::string& path) override;
    Result<void> writeFileSynced(const std::string& path,
                                 std::span<const std::uint8_t> bytes) override;
    Result<void> rename(const std::string& from, const std::string& to) override;
    Result<void> syncDir(const std::string& dir) override;
    Result<void> makeDirs(const std::string& dir) override;
    Result<void> remove(const std::string& path) override;
};

}  // namespace magcal::daemon
