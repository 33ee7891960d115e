#pragma once
/// @file memory_file_system.hpp
/// @brief A daemon FileSystem in memory for the harnesses that drive the state store: no
/// failures (fault injection is state_store_test's business), no syscalls, deterministic.

#include <map>
#include <string>
#include <vector>

#include "app/file_system.hpp"

namespace magcal::fuzz {

/// Files in memory; no failures (fault injection is state_store_test's business).
class MemoryFileSystem final : public daemon::FileSystem {
public:
    std::map<std::string, std::vector<std::uint8_t>> files;

    magcal::Result<std::vector<std::uint8_t>> readFile(const std::string& path) override {
        const auto it = files.find(path);
        if (it == files.end()) {
            return magcal::fail(magcal::ErrorCode::NOT_FOUND, path + ": no such file");
        }
        return it->second;
    }
    magcal::Result<void> writeFileSynced(const std::string& path,
                                         std::span<const std::uint8_t> bytes) override {
        files[path].assign(bytes.begin(), bytes.end());
        return {};
    }
    magcal::Result<void> rename(const std::string& from, const std::string& to) override {
        const auto it = files.find(from);
        if (it == files.end()) {
            return magcal::fail(magcal::ErrorCode::NOT_FOUND, from + ": no such file");
        }
        files[to] = std::move(it->second);
        files.erase(from);
        return {};
    }
    magcal::Result<void> syncDir(const std::string&) override { return {}; }
    magcal::Result<void> makeDirs(const std::string&) override { return {}; }
    magcal::Result<void> remove(const std::string& path) override {
        files.erase(path);
        return {};
    }
};

}  // namespace magcal::fuzz
