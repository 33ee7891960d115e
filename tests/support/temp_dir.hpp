// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file temp_dir.hpp
/// @brief A fresh directory per test under the build tree, removed at the end:
/// `MAGCAL_BINARY_DIR/test-tmp/GROUP/Suite.Name`. Tests get MAGCAL_BINARY_DIR as a compile
/// definition (magcal_add_gtest); link `magcal_test_support` for the include path.

#include <filesystem>
#include <string>
#include <string_view>
#include <system_error>

#include <gtest/gtest.h>

namespace magcal::test {

class TempDir {
public:
    /// @param[in] group the test program's folder under test-tmp (e.g. "state_store")
    explicit TempDir(std::string_view group) {
        const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
        m_path = std::filesystem::path(MAGCAL_BINARY_DIR) / "test-tmp" / std::string(group) /
                 (std::string(info->test_suite_name()) + "." + info->name());
        std::filesystem::remove_all(m_path);
        std::filesystem::create_directories(m_path);
    }
    ~TempDir() {
        std::error_code ec;
        std::filesystem::remove_all(m_path, ec);
    }
    TempDir(const TempDir&) = delete;
    TempDir& operator=(const TempDir&) = delete;
    std::string str() const { return m_path.string(); }
    std::filesystem::path path() const { return m_path; }

private:
    std::filesystem::path m_path;
};

}  // namespace magcal::test
