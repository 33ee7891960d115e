#pragma once
/// @file time.hpp
/// @brief Time scales for magcal: UTC as Unix seconds, ISO 8601, TAI/TT through ERFA's
/// leap-second table, UT1 = UTC + DUT1, two-part Julian dates for ERFA, and the decimal year the
/// field model takes.
///
/// **The one time representation** crossing module boundaries is `double t_unix_s`: UTC as POSIX
/// ("Unix") seconds since 1970-01-01T00:00:00Z, with a fractional part. POSIX time has exactly
/// 86400 s per day and does not count leap seconds, so it is *not* a uniform time scale across a
/// leap second. A `double` resolves about 0.24 µs in 2026, ample for LEO (7.6 km/s → 2 mm).
///
/// **Leap seconds** (decided and tested):
/// - Parsing `23:59:60[.f]` is accepted only on a day that ends in a leap second according to
///   ERFA's table (e.g. 2016-12-31); elsewhere it is an error. It maps by the POSIX formula, so
///   `2016-12-31T23:59:60.5Z` gives the same `t_unix_s` as `2017-01-01T00:00:00.5Z`
///   (1483228800.5). POSIX time cannot tell the two apart; a stream that carries a leap second
///   therefore repeats one second of Unix time, exactly like `CLOCK_REALTIME`.
/// - Formatting never writes `:60`.
/// - TAI−UTC for a `t_unix_s` is the value in force at that instant (37 s from 2017-01-01).
///
/// **Validity of the leap-second table.** ERFA's table starts at 1960-01-01 (UTC did not exist
/// earlier) and ERFA trusts it up to five years after its release year: for liberfa 2.0.0 that is
/// 2027-01-01T00:00:00Z (see `leapTableEnd_unix_s()`). TAI/TT outside that range is an
/// OUT_OF_RANGE error, except that `TimeConfig::allowLeapTableExtrapolation` lets dates after the
/// end use the last TAI−UTC value (37 s). Set it once an IERS Bulletin C confirms that no new leap
/// second has been announced, or upgrade liberfa.
///
/// **Errors.** Parsing and formatting are not hot-path functions: they return `Result<T>` whose
/// message names the text and the 1-based character position at fault. The time-scale functions
/// may run per sample, so they are `noexcept`, never allocate and return a small `TimeFault`;
/// `describe()` (or `explain()`) turns a fault into an `Error` naming the value, outside the loop.
///
/// Pure: no clocks, no I/O, no global state. All functions are thread-safe.

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>

#include <tl/expected.hpp>

#include "core/result.hpp"

namespace magcal::time {

inline constexpr double UNIX_EPOCH_JD = 2440587.5;  ///< Julian date of 1970-01-01T00:00:00
inline constexpr double J2000_JD = 2451545.0;       ///< Julian date of J2000.0 (TT)
inline constexpr double TT_MINUS_TAI_S = 32.184;    ///< TT − TAI [s], exact by definition
inline constexpr double SECONDS_PER_DAY = 86400.0;  ///< POSIX day [s]
/// Largest |UT1 − UTC| accepted by `validate(TimeConfig)` [s]. IERS keeps it under 0.9 s.
inline constexpr double MAX_ABS_DUT1_S = 1.0;

/// Why a time-scale computation failed. Small, so per-sample functions can return it.
enum class TimeFault : std::uint8_t {
    NON_FINITE,         ///< t is NaN or infinite
    OUTSIDE_CALENDAR,   ///< t is outside years 1..9999 (ISO 8601 four-digit years)
    BEFORE_LEAP_TABLE,  ///< before 1960-01-01: UTC and ERFA's leap-second table do not exist
    AFTER_LEAP_TABLE,   ///< after `leapTableEnd_unix_s()` and extrapolation was not allowed
};

/// Name of a fault, e.g. "AFTER_LEAP_TABLE".
std::string_view toString(TimeFault fault) noexcept;

/// An `Error` for `fault` at `t_unix_s`, naming the value (and its ISO 8601 form where it has
/// one). OUT_OF_RANGE for the leap-table faults, INVALID_ARGUMENT otherwise. Allocates.
Error describe(TimeFault fault, double t_unix_s);

/// Converts a per-sample result into a `Result<T>` with a message: `explain(utcToTt(t), t)`.
template <typename T>
Result<T> explain(const tl::expected<T, TimeFault>& r, double t_unix_s) {
    if (r) {
        return *r;
    }
    return tl::unexpected<Error>(describe(r.error(), t_unix_s));
}

/// Settings of the time scales. Defaults: DUT1 = 0, no extrapolation past the leap-second table.
struct TimeConfig {
    double dut1_s{0.0};  ///< [s] UT1 − UTC (IERS Bulletin A "DUT1"/"UT1-UTC"), |x| ≤ 1 s
    bool allowLeapTableExtrapolation{false};  ///< after the table's end, hold the last TAI−UTC
};

/// Checks a configuration: DUT1 finite and within ±MAX_ABS_DUT1_S. The message names the value.
Result<void> validate(const TimeConfig& cfg);

/// A two-part Julian date as ERFA takes it (`jd1 + jd2` days). `jd1` is a whole day at midnight
/// (ends in .5) and `jd2` the day fraction, which keeps ~20 ps resolution.
struct JulianDate {
    double jd1{UNIX_EPOCH_JD};  ///< [d] large part
    double jd2{0.0};            ///< [d] small part
    /// The sum in days (loses precision: for display and coarse use only).
    [[nodiscard]] double days() const noexcept { return jd1 + jd2; }
};

/// A broken-down UTC time (proleptic Gregorian calendar).
struct CivilTime {
    int year{1970};      ///< 1..9999
    int month{1};        ///< 1..12
    int day{1};          ///< 1..31
    int hour{0};         ///< 0..23
    int minute{0};       ///< 0..59
    double second{0.0};  ///< [s] 0 ≤ second < 60 (61 only for a parsed leap second)
};

// --- text ----------------------------------------------------------------------------------

/// Parses an ISO 8601 / RFC 3339 UTC time into Unix seconds. Accepted:
/// `YYYY-MM-DD`, then optionally `T` (or `t` or a space) and `hh:mm`, `:ss`, a fraction
/// (`.` or `,` and any number of digits), then optionally `Z`/`z` or an offset `±hh:mm`,
/// `±hhmm` or `±hh`. A missing designator means UTC (the telemetry column is `time_utc`).
/// Examples: `2026-12-14T00:00:00Z`, `2026-12-14T00:00:00.25Z`, `2026-12-14T01:00:00+01:00`,
/// `2026-12-14`. `23:59:60` only on a leap-second day (see the file comment).
/// @return t_unix_s, or INVALID_ARGUMENT naming the text and the 1-based position at fault.
Result<double> parseIso8601(std::string_view text);

/// Parses the Unix form of interfaces.md, `@SECONDS` (e.g. `@1797206400.5`, `@-1.5`).
/// @return t_unix_s, or INVALID_ARGUMENT for garbage, trailing text, NaN or inf.
Result<double> parseUnixForm(std::string_view text);

/// Parses either form: `@...` as `parseUnixForm`, anything else as `parseIso8601`. Leading and
/// trailing blanks are ignored. This is what `--time` uses; the telemetry CSV's `time_utc`
/// column takes `parseIso8601` itself (ISO 8601 only, the same rules).
Result<double> parseTime(std::string_view text);

/// Formats `t_unix_s` as `YYYY-MM-DDThh:mm:ss[.fff]Z`, rounded to `fractionDigits` (0..9)
/// decimals. Never writes `:60`.
/// @return the text, or INVALID_ARGUMENT for a non-finite t / bad digit count, OUT_OF_RANGE for
/// a year outside 1..9999.
Result<std::string> formatIso8601(double t_unix_s, int fractionDigits = 3);

/// Longest text `formatIso8601` writes: `YYYY-MM-DDThh:mm:ss.fffffffffZ`.
inline constexpr std::size_t ISO8601_MAX_CHARS = 30;

/// `formatIso8601` into a caller's buffer, without allocating (for writers of many rows). The
/// same text; no terminator counted.
/// @return the characters written, or 0 when `formatIso8601` would fail or `out` holds fewer
/// than the text plus a terminator (ISO8601_MAX_CHARS + 1 always suffices)
std::size_t formatIso8601To(double t_unix_s, int fractionDigits, std::span<char> out) noexcept;

// --- calendar ------------------------------------------------------------------------------

/// Breaks `t_unix_s` into a civil UTC date and time (second in [0, 60)). Pure arithmetic.
tl::expected<CivilTime, TimeFault> toCivil(double t_unix_s) noexcept;

/// The inverse of `toCivil`, validating every field (leap-second rule as in parsing).
/// @return t_unix_s, or INVALID_ARGUMENT naming the bad field and value.
Result<double> fromCivil(const CivilTime& civil);

/// Decimal year, as GeographicLib `MagneticModel` and the WMM take time:
///   `year + (t − t_start) / (t_end − t_start)`,
/// where `year` is the UTC calendar year containing t, `t_start` is its 1 January 00:00:00 UTC
/// and `t_end` the next year's, both in Unix seconds. So the year length is 365 or 366 days of
/// 86400 s (leap seconds are not counted), 2024-07-02T00:00:00Z is 2024 + 183/366 and
/// 2025-01-01T00:00:00Z is exactly 2025.0. No leap table is needed.
tl::expected<double, TimeFault> decimalYear(double t_unix_s) noexcept;

/// The inverse of `decimalYear` (same definition). Handy for the simulator and tests.
tl::expected<double, TimeFault> fromDecimalYear(double year) noexcept;

// --- time scales ---------------------------------------------------------------------------

/// First Unix time at which ERFA no longer trusts its leap-second table (the start of the year
/// after the table's five-year horizon; 2027-01-01T00:00:00Z = 1798761600 for liberfa 2.0.0).
double leapTableEnd_unix_s() noexcept;

/// TAI − UTC [s] in force at `t_unix_s` (ERFA `eraDat`; includes the pre-1972 drift terms).
/// 37 s from 2017-01-01.
tl::expected<double, TimeFault> taiMinusUtc_s(double t_unix_s, const TimeConfig& cfg = {}) noexcept;

/// UTC as ERFA's two-part quasi Julian date. For Unix time this is just
/// `UNIX_EPOCH_JD + t/86400` split at midnight (POSIX never represents the leap second itself).
tl::expected<JulianDate, TimeFault> utcToJulianDate(double t_unix_s) noexcept;

/// TAI = UTC + (TAI − UTC), as a two-part Julian date.
tl::expected<JulianDate, TimeFault> utcToTai(double t_unix_s, const TimeConfig& cfg = {}) noexcept;

/// TT = TAI + 32.184 s, as a two-part Julian date (what ERFA's precession-nutation takes).
tl::expected<JulianDate, TimeFault> utcToTt(double t_unix_s, const TimeConfig& cfg = {}) noexcept;

/// UT1 = UTC + DUT1 (`cfg.dut1_s`), as a two-part Julian date (what the Earth rotation angle
/// and GMST take). Needs no leap table.
tl::expected<JulianDate, TimeFault> utcToUt1(double t_unix_s, const TimeConfig& cfg = {}) noexcept;

}  // namespace magcal::time
