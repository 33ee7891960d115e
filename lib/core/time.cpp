#include "core/time.hpp"

#include <array>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <span>
#include <string>
#include <string_view>
#include <system_error>

#include <erfa.h>
#include <erfaextra.h>

#include "core/number_text.hpp"
#include "core/text.hpp"

namespace magcal::time {
namespace {

constexpr std::int64_t SECONDS_PER_DAY_I = 86400;
constexpr int MIN_YEAR = 1;
constexpr int MAX_YEAR = 9999;
constexpr int FIRST_UTC_YEAR = 1960;  // ERFA's table (and UTC itself) starts on 1960-01-01

// Days since 1970-01-01 of a proleptic Gregorian date (H. Hinnant, "chrono-compatible low-level
// date algorithms"). Exact for any int year.
constexpr std::int64_t daysFromCivil(std::int64_t y, unsigned m, unsigned d) noexcept {
    y -= m <= 2 ? 1 : 0;
    const std::int64_t era = (y >= 0 ? y : y - 399) / 400;
    const auto yoe = static_cast<unsigned>(y - era * 400);
    const unsigned doy = (153 * (m > 2 ? m - 3 : m + 9) + 2) / 5 + d - 1;
    const unsigned doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    return era * 146097 + static_cast<std::int64_t>(doe) - 719468;
}

struct Ymd {
    int y;
    int m;
    int d;
};

// The inverse of daysFromCivil.
constexpr Ymd civilFromDays(std::int64_t z) noexcept {
    z += 719468;
    const std::int64_t era = (z >= 0 ? z : z - 146096) / 146097;
    const auto doe = static_cast<unsigned>(z - era * 146097);
    const unsigned yoe = (doe - doe / 1460 + doe / 36524 - doe / 146096) / 365;
    const std::int64_t y = static_cast<std::int64_t>(yoe) + era * 400;
    const unsigned doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    const unsigned mp = (5 * doy + 2) / 153;
    const unsigned d = doy - (153 * mp + 2) / 5 + 1;
    const unsigned m = mp < 10 ? mp + 3 : mp - 9;
    return Ymd{static_cast<int>(y + (m <= 2 ? 1 : 0)), static_cast<int>(m), static_cast<int>(d)};
}

constexpr bool isLeapYear(int y) noexcept {
    return (y % 4 == 0 && y % 100 != 0) || y % 400 == 0;
}

constexpr int daysInMonth(int y, int m) noexcept {
    constexpr std::array<int, 12> DAYS{31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31};
    return m == 2 && isLeapYear(y) ? 29 : DAYS[static_cast<std::size_t>(m - 1)];
}

constexpr double MIN_UNIX_S =
    static_cast<double>(daysFromCivil(MIN_YEAR, 1, 1) * SECONDS_PER_DAY_I);
constexpr double END_UNIX_S =
    static_cast<double>(daysFromCivil(MAX_YEAR + 1, 1, 1) * SECONDS_PER_DAY_I);
constexpr double FIRST_UTC_UNIX_S =
    static_cast<double>(daysFromCivil(FIRST_UTC_YEAR, 1, 1) * SECONDS_PER_DAY_I);

// Whole days since the epoch and seconds into the day, with 0 <= sec < 86400.
struct DaySplit {
    std::int64_t day;
    double sec;
};

tl::expected<DaySplit, TimeFault> splitDay(double t) noexcept {
    if (!std::isfinite(t)) {
        return tl::unexpected(TimeFault::NON_FINITE);
    }
    if (t < MIN_UNIX_S || t >= END_UNIX_S) {
        return tl::unexpected(TimeFault::OUTSIDE_CALENDAR);
    }
    double dayF = std::floor(t / SECONDS_PER_DAY);
    double sec = t - dayF * SECONDS_PER_DAY;
    if (sec >= SECONDS_PER_DAY) {  // rounding just below a midnight
        dayF += 1.0;
        sec -= SECONDS_PER_DAY;
    }
    if (sec < 0.0) {
        dayF -= 1.0;
        sec += SECONDS_PER_DAY;
    }
    return DaySplit{static_cast<std::int64_t>(dayF), sec};
}

// TAI-UTC from ERFA for a split day. `allowAfter` holds the last value after the table's end.
tl::expected<double, TimeFault> datForDay(const DaySplit& s, bool allowAfter) noexcept {
    const Ymd ymd = civilFromDays(s.day);
    if (ymd.y < FIRST_UTC_YEAR) {
        return tl::unexpected(TimeFault::BEFORE_LEAP_TABLE);
    }
    double dat = 0.0;
    const int status = eraDat(ymd.y, ymd.m, ymd.d, s.sec / SECONDS_PER_DAY, &dat);
    if (status < 0) {  // cannot happen for years 1960..9999 and 0 <= fd < 1
        return tl::unexpected(TimeFault::OUTSIDE_CALENDAR);
    }
    if (status == 1 && !allowAfter) {  // "dubious year": beyond the release year + 5
        return tl::unexpected(TimeFault::AFTER_LEAP_TABLE);
    }
    return dat;
}

// Does the UTC day y-m-d end in a (positive) leap second?
bool endsInLeapSecond(int y, int m, int d) noexcept {
    if (y < 1972) {  // before 1972 UTC steps were fractional and not written as :60
        return false;
    }
    const std::int64_t day = daysFromCivil(y, static_cast<unsigned>(m), static_cast<unsigned>(d));
    const Ymd next = civilFromDays(day + 1);
    double today = 0.0;
    double tomorrow = 0.0;
    if (eraDat(y, m, d, 0.0, &today) < 0 || eraDat(next.y, next.m, next.d, 0.0, &tomorrow) < 0) {
        return false;
    }
    return tomorrow - today > 0.5;
}

std::string number(double v) {
    return numberText(v);
}

std::string isoOrEmpty(double t) {
    auto s = formatIso8601(t, 3);
    return s ? *s : std::string{};
}

// "the time 2027-03-01T00:00:00.000Z (t_unix_s 1803859200)" or "the time value nan".
std::string nameTime(double t) {
    const std::string iso = isoOrEmpty(t);
    if (iso.empty()) {
        return "the time value " + number(t) + " (t_unix_s)";
    }
    return "the time " + iso + " (t_unix_s " + number(t) + ")";
}

std::string quoted(std::string_view text) {
    constexpr std::size_t MAX_SHOWN = 80;
    std::string out = "\"";
    if (text.size() > MAX_SHOWN) {
        out.append(text.substr(0, MAX_SHOWN));
        out += "...\" (" + std::to_string(text.size()) + " characters)";
        return out;
    }
    out.append(text);
    out += "\"";
    return out;
}

// A tiny cursor over the ISO text that builds messages with 1-based positions.
class IsoCursor {
public:
    explicit IsoCursor(std::string_view text) : m_text(text) {}

    [[nodiscard]] bool atEnd() const noexcept { return m_pos >= m_text.size(); }
    [[nodiscard]] char peek() const noexcept { return atEnd() ? '\0' : m_text[m_pos]; }
    [[nodiscard]] std::size_t pos() const noexcept { return m_pos; }
    void advance() noexcept { ++m_pos; }

    tl::unexpected<Error> error(std::size_t at, const std::string& what) const {
        std::string msg =
            "invalid ISO 8601 time " + quoted(m_text) + " at position " + std::to_string(at + 1);
        if (at < m_text.size()) {
            msg += std::string(" ('") + m_text[at] + "')";
        } else {
            msg += " (end of text)";
        }
        msg += ": " + what + "; expected e.g. 2026-12-14T00:00:00Z";
        return fail(ErrorCode::INVALID_ARGUMENT, msg);
    }

    // Reads exactly n digits.
    Result<int> digits(std::size_t n, const char* what) {
        int v = 0;
        for (std::size_t i = 0; i < n; ++i) {
            const char c = peek();
            if (c < '0' || c > '9') {
                return error(m_pos,
                             std::string("expected ") + std::to_string(n) + "-digit " + what);
            }
            v = v * 10 + (c - '0');
            advance();
        }
        return v;
    }

    Result<void> expect(char c, const char* what) {
        if (peek() != c) {
            return error(m_pos, std::string("expected ") + what);
        }
        advance();
        return {};
    }

private:
    std::string_view m_text;
    std::size_t m_pos{0};
};

}  // namespace

std::string_view toString(TimeFault fault) noexcept {
    switch (fault) {
        case TimeFault::NON_FINITE:
            return "NON_FINITE";
        case TimeFault::OUTSIDE_CALENDAR:
            return "OUTSIDE_CALENDAR";
        case TimeFault::BEFORE_LEAP_TABLE:
            return "BEFORE_LEAP_TABLE";
        case TimeFault::AFTER_LEAP_TABLE:
            return "AFTER_LEAP_TABLE";
    }
    return "UNKNOWN";
}

Error describe(TimeFault fault, double t_unix_s) {
    switch (fault) {
        case TimeFault::NON_FINITE:
            return Error{ErrorCode::INVALID_ARGUMENT,
                         "time value " + number(t_unix_s) + " (t_unix_s) is not finite"};
        case TimeFault::OUTSIDE_CALENDAR:
            return Error{
                ErrorCode::INVALID_ARGUMENT,
                "time value " + number(t_unix_s) + " (t_unix_s) is outside the years 0001..9999"};
        case TimeFault::BEFORE_LEAP_TABLE:
            return Error{ErrorCode::OUT_OF_RANGE,
                         nameTime(t_unix_s) +
                             " is before 1960-01-01T00:00:00Z, where UTC and ERFA's "
                             "leap-second table begin; TAI-UTC is undefined"};
        case TimeFault::AFTER_LEAP_TABLE: {
            double dat = 0.0;
            const DaySplit last{static_cast<std::int64_t>(leapTableEnd_unix_s() / SECONDS_PER_DAY),
                                0.0};
            if (auto d = datForDay(last, true)) {
                dat = *d;
            }
            return Error{ErrorCode::OUT_OF_RANGE,
                         nameTime(t_unix_s) + " is at or after " +
                             isoOrEmpty(leapTableEnd_unix_s()) +
                             ", the end of ERFA's leap-second table (liberfa " + eraVersion() +
                             "), so TAI-UTC is not known; allow extrapolation "
                             "(TimeConfig::allowLeapTableExtrapolation) to hold TAI-UTC = " +
                             number(dat) +
                             " s once IERS Bulletin C confirms no new leap second, "
                             "or update liberfa"};
        }
    }
    return Error{ErrorCode::INTERNAL, "unknown time fault"};
}

Result<void> validate(const TimeConfig& cfg) {
    if (!std::isfinite(cfg.dut1_s) || std::fabs(cfg.dut1_s) > MAX_ABS_DUT1_S) {
        return fail(ErrorCode::INVALID_ARGUMENT, "dut1_s (UT1-UTC) = " + number(cfg.dut1_s) +
                                                     " s is not a finite value within +-" +
                                                     number(MAX_ABS_DUT1_S) + " s");
    }
    return {};
}

// --- text ----------------------------------------------------------------------------------

Result<double> parseIso8601(std::string_view text) {
    IsoCursor c(text);
    if (text.empty()) {
        return c.error(0, "empty text");
    }
    const std::size_t yearPos = c.pos();
    auto year = c.digits(4, "year");
    if (!year) {
        return tl::unexpected(year.error());
    }
    if (*year < MIN_YEAR) {
        return c.error(yearPos, "year 0000 is outside 0001..9999");
    }
    if (auto r = c.expect('-', "'-' after the year (extended format YYYY-MM-DD)"); !r) {
        return tl::unexpected(r.error());
    }
    const std::size_t monthPos = c.pos();
    auto month = c.digits(2, "month");
    if (!month) {
        return tl::unexpected(month.error());
    }
    if (*month < 1 || *month > 12) {
        return c.error(monthPos, "month " + std::to_string(*month) + " is not 01..12");
    }
    if (auto r = c.expect('-', "'-' after the month"); !r) {
        return tl::unexpected(r.error());
    }
    const std::size_t dayPos = c.pos();
    auto day = c.digits(2, "day");
    if (!day) {
        return tl::unexpected(day.error());
    }
    const int dim = daysInMonth(*year, *month);
    if (*day < 1 || *day > dim) {
        return c.error(dayPos, "day " + std::to_string(*day) + " is not 01.." +
                                   std::to_string(dim) + " for " + std::to_string(*year) + "-" +
                                   (*month < 10 ? "0" : "") + std::to_string(*month));
    }
    int hour = 0;
    int minute = 0;
    int second = 0;
    double fraction = 0.0;
    std::size_t secondPos = 0;
    int offsetMinutes = 0;
    if (!c.atEnd()) {
        const char sep = c.peek();
        if (sep != 'T' && sep != 't' && sep != ' ') {
            return c.error(c.pos(), "expected 'T' between the date and the time");
        }
        c.advance();
        const std::size_t hourPos = c.pos();
        auto h = c.digits(2, "hour");
        if (!h) {
            return tl::unexpected(h.error());
        }
        if (*h > 23) {
            return c.error(hourPos, "hour " + std::to_string(*h) + " is not 00..23");
        }
        hour = *h;
        if (auto r = c.expect(':', "':' after the hour (extended format hh:mm:ss)"); !r) {
            return tl::unexpected(r.error());
        }
        const std::size_t minutePos = c.pos();
        auto mi = c.digits(2, "minute");
        if (!mi) {
            return tl::unexpected(mi.error());
        }
        if (*mi > 59) {
            return c.error(minutePos, "minute " + std::to_string(*mi) + " is not 00..59");
        }
        minute = *mi;
        if (c.peek() == ':') {
            c.advance();
            secondPos = c.pos();
            auto s = c.digits(2, "second");
            if (!s) {
                return tl::unexpected(s.error());
            }
            if (*s > 60) {
                return c.error(secondPos, "second " + std::to_string(*s) + " is not 00..60");
            }
            second = *s;
            if (c.peek() == '.' || c.peek() == ',') {
                c.advance();
                if (c.peek() < '0' || c.peek() > '9') {
                    return c.error(c.pos(), "expected digits after the decimal sign");
                }
                double scale = 0.1;
                int used = 0;
                while (c.peek() >= '0' && c.peek() <= '9') {
                    if (used < 17) {  // beyond double resolution further digits do not matter
                        fraction += scale * (c.peek() - '0');
                        scale *= 0.1;
                        ++used;
                    }
                    c.advance();
                }
            }
        }
        if (!c.atEnd()) {
            const char z = c.peek();
            if (z == 'Z' || z == 'z') {
                c.advance();
            } else if (z == '+' || z == '-') {
                const int sign = z == '+' ? 1 : -1;
                c.advance();
                const std::size_t ohPos = c.pos();
                auto oh = c.digits(2, "offset hour");
                if (!oh) {
                    return tl::unexpected(oh.error());
                }
                if (*oh > 23) {
                    return c.error(ohPos, "offset hour " + std::to_string(*oh) + " is not 00..23");
                }
                int om = 0;
                if (!c.atEnd()) {
                    if (c.peek() == ':') {
                        c.advance();
                    }
                    const std::size_t omPos = c.pos();
                    auto m = c.digits(2, "offset minute");
                    if (!m) {
                        return tl::unexpected(m.error());
                    }
                    if (*m > 59) {
                        return c.error(omPos,
                                       "offset minute " + std::to_string(*m) + " is not 00..59");
                    }
                    om = *m;
                }
                offsetMinutes = sign * (*oh * 60 + om);
            } else {
                return c.error(c.pos(),
                               "expected 'Z', an offset like +00:00, or more digits in the time");
            }
        }
        if (!c.atEnd()) {
            return c.error(c.pos(), "unexpected text after the time");
        }
    }
    // The UTC instant of hh:mm:00 local time; the seconds are added afterwards (POSIX formula).
    const std::int64_t days =
        daysFromCivil(*year, static_cast<unsigned>(*month), static_cast<unsigned>(*day));
    const std::int64_t minuteStart =
        days * SECONDS_PER_DAY_I + hour * 3600 + minute * 60 - offsetMinutes * 60;
    if (second == 60) {
        const DaySplit utcMinute{
            minuteStart >= 0 ? minuteStart / SECONDS_PER_DAY_I
                             : -((-minuteStart + SECONDS_PER_DAY_I - 1) / SECONDS_PER_DAY_I),
            0.0};
        const std::int64_t secOfDay = minuteStart - utcMinute.day * SECONDS_PER_DAY_I;
        const Ymd utcDate = civilFromDays(utcMinute.day);
        if (secOfDay != SECONDS_PER_DAY_I - 60 ||
            !endsInLeapSecond(utcDate.y, utcDate.m, utcDate.d)) {
            return c.error(secondPos,
                           "second 60 is only valid as 23:59:60 UTC at the end of a day with a "
                           "leap second (e.g. 2016-12-31), and this is not one");
        }
    }
    const double t = static_cast<double>(minuteStart + second) + fraction;
    if (t < MIN_UNIX_S || t >= END_UNIX_S) {
        return c.error(0, "the UTC instant is outside the years 0001..9999");
    }
    return t;
}

Result<double> parseUnixForm(std::string_view text) {
    auto bad = [&](const std::string& what) {
        return fail(ErrorCode::INVALID_ARGUMENT, "invalid Unix time " + quoted(text) + ": " + what +
                                                     "; expected @SECONDS, e.g. @1797206400.5");
    };
    if (text.empty() || text.front() != '@') {
        return bad("it does not start with '@'");
    }
    std::string_view num = text.substr(1);
    if (!num.empty() && num.front() == '+') {
        num.remove_prefix(1);
    }
    if (num.empty()) {
        return bad("no number after '@'");
    }
    double v = 0.0;
    const auto res = std::from_chars(num.data(), num.data() + num.size(), v);
    if (res.ec == std::errc::result_out_of_range) {
        return bad("the number is out of range");
    }
    if (res.ec != std::errc{}) {
        return bad("no number at position 2");
    }
    if (res.ptr != num.data() + num.size()) {
        const auto at = static_cast<std::size_t>(res.ptr - text.data());
        return bad("unexpected text at position " + std::to_string(at + 1));
    }
    if (!std::isfinite(v)) {
        return bad("the value " + number(v) + " is not finite");
    }
    if (v < MIN_UNIX_S || v >= END_UNIX_S) {
        return bad("the value " + number(v) + " is outside the years 0001..9999");
    }
    return v;
}

Result<double> parseTime(std::string_view text) {
    const std::string_view t = magcal::text::trim(text, " \t\r\n");
    if (!t.empty() && t.front() == '@') {
        return parseUnixForm(t);
    }
    return parseIso8601(t);
}

namespace {

// The text of a valid (finite, in-range) time, or 0 when it rounds into the year 10000 or
// `out` is too small. Shared by both formatters so the text is one definition.
std::size_t formatValid(double t_unix_s, int fractionDigits, std::span<char> out) noexcept {
    std::int64_t scale = 1;
    for (int i = 0; i < fractionDigits; ++i) {
        scale *= 10;
    }
    const double whole = std::floor(t_unix_s);
    auto secs = static_cast<std::int64_t>(whole);
    auto frac =
        static_cast<std::int64_t>(std::llround((t_unix_s - whole) * static_cast<double>(scale)));
    if (frac >= scale) {
        secs += 1;
        frac -= scale;
    }
    const std::int64_t day = secs >= 0 ? secs / SECONDS_PER_DAY_I
                                       : -((-secs + SECONDS_PER_DAY_I - 1) / SECONDS_PER_DAY_I);
    const std::int64_t sod = secs - day * SECONDS_PER_DAY_I;
    const Ymd ymd = civilFromDays(day);
    if (ymd.y > MAX_YEAR) {
        return 0;
    }
    const int n =
        fractionDigits > 0
            ? std::snprintf(out.data(), out.size(), "%04d-%02d-%02dT%02d:%02d:%02d.%0*lldZ", ymd.y,
                            ymd.m, ymd.d, static_cast<int>(sod / 3600),
                            static_cast<int>(sod / 60 % 60), static_cast<int>(sod % 60),
                            fractionDigits, static_cast<long long>(frac))
            : std::snprintf(out.data(), out.size(), "%04d-%02d-%02dT%02d:%02d:%02dZ", ymd.y, ymd.m,
                            ymd.d, static_cast<int>(sod / 3600), static_cast<int>(sod / 60 % 60),
                            static_cast<int>(sod % 60));
    if (n <= 0 || static_cast<std::size_t>(n) >= out.size()) {
        return 0;
    }
    return static_cast<std::size_t>(n);
}

}  // namespace

Result<std::string> formatIso8601(double t_unix_s, int fractionDigits) {
    if (fractionDigits < 0 || fractionDigits > 9) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    "fractionDigits " + std::to_string(fractionDigits) + " is not 0..9");
    }
    if (!std::isfinite(t_unix_s)) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    "cannot format time value " + number(t_unix_s) + ": not finite");
    }
    if (t_unix_s < MIN_UNIX_S || t_unix_s >= END_UNIX_S) {
        return fail(ErrorCode::OUT_OF_RANGE, "cannot format time value " + number(t_unix_s) +
                                                 " (t_unix_s): outside the years 0001..9999");
    }
    std::array<char, ISO8601_MAX_CHARS + 1> buf{};
    const std::size_t n = formatValid(t_unix_s, fractionDigits, buf);
    if (n == 0) {
        return fail(ErrorCode::OUT_OF_RANGE, "cannot format time value " + number(t_unix_s) +
                                                 " (t_unix_s): it rounds into the year 10000");
    }
    return std::string(buf.data(), n);
}

std::size_t formatIso8601To(double t_unix_s, int fractionDigits, std::span<char> out) noexcept {
    if (fractionDigits < 0 || fractionDigits > 9 || !std::isfinite(t_unix_s) ||
        t_unix_s < MIN_UNIX_S || t_unix_s >= END_UNIX_S) {
        return 0;
    }
    return formatValid(t_unix_s, fractionDigits, out);
}

// --- calendar ------------------------------------------------------------------------------

tl::expected<CivilTime, TimeFault> toCivil(double t_unix_s) noexcept {
    auto s = splitDay(t_unix_s);
    if (!s) {
        return tl::unexpected(s.error());
    }
    const Ymd ymd = civilFromDays(s->day);
    CivilTime c;
    c.year = ymd.y;
    c.month = ymd.m;
    c.day = ymd.d;
    const double hourF = std::floor(s->sec / 3600.0);
    const double rem = s->sec - hourF * 3600.0;
    const double minuteF = std::floor(rem / 60.0);
    c.hour = static_cast<int>(hourF);
    c.minute = static_cast<int>(minuteF);
    c.second = rem - minuteF * 60.0;
    return c;
}

Result<double> fromCivil(const CivilTime& civil) {
    auto bad = [](const std::string& what) {
        return fail(ErrorCode::INVALID_ARGUMENT, "invalid civil time: " + what);
    };
    if (civil.year < MIN_YEAR || civil.year > MAX_YEAR) {
        return bad("year " + std::to_string(civil.year) + " is not 1..9999");
    }
    if (civil.month < 1 || civil.month > 12) {
        return bad("month " + std::to_string(civil.month) + " is not 1..12");
    }
    const int dim = daysInMonth(civil.year, civil.month);
    if (civil.day < 1 || civil.day > dim) {
        return bad("day " + std::to_string(civil.day) + " is not 1.." + std::to_string(dim));
    }
    if (civil.hour < 0 || civil.hour > 23) {
        return bad("hour " + std::to_string(civil.hour) + " is not 0..23");
    }
    if (civil.minute < 0 || civil.minute > 59) {
        return bad("minute " + std::to_string(civil.minute) + " is not 0..59");
    }
    if (!std::isfinite(civil.second) || civil.second < 0.0 || civil.second >= 61.0) {
        return bad("second " + number(civil.second) + " is not in [0, 61)");
    }
    if (civil.second >= 60.0 && (civil.hour != 23 || civil.minute != 59 ||
                                 !endsInLeapSecond(civil.year, civil.month, civil.day))) {
        return bad("second " + number(civil.second) +
                   " is only valid at 23:59:60 on a day that ends in a leap second");
    }
    const std::int64_t days = daysFromCivil(civil.year, static_cast<unsigned>(civil.month),
                                            static_cast<unsigned>(civil.day));
    return static_cast<double>(days * SECONDS_PER_DAY_I + civil.hour * 3600 + civil.minute * 60) +
           civil.second;
}

tl::expected<double, TimeFault> decimalYear(double t_unix_s) noexcept {
    auto s = splitDay(t_unix_s);
    if (!s) {
        return tl::unexpected(s.error());
    }
    const int y = civilFromDays(s->day).y;
    const auto start = static_cast<double>(daysFromCivil(y, 1, 1) * SECONDS_PER_DAY_I);
    const auto end = static_cast<double>(daysFromCivil(y + 1, 1, 1) * SECONDS_PER_DAY_I);
    return static_cast<double>(y) + (t_unix_s - start) / (end - start);
}

tl::expected<double, TimeFault> fromDecimalYear(double year) noexcept {
    if (!std::isfinite(year)) {
        return tl::unexpected(TimeFault::NON_FINITE);
    }
    if (year < MIN_YEAR || year >= MAX_YEAR + 1) {
        return tl::unexpected(TimeFault::OUTSIDE_CALENDAR);
    }
    const double yF = std::floor(year);
    const int y = static_cast<int>(yF);
    const auto start = static_cast<double>(daysFromCivil(y, 1, 1) * SECONDS_PER_DAY_I);
    const auto end = static_cast<double>(daysFromCivil(y + 1, 1, 1) * SECONDS_PER_DAY_I);
    return start + (year - yF) * (end - start);
}

// --- time scales ---------------------------------------------------------------------------

double leapTableEnd_unix_s() noexcept {
    // ERFA flags a year as "dubious" when it is more than five years after the release year;
    // find the first such year once (the table is compiled into liberfa, so this is constant).
    static const double END = [] {
        for (int y = 2017; y <= MAX_YEAR; ++y) {
            double dat = 0.0;
            if (eraDat(y, 1, 1, 0.0, &dat) == 1) {
                return static_cast<double>(daysFromCivil(y, 1, 1) * SECONDS_PER_DAY_I);
            }
        }
        return END_UNIX_S;
    }();
    return END;
}

tl::expected<double, TimeFault> taiMinusUtc_s(double t_unix_s, const TimeConfig& cfg) noexcept {
    auto s = splitDay(t_unix_s);
    if (!s) {
        return tl::unexpected(s.error());
    }
    return datForDay(*s, cfg.allowLeapTableExtrapolation);
}

tl::expected<JulianDate, TimeFault> utcToJulianDate(double t_unix_s) noexcept {
    auto s = splitDay(t_unix_s);
    if (!s) {
        return tl::unexpected(s.error());
    }
    return JulianDate{UNIX_EPOCH_JD + static_cast<double>(s->day), s->sec / SECONDS_PER_DAY};
}

namespace {
// UTC to TAI + `offset_s` (0 for TAI, TT − TAI for TT), as a two-part Julian date whose first
// part is the UTC day's midnight (so the fraction keeps the precision of the seconds).
tl::expected<JulianDate, TimeFault> utcToTaiPlus(double t_unix_s, const TimeConfig& cfg,
                                                 double offset_s) noexcept {
    auto s = splitDay(t_unix_s);
    if (!s) {
        return tl::unexpected(s.error());
    }
    auto dat = datForDay(*s, cfg.allowLeapTableExtrapolation);
    if (!dat) {
        return tl::unexpected(dat.error());
    }
    return JulianDate{UNIX_EPOCH_JD + static_cast<double>(s->day),
                      (s->sec + *dat + offset_s) / SECONDS_PER_DAY};
}
}  // namespace

tl::expected<JulianDate, TimeFault> utcToTai(double t_unix_s, const TimeConfig& cfg) noexcept {
    return utcToTaiPlus(t_unix_s, cfg, 0.0);
}

tl::expected<JulianDate, TimeFault> utcToTt(double t_unix_s, const TimeConfig& cfg) noexcept {
    return utcToTaiPlus(t_unix_s, cfg, TT_MINUS_TAI_S);
}

tl::expected<JulianDate, TimeFault> utcToUt1(double t_unix_s, const TimeConfig& cfg) noexcept {
    auto s = splitDay(t_unix_s);
    if (!s) {
        return tl::unexpected(s.error());
    }
    return JulianDate{UNIX_EPOCH_JD + static_cast<double>(s->day),
                      (s->sec + cfg.dut1_s) / SECONDS_PER_DAY};
}

}  // namespace magcal::time
