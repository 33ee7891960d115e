#pragma once
/// @file field_test_support.hpp
/// @brief Helpers for the field tests: the shipped data directory, a tiny CSV reader for the
/// NOAA test tables, per-test temporary directories and file helpers.

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

namespace magcal::field::test {

inline std::filesystem::path dataDir() {
    return std::filesystem::path(MAGCAL_SOURCE_DIR) / "data" / "wmm";
}

/// One CSV row: column name → text.
using Row = std::map<std::string, std::string>;

struct Table {
    std::vector<std::string> columns;
    std::vector<Row> rows;
    std::vector<std::size_t> lineNumbers;
};

inline std::vector<std::string> splitCsv(const std::string& line) {
    std::vector<std::string> out;
    std::string cell;
    std::istringstream is(line);
    while (std::getline(is, cell, ',')) {
        if (!cell.empty() && cell.back() == '\r') {
            cell.pop_back();
        }
        out.push_back(cell);
    }
    if (!line.empty() && line.back() == ',') {
        out.emplace_back();
    }
    return out;
}

inline Table readCsv(const std::filesystem::path& file) {
    Table t;
    std::ifstream in(file);
    std::string line;
    std::size_t number = 0;
    while (std::getline(in, line)) {
        ++number;
        if (line.empty()) {
            continue;
        }
        auto cells = splitCsv(line);
        if (t.columns.empty()) {
            t.columns = cells;
            continue;
        }
        Row r;
        for (std::size_t i = 0; i < cells.size() && i < t.columns.size(); ++i) {
            r[t.columns[i]] = cells[i];
        }
        t.rows.push_back(std::move(r));
        t.lineNumbers.push_back(number);
    }
    return t;
}

/// One unit of the last printed digit of a decimal text ("0.52" → 0.01, "62.723738" → 1e-6).
inline double printedUnit(const std::string& text) {
    const auto dot = text.find('.');
    if (dot == std::string::npos) {
        return 1.0;
    }
    return std::pow(10.0, -static_cast<double>(text.size() - dot - 1));
}

/// A fresh, empty directory under the build tree, unique per test (ctest runs tests in
/// parallel processes).
inline std::filesystem::path freshDir(const std::string& tag) {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    std::string name = tag;
    if (info != nullptr) {
        name += std::string("_") + info->test_suite_name() + "_" + info->name();
    }
    for (char& c : name) {
        if (c == '/') {
            c = '_';
        }
    }
    const auto dir = std::filesystem::path(MAGCAL_BINARY_DIR) / "test-tmp" / "field" / name;
    std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir);
    return dir;
}

inline std::string readFile(const std::filesystem::path& p) {
    std::ifstream in(p, std::ios::binary);
    std::ostringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

inline void writeFile(const std::filesystem::path& p, const std::string& bytes) {
    std::ofstream out(p, std::ios::binary | std::ios::trunc);
    out << bytes;
}

}  // namespace magcal::field::test
