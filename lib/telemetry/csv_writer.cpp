// SPDX-License-Identifier: MIT
/// @file csv_writer.cpp
/// @brief The telemetry CSV writer: shortest round-trip numbers, lib/core's ISO 8601 times,
/// written to PATH.tmp and renamed on commit so that nothing half-written is left.

#include <fcntl.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include "core/number_text.hpp"
#include "core/time.hpp"
#include "telemetry/position_groups.hpp"
#include "telemetry/telemetry_csv.hpp"

namespace magcal::telemetry {

using detail::POSITION_GROUPS;

namespace {

/// time_utc is written to the microsecond: a double's own resolution in this era is ~0.24 µs.
constexpr int ISO_FRACTION_DIGITS = 6;

}  // namespace

struct CsvWriter::Impl {
    std::filesystem::path path;
    std::string tmpPath;
    std::FILE* file{nullptr};
    Columns cols;
    double invScale{1.0};
    std::uint64_t rows{0};
    std::string line;
    bool committed{false};

    ~Impl() {
        if (file != nullptr) {
            std::fclose(file);
        }
        if (!committed && !tmpPath.empty()) {
            std::remove(tmpPath.c_str());
        }
    }

    void num(double v) {
        char b[40];
        if (std::isnan(v)) {
            return;  // empty field
        }
        const auto r = std::to_chars(b, b + sizeof b, v);
        line.append(b, r.ptr);
    }
};

CsvWriter::CsvWriter(std::unique_ptr<Impl> impl) noexcept : m_impl(std::move(impl)) {}
CsvWriter::CsvWriter(CsvWriter&&) noexcept = default;
CsvWriter& CsvWriter::operator=(CsvWriter&&) noexcept = default;
CsvWriter::~CsvWriter() = default;

Result<CsvWriter> CsvWriter::create(const std::filesystem::path& path, const Columns& columns) {
    auto impl = std::make_unique<Impl>();
    impl->path = path;
    impl->cols = columns;
    impl->invScale = 1.0 / nanoteslaPer(columns.magUnit);
    impl->tmpPath = path.string() + ".tmp";
    impl->file = std::fopen(impl->tmpPath.c_str(), "wb");
    if (impl->file == nullptr) {
        const std::string msg = impl->tmpPath + ": cannot create: " + std::strerror(errno);
        impl->tmpPath.clear();
        return fail(ErrorCode::IO_ERROR, msg);
    }
    std::string h = columns.time == TimeColumn::UNIX_S ? "t_unix_s" : "time_utc";
    for (const auto& g : POSITION_GROUPS) {
        if (g.frame == columns.frame) {
            for (const char* n : g.names) {
                h += ',';
                h += n;
            }
        }
    }
    const std::string suffix =
        columns.magUnit == MagUnit::NT ? "" : "_" + std::string(toString(columns.magUnit));
    h += ",mag_x" + suffix + ",mag_y" + suffix + ",mag_z" + suffix;
    if (columns.hasPayloadCurrent) {
        h += ",payload_current_a";
    }
    if (columns.hasEclipse) {
        h += ",eclipse";
    }
    if (columns.hasTemp) {
        h += ",temp_c";
    }
    for (const auto& n : columns.hk) {
        h += "," + n;
    }
    for (const auto& n : columns.extra) {
        h += "," + n;
    }
    h += '\n';
    if (std::fwrite(h.data(), 1, h.size(), impl->file) != h.size()) {
        return fail(ErrorCode::IO_ERROR, impl->tmpPath + ": write failed");
    }
    impl->line.reserve(512);
    return CsvWriter(std::move(impl));
}

Result<void> CsvWriter::write(const Sample& s) {
    Impl& im = *m_impl;
    if (s.hk.size() != im.cols.hk.size() || s.extra.size() != im.cols.extra.size()) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    "telemetry writer: row has " + std::to_string(s.hk.size()) + " hk and " +
                        std::to_string(s.extra.size()) + " extra values, header has " +
                        std::to_string(im.cols.hk.size()) + " and " +
                        std::to_string(im.cols.extra.size()));
    }
    im.line.clear();
    if (im.cols.time == TimeColumn::UNIX_S) {
        im.num(s.t_unix_s);
    } else {
        std::array<char, time::ISO8601_MAX_CHARS + 1> b{};
        const std::size_t n = time::formatIso8601To(s.t_unix_s, ISO_FRACTION_DIGITS, b);
        if (n == 0) {
            return fail(ErrorCode::INVALID_ARGUMENT,
                        im.tmpPath + ": row " + std::to_string(im.rows + 1) + ": time " +
                            numberText(s.t_unix_s) +
                            " (t_unix_s) has no ISO 8601 form (finite, years 0001..9999)");
        }
        im.line.append(b.data(), n);
    }
    for (double v : s.pos) {
        im.line += ',';
        im.num(v);
    }
    for (double v : s.mag_nT) {
        im.line += ',';
        im.num(v * im.invScale);
    }
    if (im.cols.hasPayloadCurrent) {
        im.line += ',';
        im.num(s.payloadCurrent_A);
    }
    if (im.cols.hasEclipse) {
        im.line += ',';
        if (s.eclipse >= 0) {
            im.line += s.eclipse != 0 ? '1' : '0';
        }
    }
    if (im.cols.hasTemp) {
        im.line += ',';
        im.num(s.temp_C);
    }
    for (double v : s.hk) {
        im.line += ',';
        im.num(v);
    }
    for (std::string_view v : s.extra) {
        im.line += ',';
        im.line += v;
    }
    im.line += '\n';
    if (std::fwrite(im.line.data(), 1, im.line.size(), im.file) != im.line.size()) {
        return fail(ErrorCode::IO_ERROR, im.tmpPath + ": write failed: " + std::strerror(errno));
    }
    ++im.rows;
    return {};
}

Result<void> CsvWriter::commit() {
    Impl& im = *m_impl;
    if (im.file == nullptr) {
        return fail(ErrorCode::INVALID_ARGUMENT, im.path.string() + ": already committed");
    }
    const bool ok = std::fflush(im.file) == 0 && ::fsync(::fileno(im.file)) == 0;
    const int closed = std::fclose(im.file);
    im.file = nullptr;
    if (!ok || closed != 0) {
        return fail(ErrorCode::IO_ERROR, im.tmpPath + ": write failed: " + std::strerror(errno));
    }
    if (std::rename(im.tmpPath.c_str(), im.path.c_str()) != 0) {
        return fail(ErrorCode::IO_ERROR, "cannot rename " + im.tmpPath + " to " + im.path.string() +
                                             ": " + std::strerror(errno));
    }
    im.committed = true;
    // Make the rename durable: fsync the directory (best effort).
    std::filesystem::path dir = im.path.parent_path();
    if (dir.empty()) {
        dir = ".";
    }
    const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY);
    if (fd >= 0) {
        (void)::fsync(fd);
        ::close(fd);
    }
    return {};
}

std::uint64_t CsvWriter::rows() const noexcept {
    return m_impl->rows;
}

}  // namespace magcal::telemetry
