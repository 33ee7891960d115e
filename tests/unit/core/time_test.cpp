// Time scales: ISO 8601 / Unix-form parsing and formatting, leap seconds, TAI/TT/UT1 and the
// decimal year (lib/core/time.hpp).
#include "core/time.hpp"

#include <array>
#include <cmath>
#include <limits>
#include <random>
#include <string>

#include <gtest/gtest.h>

namespace {

namespace mt = magcal::time;
using magcal::ErrorCode;

constexpr double NAN_D = std::numeric_limits<double>::quiet_NaN();
constexpr double INF_D = std::numeric_limits<double>::infinity();

// 2026-12-14T00:00:00Z, the example of interfaces.md.
constexpr double T_2026_12_14 = 1797206400.0;

bool contains(const std::string& s, const std::string& what) {
    return s.find(what) != std::string::npos;
}

// --- parsing -----------------------------------------------------------------------------

TEST(TimeParse, InterfacesExamplesAgree) {
    auto iso = mt::parseTime("2026-12-14T00:00:00Z");
    ASSERT_TRUE(iso) << iso.error().message;
    EXPECT_EQ(*iso, T_2026_12_14);
    auto unix = mt::parseTime("@1797206400.5");
    ASSERT_TRUE(unix) << unix.error().message;
    EXPECT_EQ(*unix, T_2026_12_14 + 0.5);
    auto frac = mt::parseTime("2026-12-14T00:00:00.5Z");
    ASSERT_TRUE(frac);
    EXPECT_EQ(*frac, *unix);
}

TEST(TimeParse, AcceptsTheDocumentedVariants) {
    const struct {
        const char* text;
        double expected;
    } cases[] = {
        {"1970-01-01T00:00:00Z", 0.0},
        {"1970-01-01", 0.0},
        {"1970-01-01T00:00Z", 0.0},
        {"1970-01-01T00:00:00", 0.0},  // no designator: UTC
        {"1970-01-01t00:00:00z", 0.0},
        {"1970-01-01 00:00:00Z", 0.0},
        {"1970-01-01T01:00:00+01:00", 0.0},
        {"1970-01-01T01:00:00+0100", 0.0},
        {"1970-01-01T01:00:00+01", 0.0},
        {"1969-12-31T18:30:00-05:30", 0.0},
        {"1970-01-01T00:00:00+00:00", 0.0},
        {"1970-01-01T00:00:00.25Z", 0.25},
        {"1970-01-01T00:00:00,25Z", 0.25},
        {"1970-01-01T00:00:01.000000001Z", 1.000000001},
        {"2000-02-29T12:00:00Z", 951825600.0},
        {"1969-12-31T23:59:59.5Z", -0.5},
        {"  2026-12-14T00:00:00Z \n", T_2026_12_14},  // parseTime trims blanks
        {"@0", 0.0},
        {"@-1.5", -1.5},
        {"@+10", 10.0},
        {"@1.7972064e9", T_2026_12_14},
    };
    for (const auto& c : cases) {
        auto r = mt::parseTime(c.text);
        ASSERT_TRUE(r) << c.text << ": " << r.error().message;
        EXPECT_DOUBLE_EQ(*r, c.expected) << c.text;
    }
}

TEST(TimeParse, RejectsGarbageNamingTheTextAndPosition) {
    const struct {
        const char* text;
        const char* expectInMessage;
    } cases[] = {
        {"", "empty"},
        {"hello", "position 1"},
        {"2026-13-01T00:00:00Z", "month 13"},
        {"2026-13-01T00:00:00Z", "position 6"},
        {"2026-02-29T00:00:00Z", "day 29"},  // 2026 is not a leap year
        {"2026-04-31", "day 31"},
        {"2026-00-10", "month 0"},
        {"0000-01-01", "year 0000"},
        {"2026-12-14T24:00:00Z", "hour 24"},
        {"2026-12-14T23:60:00Z", "minute 60"},
        {"2026-12-14T23:59:61Z", "second 61"},
        {"2026-12-14T00:00:00.Z", "digits after the decimal sign"},
        {"2026-12-14T00:00:00Zjunk", "position 21"},
        {"2026-12-14X00:00:00Z", "position 11"},
        {"20261214T000000Z", "position 5"},
        {"2026-12-14T00:00:00+25:00", "offset hour 25"},
        {"2026-12-14T00:00:00+01:75", "offset minute 75"},
        {"2026-12-14T0:00:00Z", "2-digit hour"},
        {"2026-12-14T00:00:00 UTC", "position 20"},
        {"@", "no number"},
        {"@abc", "no number"},
        {"@12x", "position 4"},
        {"@nan", "not finite"},
        {"@inf", "not finite"},
        {"@-inf", "not finite"},
        {"@1e400", "out of range"},
        {"@1e300", "outside the years"},
    };
    for (const auto& c : cases) {
        auto r = mt::parseTime(c.text);
        ASSERT_FALSE(r) << "accepted \"" << c.text << "\"";
        EXPECT_EQ(r.error().code, ErrorCode::INVALID_ARGUMENT) << c.text;
        EXPECT_TRUE(contains(r.error().message, c.expectInMessage))
            << "\"" << c.text << "\" -> " << r.error().message;
        if (c.text[0] != '\0') {
            EXPECT_TRUE(contains(r.error().message, c.text)) << r.error().message;
        }
    }
}

TEST(TimeParse, VeryLongGarbageIsTruncatedInTheMessage) {
    const std::string junk(10000, 'x');
    auto r = mt::parseIso8601(junk);
    ASSERT_FALSE(r);
    EXPECT_LT(r.error().message.size(), 400U);
    EXPECT_TRUE(contains(r.error().message, "10000 characters"));
}

// --- leap seconds ------------------------------------------------------------------------

TEST(TimeLeapSecond, SixtyIsAcceptedOnlyOnALeapSecondDayAndMapsByPosix) {
    auto leap = mt::parseIso8601("2016-12-31T23:59:60Z");
    ASSERT_TRUE(leap) << leap.error().message;
    EXPECT_EQ(*leap, 1483228800.0);  // == 2017-01-01T00:00:00Z, as POSIX/CLOCK_REALTIME
    auto leapHalf = mt::parseIso8601("2016-12-31T23:59:60.5Z");
    ASSERT_TRUE(leapHalf);
    EXPECT_EQ(*leapHalf, 1483228800.5);
    auto june2015 = mt::parseIso8601("2015-06-30T23:59:60Z");
    ASSERT_TRUE(june2015) << june2015.error().message;
    EXPECT_EQ(*june2015, 1435708800.0);
    auto withOffset = mt::parseIso8601("2017-01-01T00:59:60+01:00");
    ASSERT_TRUE(withOffset) << withOffset.error().message;
    EXPECT_EQ(*withOffset, 1483228800.0);

    for (const char* bad : {"2015-12-31T23:59:60Z", "2016-12-31T23:58:60Z", "2016-12-30T23:59:60Z",
                            "2016-12-31T23:59:60+01:00", "2026-12-31T23:59:60Z"}) {
        auto r = mt::parseIso8601(bad);
        ASSERT_FALSE(r) << bad;
        EXPECT_TRUE(contains(r.error().message, "leap second")) << r.error().message;
        EXPECT_TRUE(contains(r.error().message, "position 18")) << r.error().message;
    }
}

TEST(TimeLeapSecond, FormattingNeverWritesSixty) {
    auto s = mt::formatIso8601(1483228799.9996, 3);
    ASSERT_TRUE(s);
    EXPECT_EQ(*s, "2017-01-01T00:00:00.000Z");
    auto s0 = mt::formatIso8601(1483228799.6, 0);
    ASSERT_TRUE(s0);
    EXPECT_EQ(*s0, "2017-01-01T00:00:00Z");
}

TEST(TimeLeapSecond, TaiMinusUtcStepsAtTheBoundary) {
    auto before = mt::taiMinusUtc_s(1483228799.999);  // 2016-12-31T23:59:59.999Z
    auto after = mt::taiMinusUtc_s(1483228800.0);     // 2017-01-01T00:00:00Z
    ASSERT_TRUE(before);
    ASSERT_TRUE(after);
    EXPECT_EQ(*before, 36.0);
    EXPECT_EQ(*after, 37.0);
    auto y1972 = mt::taiMinusUtc_s(63072000.0);  // 1972-01-01, start of integer leap seconds
    ASSERT_TRUE(y1972);
    EXPECT_EQ(*y1972, 10.0);
    auto y2004 = mt::taiMinusUtc_s(1081237888.386009);  // Vallado's example: ΔAT = 32 s
    ASSERT_TRUE(y2004);
    EXPECT_EQ(*y2004, 32.0);
}

// --- time scales ---------------------------------------------------------------------------

TEST(TimeScales, TaiMinusUtcIs37SecondsIn2026) {
    for (const char* when : {"2026-01-01T00:00:00Z", "2026-06-30T23:59:59Z", "2026-12-14T00:00:00Z",
                             "2026-12-31T23:59:59.999Z"}) {
        auto t = mt::parseIso8601(when);
        ASSERT_TRUE(t);
        auto dat = mt::taiMinusUtc_s(*t);
        ASSERT_TRUE(dat) << when << ": " << mt::describe(dat.error(), *t).message;
        EXPECT_EQ(*dat, 37.0) << when;
    }
}

TEST(TimeScales, TtOfJ2000IsJd2451545) {
    // J2000.0 = 2000-01-01T12:00:00 TT = 11:58:55.816 UTC (TAI-UTC = 32 s).
    auto t = mt::parseIso8601("2000-01-01T11:58:55.816Z");
    ASSERT_TRUE(t);
    auto tt = mt::utcToTt(*t);
    ASSERT_TRUE(tt);
    EXPECT_NEAR((tt->jd1 - mt::J2000_JD) + tt->jd2, 0.0, 1e-6 / 86400.0);
    auto tai = mt::utcToTai(*t);
    ASSERT_TRUE(tai);
    EXPECT_NEAR(((tt->jd1 - tai->jd1) + (tt->jd2 - tai->jd2)) * 86400.0, 32.184, 1e-6);
    auto utc = mt::utcToJulianDate(*t);
    ASSERT_TRUE(utc);
    EXPECT_NEAR(((tai->jd1 - utc->jd1) + (tai->jd2 - utc->jd2)) * 86400.0, 32.0, 1e-6);
    EXPECT_EQ(utc->jd1, 2451544.5);  // the large part is the midnight
}

TEST(TimeScales, Ut1IsUtcPlusDut1) {
    mt::TimeConfig cfg;
    cfg.dut1_s = -0.4399619;
    auto ut1 = mt::utcToUt1(T_2026_12_14, cfg);
    auto utc = mt::utcToJulianDate(T_2026_12_14);
    ASSERT_TRUE(ut1);
    ASSERT_TRUE(utc);
    EXPECT_NEAR(((ut1->jd1 - utc->jd1) + (ut1->jd2 - utc->jd2)) * 86400.0, -0.4399619, 1e-9);
    auto ut1Default = mt::utcToUt1(T_2026_12_14);
    ASSERT_TRUE(ut1Default);
    EXPECT_EQ(ut1Default->jd2, utc->jd2);  // default DUT1 = 0
}

TEST(TimeScales, LeapTableHasAClearRange) {
    EXPECT_EQ(mt::leapTableEnd_unix_s(), 1798761600.0);  // 2027-01-01T00:00:00Z, liberfa 2.0.0

    const double t2030 = 1893456000.0;  // 2030-01-01
    auto late = mt::utcToTt(t2030);
    ASSERT_FALSE(late);
    EXPECT_EQ(late.error(), mt::TimeFault::AFTER_LEAP_TABLE);
    const magcal::Error e = mt::describe(late.error(), t2030);
    EXPECT_EQ(e.code, ErrorCode::OUT_OF_RANGE);
    EXPECT_TRUE(contains(e.message, "2030-01-01T00:00:00.000Z")) << e.message;
    EXPECT_TRUE(contains(e.message, "allowLeapTableExtrapolation")) << e.message;
    EXPECT_TRUE(contains(e.message, "2027-01-01")) << e.message;

    mt::TimeConfig allow;
    allow.allowLeapTableExtrapolation = true;
    auto held = mt::taiMinusUtc_s(t2030, allow);
    ASSERT_TRUE(held);
    EXPECT_EQ(*held, 37.0);

    const double t1959 = -347155200.0;  // 1959-01-01
    auto early = mt::taiMinusUtc_s(t1959, allow);
    ASSERT_FALSE(early);
    EXPECT_EQ(early.error(), mt::TimeFault::BEFORE_LEAP_TABLE);
    EXPECT_TRUE(contains(mt::describe(early.error(), t1959).message, "1959-01-01"));
    auto first = mt::taiMinusUtc_s(-315619200.0);  // 1960-01-01: first entry (drift era)
    ASSERT_TRUE(first);
    EXPECT_NEAR(*first, 1.4178180 + (36934.0 - 37300.0) * 0.001296, 1e-6);  // drift term
}

TEST(TimeScales, NonFiniteTimeIsAFaultNamingTheValue) {
    for (double bad : {NAN_D, INF_D, -INF_D}) {
        auto tt = mt::utcToTt(bad);
        ASSERT_FALSE(tt);
        EXPECT_EQ(tt.error(), mt::TimeFault::NON_FINITE);
        EXPECT_FALSE(mt::utcToUt1(bad));
        EXPECT_FALSE(mt::utcToTai(bad));
        EXPECT_FALSE(mt::decimalYear(bad));
        EXPECT_FALSE(mt::toCivil(bad));
        EXPECT_FALSE(mt::formatIso8601(bad));
        auto r = mt::explain(mt::decimalYear(bad), bad);
        ASSERT_FALSE(r);
        EXPECT_EQ(r.error().code, ErrorCode::INVALID_ARGUMENT);
        EXPECT_TRUE(contains(r.error().message, std::isnan(bad) ? "nan" : "inf"))
            << r.error().message;
    }
    auto huge = mt::utcToUt1(1e300);
    ASSERT_FALSE(huge);
    EXPECT_EQ(huge.error(), mt::TimeFault::OUTSIDE_CALENDAR);
    EXPECT_TRUE(contains(mt::describe(huge.error(), 1e300).message, "1e+300"));
}

TEST(TimeScales, ConfigValidationNamesTheValue) {
    EXPECT_TRUE(mt::validate(mt::TimeConfig{}));
    mt::TimeConfig ok;
    ok.dut1_s = 0.9;
    EXPECT_TRUE(mt::validate(ok));
    for (double bad : {1.5, -2.0, NAN_D, INF_D}) {
        mt::TimeConfig cfg;
        cfg.dut1_s = bad;
        auto r = mt::validate(cfg);
        ASSERT_FALSE(r) << bad;
        EXPECT_TRUE(contains(r.error().message, "dut1_s")) << r.error().message;
    }
}

// --- round trips ---------------------------------------------------------------------------

TEST(TimeRoundTrip, FormatThenParseIsExactToTheDigitsWritten) {
    std::mt19937_64 rng(20261214);
    std::uniform_real_distribution<double> when(-315619200.0, 4102444800.0);  // 1960..2100
    for (int i = 0; i < 20000; ++i) {
        const double t = when(rng);
        for (int digits : {0, 3, 6}) {
            auto text = mt::formatIso8601(t, digits);
            ASSERT_TRUE(text);
            auto back = mt::parseIso8601(*text);
            ASSERT_TRUE(back) << *text << ": " << back.error().message;
            EXPECT_NEAR(*back, t, 0.5 * std::pow(10.0, -digits) + 1e-6) << *text;
            auto again = mt::formatIso8601(*back, digits);
            ASSERT_TRUE(again);
            EXPECT_EQ(*again, *text);
        }
    }
}

TEST(TimeRoundTrip, KnownFormattedValues) {
    const struct {
        double t;
        int digits;
        const char* text;
    } cases[] = {
        {0.0, 0, "1970-01-01T00:00:00Z"},
        {-0.5, 3, "1969-12-31T23:59:59.500Z"},
        {T_2026_12_14 + 0.5, 1, "2026-12-14T00:00:00.5Z"},
        {1081237888.386009, 6, "2004-04-06T07:51:28.386009Z"},
        {951825600.0, 0, "2000-02-29T12:00:00Z"},
        {-62135596800.0, 0, "0001-01-01T00:00:00Z"},
        {253402300799.0, 0, "9999-12-31T23:59:59Z"},
    };
    for (const auto& c : cases) {
        auto s = mt::formatIso8601(c.t, c.digits);
        ASSERT_TRUE(s);
        EXPECT_EQ(*s, c.text);
    }
    EXPECT_FALSE(mt::formatIso8601(0.0, 10));
    EXPECT_FALSE(mt::formatIso8601(0.0, -1));
    auto past = mt::formatIso8601(253402300800.0, 0);
    ASSERT_FALSE(past);
    EXPECT_EQ(past.error().code, ErrorCode::OUT_OF_RANGE);
}

TEST(TimeRoundTrip, CivilTimeBothWays) {
    auto c = mt::toCivil(1081237888.386009);
    ASSERT_TRUE(c);
    EXPECT_EQ(c->year, 2004);
    EXPECT_EQ(c->month, 4);
    EXPECT_EQ(c->day, 6);
    EXPECT_EQ(c->hour, 7);
    EXPECT_EQ(c->minute, 51);
    EXPECT_NEAR(c->second, 28.386009, 1e-6);
    auto t = mt::fromCivil(*c);
    ASSERT_TRUE(t);
    EXPECT_NEAR(*t, 1081237888.386009, 1e-6);

    auto leap = mt::fromCivil(mt::CivilTime{2016, 12, 31, 23, 59, 60.25});
    ASSERT_TRUE(leap);
    EXPECT_EQ(*leap, 1483228800.25);
    auto bad = mt::fromCivil(mt::CivilTime{2016, 12, 30, 23, 59, 60.0});
    ASSERT_FALSE(bad);
    EXPECT_TRUE(contains(bad.error().message, "60"));
    auto badMonth = mt::fromCivil(mt::CivilTime{2016, 13, 1, 0, 0, 0.0});
    ASSERT_FALSE(badMonth);
    EXPECT_TRUE(contains(badMonth.error().message, "month 13"));
    auto nanSec = mt::fromCivil(mt::CivilTime{2016, 1, 1, 0, 0, NAN_D});
    ASSERT_FALSE(nanSec);
    EXPECT_TRUE(contains(nanSec.error().message, "nan"));
}

// --- decimal year --------------------------------------------------------------------------

TEST(DecimalYear, IsExactAtYearBoundaries) {
    const struct {
        const char* text;
        double year;
    } cases[] = {
        {"2025-01-01T00:00:00Z", 2025.0}, {"2024-01-01T00:00:00Z", 2024.0},
        {"2000-01-01T00:00:00Z", 2000.0}, {"2100-01-01T00:00:00Z", 2100.0},
        {"1970-01-01T00:00:00Z", 1970.0},
    };
    for (const auto& c : cases) {
        auto t = mt::parseIso8601(c.text);
        ASSERT_TRUE(t);
        auto y = mt::decimalYear(*t);
        ASSERT_TRUE(y);
        EXPECT_EQ(*y, c.year) << c.text;
    }
    auto lastMs = mt::decimalYear(1735689599.999);  // 2024-12-31T23:59:59.999Z
    ASSERT_TRUE(lastMs);
    EXPECT_LT(*lastMs, 2025.0);
    EXPECT_NEAR(*lastMs, 2025.0, 1e-10);
}

TEST(DecimalYear, UsesTheLengthOfThatYear) {
    // Leap year 2024: 366 days. 2024-07-02 is day 183 (0-based) -> 2024 + 183/366 = 2024.5.
    auto t = mt::parseIso8601("2024-07-02T00:00:00Z");
    ASSERT_TRUE(t);
    auto y = mt::decimalYear(*t);
    ASSERT_TRUE(y);
    EXPECT_DOUBLE_EQ(*y, 2024.5);
    // Common year 2023: 365 days. 2023-07-02T12:00 is 182.5 days in -> 2023.5 exactly.
    auto t2 = mt::parseIso8601("2023-07-02T12:00:00Z");
    ASSERT_TRUE(t2);
    EXPECT_DOUBLE_EQ(*mt::decimalYear(*t2), 2023.5);
    // 2000 is a leap year (divisible by 400), 2100 and 1900 are not.
    auto t2000 = mt::parseIso8601("2000-12-31T00:00:00Z");
    ASSERT_TRUE(t2000);
    EXPECT_DOUBLE_EQ(*mt::decimalYear(*t2000), 2000.0 + 365.0 / 366.0);
    auto t2100 = mt::parseIso8601("2100-12-31T00:00:00Z");
    ASSERT_TRUE(t2100);
    EXPECT_DOUBLE_EQ(*mt::decimalYear(*t2100), 2100.0 + 364.0 / 365.0);
    auto t1900 = mt::parseIso8601("1900-03-01T00:00:00Z");
    ASSERT_TRUE(t1900);
    EXPECT_DOUBLE_EQ(*mt::decimalYear(*t1900), 1900.0 + 59.0 / 365.0);
    // The interfaces.md example.
    EXPECT_DOUBLE_EQ(*mt::decimalYear(T_2026_12_14), 2026.0 + 347.0 / 365.0);
}

TEST(DecimalYear, InverseRoundTrips) {
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> when(-2208988800.0, 4102444800.0);  // 1900..2100
    for (int i = 0; i < 10000; ++i) {
        const double t = when(rng);
        auto y = mt::decimalYear(t);
        ASSERT_TRUE(y);
        auto back = mt::fromDecimalYear(*y);
        ASSERT_TRUE(back);
        EXPECT_NEAR(*back, t, 1e-4);  // a double year resolves ~7 µs in 2026
    }
    EXPECT_FALSE(mt::fromDecimalYear(NAN_D));
    EXPECT_EQ(mt::fromDecimalYear(1e6).error(), mt::TimeFault::OUTSIDE_CALENDAR);
}

// formatIso8601To writes formatIso8601's text into a buffer without allocating; it fails
// (0) where formatIso8601 fails, and when the buffer cannot hold the text and a terminator.
TEST(FormatIso8601, IntoABufferIsTheSameText) {
    std::array<char, mt::ISO8601_MAX_CHARS + 1> buf{};
    auto text = [&](double t, int digits) {
        const std::size_t n = mt::formatIso8601To(t, digits, buf);
        return std::string(buf.data(), n);
    };
    EXPECT_EQ(text(1797206400.25, 6), "2026-12-14T00:00:00.250000Z");
    EXPECT_EQ(text(-0.5, 6), "1969-12-31T23:59:59.500000Z");
    EXPECT_EQ(text(1797206400.0, 0), "2026-12-14T00:00:00Z");
    EXPECT_EQ(text(253402300799.5, 9), "9999-12-31T23:59:59.500000000Z");
    EXPECT_EQ(text(253402300799.5, 9).size(), mt::ISO8601_MAX_CHARS);
    std::mt19937_64 rng(3);
    std::uniform_real_distribution<double> when(-62135596800.0, 253402300799.0);  // 0001..9999
    for (int i = 0; i < 5000; ++i) {
        const double t = when(rng);
        const int digits = i % 10;
        auto s = mt::formatIso8601(t, digits);
        if (!s) {
            EXPECT_EQ(mt::formatIso8601To(t, digits, buf), 0U) << t;  // rounds into 10000
            continue;
        }
        EXPECT_EQ(text(t, digits), *s) << t << " with " << digits << " digits";
    }
    EXPECT_EQ(mt::formatIso8601To(NAN_D, 3, buf), 0U);
    EXPECT_EQ(mt::formatIso8601To(1e300, 3, buf), 0U);
    EXPECT_EQ(mt::formatIso8601To(0.0, 10, buf), 0U);
    EXPECT_EQ(mt::formatIso8601To(253402300799.9999, 3, buf), 0U);  // rounds into 10000
    std::array<char, 20> small{};
    EXPECT_EQ(mt::formatIso8601To(0.0, 0, small), 0U);  // 20 characters and a terminator
    std::array<char, 21> exact{};
    EXPECT_EQ(mt::formatIso8601To(0.0, 0, exact), 20U);
}

}  // namespace
