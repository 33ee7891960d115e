#pragma once
/// @file telemetry_csv.hpp
/// @brief Streaming reader and writer for the telemetry CSV format of docs/design.md.
///
/// Format: one header row, comma-separated, one sample per row, no quoting.
/// - time: `t_unix_s` (UTC seconds since 1970, fractional) or `time_utc` (ISO 8601 as
///   `time::parseIso8601` reads it: `Z`, an offset or none; written with microseconds and `Z`)
/// - position, exactly one group: `eci_x_m,eci_y_m,eci_z_m` (GCRS/J2000),
///   `teme_x_m,teme_y_m,teme_z_m`, `ecef_x_m,ecef_y_m,ecef_z_m` (ITRS) or
///   `lat_deg,lon_deg,alt_m` (WGS84, height above the ellipsoid)
/// - field: `mag_x,mag_y,mag_z` in the unit given by the caller (`--mag-unit`, default nT), or
///   `mag_x_<unit>,...` with the unit in the name (`mag_x_uT`); the name wins.
/// - optional: `payload_current_a`, `eclipse` (0/1), `temp_c`, any `hk_*` column (a regressor)
/// - any other column is carried through as text.
///
/// The reader pulls fixed-size chunks (no per-row allocation after the first rows): a row's text
/// views stay valid only until the next call to `next()`.

#include <array>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "core/result.hpp"

namespace magcal::telemetry {

/// How the time of a row is written.
enum class TimeColumn : std::uint8_t { UNIX_S, ISO_UTC };

/// The position group of a file.
enum class PositionFrame : std::uint8_t {
    GCRS,      ///< eci_x_m,eci_y_m,eci_z_m [m]
    TEME,      ///< teme_x_m,teme_y_m,teme_z_m [m]
    ITRS,      ///< ecef_x_m,ecef_y_m,ecef_z_m [m]
    GEODETIC,  ///< lat_deg,lon_deg,alt_m [deg, deg, m] (WGS84)
};

/// Unit of the mag_* columns.
enum class MagUnit : std::uint8_t { NT, UT, MG, G, T };

/// "GCRS", "TEME", "ITRS", "GEODETIC".
std::string_view toString(PositionFrame frame) noexcept;
/// "nT", "uT", "mG", "G", "T".
std::string_view toString(MagUnit unit) noexcept;
/// Parse "nT|uT|mG|G|T" (exact case). The error names the bad text.
Result<MagUnit> parseMagUnit(std::string_view text);
/// Nanotesla per one unit, e.g. 1000 for uT.
double nanoteslaPer(MagUnit unit) noexcept;

inline constexpr double NOT_GIVEN = std::numeric_limits<double>::quiet_NaN();

/// One telemetry row, in SI-ish units (field always in nT).
struct Sample {
    double t_unix_s{0.0};                ///< [s] UTC seconds since 1970
    std::array<double, 3> pos{};         ///< [m] x,y,z; or [deg, deg, m] lat,lon,alt (GEODETIC)
    std::array<double, 3> mag_nT{};      ///< [nT] field as written, converted from the file's unit
    double payloadCurrent_A{NOT_GIVEN};  ///< [A] NaN when the column is absent or empty
    int eclipse{-1};                     ///< 0 sunlit, 1 eclipse, -1 absent or empty
    double temp_C{NOT_GIVEN};            ///< [degC] NaN when absent or empty
    std::span<const double> hk;          ///< hk_* values in header order (NaN when empty)
    std::span<const std::string_view> extra;  ///< unknown columns' text in header order
    std::uint64_t line{0};                    ///< 1-based line number in the file (header = 1)
};

/// The columns of a file, as read from its header (reader) or chosen by the caller (writer).
struct Columns {
    TimeColumn time{TimeColumn::UNIX_S};
    PositionFrame frame{PositionFrame::GCRS};
    MagUnit magUnit{MagUnit::NT};
    bool hasPayloadCurrent{false};
    bool hasEclipse{false};
    bool hasTemp{false};
    std::vector<std::string> hk;     ///< full names, e.g. "hk_array_current_a"
    std::vector<std::string> extra;  ///< carried-through columns
};

struct ReaderOptions {
    MagUnit magUnit{MagUnit::NT};      ///< unit of plain mag_x,mag_y,mag_z columns
    bool strict{false};                ///< a bad row is fatal instead of skipped and counted
    std::size_t maxKeptMessages{20};   ///< messages of skipped rows kept for the report
    std::size_t chunkBytes{1u << 20};  ///< read size; a row longer than this is an error
};

/// Streaming CSV reader. Not copyable; movable.
class CsvReader {
public:
    /// Open a file and parse its header. Errors (missing file, missing or duplicated columns,
    /// mixed frames, unknown unit, empty file) name the file and line.
    static Result<CsvReader> open(const std::filesystem::path& path, const ReaderOptions& opts);
    /// Read from an in-memory text (tests, stdin slurped by the caller). `name` is used in
    /// messages in place of a file name.
    static Result<CsvReader> fromString(std::string text, const ReaderOptions& opts,
                                        std::string name = "<string>");

    CsvReader(CsvReader&&) noexcept;
    CsvReader& operator=(CsvReader&&) noexcept;
    CsvReader(const CsvReader&) = delete;
    CsvReader& operator=(const CsvReader&) = delete;
    ~CsvReader();

    /// The header's columns (magUnit is the unit actually used).
    const Columns& columns() const noexcept;
    /// Read the next good row into `out`.
    /// @return true with a row, false at the end of the file; an error (strict mode: any bad
    /// row; always: an I/O error or a row longer than the chunk) names the file and line.
    Result<bool> next(Sample& out);
    /// Rows skipped as malformed so far (non-strict mode).
    std::uint64_t skippedRows() const noexcept;
    /// The first `maxKeptMessages` messages of skipped rows, e.g. "f.csv:17: time not increasing".
    const std::vector<std::string>& skippedMessages() const noexcept;
    /// Lines consumed so far (including the header).
    std::uint64_t linesRead() const noexcept;
    /// Bytes of the lines consumed so far (including the header and the line ends): with the
    /// file size, the fraction done (progress and ETA).
    std::uint64_t bytesRead() const noexcept;

private:
    struct Impl;
    explicit CsvReader(std::unique_ptr<Impl> impl) noexcept;
    std::unique_ptr<Impl> m_impl;
};

/// Streaming CSV writer. Writes `PATH.tmp.*` and renames it to PATH in `commit()`; destroying
/// an uncommitted writer removes the temporary file, so nothing half-written is left.
class CsvWriter {
public:
    /// Create the temporary file and write the header. `columns.magUnit` is the output unit.
    static Result<CsvWriter> create(const std::filesystem::path& path, const Columns& columns);

    CsvWriter(CsvWriter&&) noexcept;
    CsvWriter& operator=(CsvWriter&&) noexcept;
    CsvWriter(const CsvWriter&) = delete;
    CsvWriter& operator=(const CsvWriter&) = delete;
    ~CsvWriter();

    /// Append a row. `s.hk` and `s.extra` must have the sizes given at create(). Numbers are
    /// written with the shortest text that reads back to the same double.
    Result<void> write(const Sample& s);
    /// Flush, fsync, close and rename over PATH.
    Result<void> commit();
    /// Rows written so far.
    std::uint64_t rows() const noexcept;

private:
    struct Impl;
    explicit CsvWriter(std::unique_ptr<Impl> impl) noexcept;
    std::unique_ptr<Impl> m_impl;
};

}  // namespace magcal::telemetry
