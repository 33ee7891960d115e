// SPDX-License-Identifier: MIT
#include "telemetry/telemetry_csv.hpp"

#include "telemetry/number_parse.hpp"

#include <gtest/gtest.h>

#include <array>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>
#include <vector>

namespace {

using namespace magcal::telemetry;
using magcal::Result;
namespace fs = std::filesystem;

fs::path tempDir() {
    fs::path d = fs::path(MAGCAL_BINARY_DIR) / "test-tmp" / "telemetry";
    fs::create_directories(d);
    return d;
}

std::string slurp(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    std::ostringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

std::vector<Sample> readAll(CsvReader& r) {
    std::vector<Sample> rows;
    Sample s;
    for (;;) {
        auto got = r.next(s);
        EXPECT_TRUE(got.has_value()) << (got ? "" : got.error().message);
        if (!got || !*got) {
            break;
        }
        rows.push_back(s);
    }
    return rows;
}

/// Expect the header (or first data row in strict mode) to fail with `needle` in the message.
void expectError(const std::string& text, const std::string& needle, bool strict = true) {
    ReaderOptions o;
    o.strict = strict;
    auto r = CsvReader::fromString(text, o, "t.csv");
    if (!r) {
        EXPECT_NE(r.error().message.find(needle), std::string::npos)
            << "message: " << r.error().message;
        return;
    }
    Sample s;
    for (;;) {
        auto got = r->next(s);
        if (!got) {
            EXPECT_NE(got.error().message.find(needle), std::string::npos)
                << "message: " << got.error().message;
            return;
        }
        if (!*got) {
            break;
        }
    }
    ADD_FAILURE() << "no error for: " << text;
}

const char* GOOD =
    "t_unix_s,eci_x_m,eci_y_m,eci_z_m,mag_x,mag_y,mag_z\n"
    "100,7000000,0,0,1,2,3\n"
    "101,7000000,1,0,4,5,6\n";

TEST(TelemetryCsv, ReadsPlainRows) {
    auto r = CsvReader::fromString(GOOD, {});
    ASSERT_TRUE(r) << r.error().message;
    EXPECT_EQ(r->columns().frame, PositionFrame::GCRS);
    EXPECT_EQ(r->columns().time, TimeColumn::UNIX_S);
    auto rows = readAll(*r);
    ASSERT_EQ(rows.size(), 2u);
    EXPECT_DOUBLE_EQ(rows[1].t_unix_s, 101.0);
    EXPECT_DOUBLE_EQ(rows[1].pos[1], 1.0);
    EXPECT_DOUBLE_EQ(rows[1].mag_nT[2], 6.0);
    EXPECT_EQ(rows[1].line, 3u);
    EXPECT_TRUE(std::isnan(rows[0].payloadCurrent_A));
    EXPECT_EQ(rows[0].eclipse, -1);
}

TEST(TelemetryCsv, ConvertsUnitsFromOptionAndColumnName) {
    ReaderOptions o;
    o.magUnit = MagUnit::UT;
    auto r = CsvReader::fromString(GOOD, o);
    ASSERT_TRUE(r);
    auto rows = readAll(*r);
    ASSERT_EQ(rows.size(), 2u);
    EXPECT_DOUBLE_EQ(rows[0].mag_nT[0], 1000.0);

    auto g = CsvReader::fromString(
        "time_utc,lat_deg,lon_deg,alt_m,mag_x_G,mag_y_G,mag_z_G\n"
        "2026-12-14T00:00:00.5Z,10,20,500000,0.3,-0.1,0.25\n",
        o);
    ASSERT_TRUE(g) << g.error().message;
    EXPECT_EQ(g->columns().magUnit, MagUnit::G);
    EXPECT_EQ(g->columns().frame, PositionFrame::GEODETIC);
    auto rows2 = readAll(*g);
    ASSERT_EQ(rows2.size(), 1u);
    EXPECT_NEAR(rows2[0].mag_nT[0], 30000.0, 1e-9);
    EXPECT_DOUBLE_EQ(rows2[0].t_unix_s, 1797206400.5);  // interfaces.md example epoch
    for (auto [u, f] : {std::pair{MagUnit::NT, 1.0}, {MagUnit::MG, 100.0}, {MagUnit::T, 1e9}}) {
        EXPECT_DOUBLE_EQ(nanoteslaPer(u), f);
        EXPECT_EQ(*parseMagUnit(toString(u)), u);
    }
}

/// The times of a one-column-of-time file, read strictly: the values, or the first error.
Result<std::vector<double>> readIsoTimes(const std::vector<std::string>& times) {
    std::string text = "time_utc,lat_deg,lon_deg,alt_m,mag_x,mag_y,mag_z\n";
    for (const auto& t : times) {
        text += t + ",0,0,500000,1,2,3\n";
    }
    ReaderOptions o;
    o.strict = true;
    auto r = CsvReader::fromString(text, o, "iso.csv");
    if (!r) {
        return tl::unexpected(r.error());
    }
    std::vector<double> out;
    Sample s;
    for (;;) {
        auto got = r->next(s);
        if (!got) {
            return tl::unexpected(got.error());
        }
        if (!*got) {
            return out;
        }
        out.push_back(s.t_unix_s);
    }
}

// The time_utc column is read by lib/core's parseIso8601, the parser of `magcal field --time`:
// the forms it accepts (a space for T, a date alone, Z, an offset, no designator) and its
// range checks.
TEST(TelemetryCsv, IsoTimeColumnAcceptsTheFormsAndOffsetsOfCoreTime) {
    auto t = readIsoTimes({"1970-01-01T00:00:00Z", "2000-01-01", "2000-03-01 12:34:56.25",
                           " 2000-03-01T12:34:57.5-01:30 \r"});
    ASSERT_TRUE(t) << t.error().message;
    ASSERT_EQ(t->size(), 4U);
    EXPECT_EQ((*t)[0], 0.0);
    EXPECT_EQ((*t)[1], 946684800.0);
    EXPECT_EQ((*t)[2], 951914096.25);
    EXPECT_EQ((*t)[3], 951914097.5 + 5400.0);  // local time 1 h 30 min behind UTC
    auto offset = readIsoTimes({"2000-01-01T00:00:00+02:00", "2000-01-01T00:00:00Z"});
    ASSERT_TRUE(offset) << offset.error().message;
    EXPECT_EQ((*offset)[0], 946684800.0 - 7200.0);  // two hours ahead of UTC
    EXPECT_EQ((*offset)[1], 946684800.0);
}

TEST(TelemetryCsv, IsoTimeColumnRejectsWhatCoreTimeRejectsNamingTheField) {
    auto month = readIsoTimes({"2000-13-01T00:00:00Z"});
    ASSERT_FALSE(month);
    EXPECT_NE(month.error().message.find("iso.csv:2: bad time_utc '2000-13-01T00:00:00Z': "),
              std::string::npos)
        << month.error().message;
    EXPECT_NE(month.error().message.find("month 13 is not 01..12"), std::string::npos)
        << month.error().message;
    auto zone = readIsoTimes({"2000-01-01T00:00:00 UTC"});
    ASSERT_FALSE(zone);
    EXPECT_NE(zone.error().message.find("bad time_utc '2000-01-01T00:00:00 UTC'"),
              std::string::npos)
        << zone.error().message;
}

// 23:59:60 is a time only at the end of a day that ends in a leap second (ERFA's table); it
// maps by the POSIX formula onto the next day's first second.
TEST(TelemetryCsv, IsoTimeColumnTakesALeapSecondOnlyOnALeapSecondDay) {
    auto leap = readIsoTimes({"2016-12-31T23:59:59.5Z", "2016-12-31T23:59:60.5Z"});
    ASSERT_TRUE(leap) << leap.error().message;
    ASSERT_EQ(leap->size(), 2U);
    EXPECT_EQ((*leap)[0], 1483228799.5);
    EXPECT_EQ((*leap)[1], 1483228800.5);
    auto notLeap = readIsoTimes({"2026-06-30T23:59:59Z", "2026-06-30T23:59:60Z"});
    ASSERT_FALSE(notLeap);
    EXPECT_NE(notLeap.error().message.find("iso.csv:3: bad time_utc '2026-06-30T23:59:60Z'"),
              std::string::npos)
        << notLeap.error().message;
    EXPECT_NE(notLeap.error().message.find("second 60"), std::string::npos)
        << notLeap.error().message;
    // Not strict: the row is skipped and counted, the others are read.
    std::string text =
        "time_utc,lat_deg,lon_deg,alt_m,mag_x,mag_y,mag_z\n"
        "2026-06-30T23:59:59Z,0,0,500000,1,2,3\n"
        "2026-06-30T23:59:60Z,0,0,500000,1,2,3\n"
        "2026-07-01T00:00:00Z,0,0,500000,1,2,3\n";
    auto r = CsvReader::fromString(text, {}, "iso.csv");
    ASSERT_TRUE(r) << r.error().message;
    const auto rows = readAll(*r);
    ASSERT_EQ(rows.size(), 2U);
    EXPECT_EQ(r->skippedRows(), 1U);
}

// The writer's time_utc text is lib/core's formatIso8601 with microseconds; a time without an
// ISO form is an error naming it, and the uncommitted file is not left behind.
TEST(TelemetryCsv, WriterFormatsIsoTimesWithCoreTime) {
    const fs::path p = tempDir() / "iso-write.csv";
    Columns c;
    c.time = TimeColumn::ISO_UTC;
    c.frame = PositionFrame::GEODETIC;
    {
        auto w = CsvWriter::create(p, c);
        ASSERT_TRUE(w) << w.error().message;
        Sample s;
        s.pos = {0.0, 0.0, 500000.0};
        s.t_unix_s = -0.5;
        ASSERT_TRUE(w->write(s));
        s.t_unix_s = 1797206400.25;
        ASSERT_TRUE(w->write(s));
        ASSERT_TRUE(w->commit());
    }
    const std::string text = slurp(p);
    EXPECT_NE(text.find("\n1969-12-31T23:59:59.500000Z,"), std::string::npos) << text;
    EXPECT_NE(text.find("\n2026-12-14T00:00:00.250000Z,"), std::string::npos) << text;
    const fs::path bad = tempDir() / "iso-write-bad.csv";
    {
        auto w = CsvWriter::create(bad, c);
        ASSERT_TRUE(w) << w.error().message;
        Sample s;
        s.t_unix_s = 1e300;
        auto wr = w->write(s);
        ASSERT_FALSE(wr);
        EXPECT_NE(wr.error().message.find("1e+300"), std::string::npos) << wr.error().message;
        EXPECT_NE(wr.error().message.find("no ISO 8601 form"), std::string::npos)
            << wr.error().message;
    }
    EXPECT_FALSE(fs::exists(bad));
    EXPECT_FALSE(fs::exists(bad.string() + ".tmp"));
}

// detail::parseFloat (fast_float with std::from_chars' range rule) gives what std::from_chars
// gives: the value, the end and the error, for the edge cases and for random numerals.
TEST(TelemetryCsv, ParseFloatAgreesWithFromChars) {
    auto same = [](const std::string& x) {
        double a = -7.0, b = -7.0;
        const auto ra = std::from_chars(x.data(), x.data() + x.size(), a);
        const auto rb = detail::parseFloat(x.data(), x.data() + x.size(), b);
        EXPECT_EQ(ra.ec, rb.ec) << "'" << x << "'";
        EXPECT_EQ(ra.ptr, rb.ptr) << "'" << x << "'";
        if (std::isnan(a)) {
            EXPECT_TRUE(std::isnan(b)) << "'" << x << "'";
        } else {
            EXPECT_EQ(std::bit_cast<std::uint64_t>(a), std::bit_cast<std::uint64_t>(b))
                << "'" << x << "' read as " << b << ", from_chars " << a;
        }
    };
    for (const char* x : {"1e400",
                          "-1e400",
                          "1e-400",
                          "-1e-400",
                          "0.0001e-320",
                          "4e-320",
                          "1e-310",
                          "inf",
                          "-inf",
                          "INFINITY",
                          "nan",
                          "-nan",
                          "nan(123)",
                          "0x1p3",
                          "1.",
                          ".5",
                          "-.5",
                          "1e",
                          "1e+",
                          "+1",
                          "1,2",
                          "00012",
                          "1.7976931348623157e308",
                          "1.7976931348623159e308",
                          "2.4703282292062328e-324",
                          "2.4703282292062327e-324",
                          " 1",
                          "-",
                          "",
                          "e5",
                          "-0",
                          "0e999999999999",
                          "0.000e-999",
                          "123456789012345678901234567890",
                          "1_",
                          "9007199254740993",
                          "1e22",
                          "1e23"}) {
        same(x);
    }
    std::mt19937_64 rng(7);
    std::uniform_int_distribution<int> len(1, 25), exp10(-340, 330), pick(0, 9), coin(0, 3);
    for (int i = 0; i < 20000; ++i) {
        std::string x = coin(rng) == 0 ? "-" : "";
        const int n = len(rng);
        for (int k = 0; k < n; ++k) {
            x += static_cast<char>('0' + pick(rng));
        }
        if (coin(rng) != 0) {
            x.insert(x.size() - static_cast<std::size_t>(pick(rng)) % x.size(), ".");
        }
        if (coin(rng) != 0) {
            x += "e" + std::to_string(exp10(rng));
        }
        same(x);
    }
}

TEST(TelemetryCsv, RoundTripsEveryColumnThroughTheWriter) {
    const fs::path p = tempDir() / "roundtrip.csv";
    Columns c;
    c.time = TimeColumn::ISO_UTC;
    c.frame = PositionFrame::ITRS;
    c.magUnit = MagUnit::UT;
    c.hasPayloadCurrent = c.hasEclipse = c.hasTemp = true;
    c.hk = {"hk_array_current_a"};
    c.extra = {"note"};
    std::mt19937_64 rng(7);
    std::normal_distribution<double> n(0.0, 30000.0);
    std::vector<Sample> in;
    {
        auto w = CsvWriter::create(p, c);
        ASSERT_TRUE(w) << w.error().message;
        std::vector<double> hk(1);
        std::vector<std::string_view> extra{"abc"};
        for (int i = 0; i < 50; ++i) {
            Sample s;
            s.t_unix_s = 1.7e9 + i * 0.125;
            s.pos = {n(rng) * 200, n(rng) * 200, n(rng) * 200};
            s.mag_nT = {n(rng), n(rng), n(rng)};
            s.payloadCurrent_A = i % 3 == 0 ? NOT_GIVEN : 0.5 * i;
            s.eclipse = i % 2;
            s.temp_C = 20.0 + 0.1 * i;
            hk[0] = 1.5;
            s.hk = hk;
            s.extra = extra;
            ASSERT_TRUE(w->write(s));
            in.push_back(s);
        }
        ASSERT_TRUE(w->commit());
    }
    EXPECT_FALSE(fs::exists(p.string() + ".tmp"));
    ReaderOptions o;
    o.strict = true;
    o.chunkBytes = 300;  // force many chunk boundaries
    auto r = CsvReader::open(p, o);
    ASSERT_TRUE(r) << r.error().message;
    EXPECT_EQ(r->columns().hk, c.hk);
    EXPECT_EQ(r->columns().extra, c.extra);
    EXPECT_EQ(r->columns().magUnit, MagUnit::UT);
    Sample s;
    for (const Sample& want : in) {
        auto got = r->next(s);
        ASSERT_TRUE(got && *got) << (got ? "end" : got.error().message);
        EXPECT_NEAR(s.t_unix_s, want.t_unix_s, 1e-6);
        for (int k = 0; k < 3; ++k) {
            EXPECT_EQ(s.pos[k], want.pos[k]);
            EXPECT_NEAR(s.mag_nT[k], want.mag_nT[k], 1e-9 * std::abs(want.mag_nT[k]));
        }
        EXPECT_EQ(std::isnan(s.payloadCurrent_A), std::isnan(want.payloadCurrent_A));
        if (!std::isnan(want.payloadCurrent_A)) {
            EXPECT_EQ(s.payloadCurrent_A, want.payloadCurrent_A);
        }
        EXPECT_EQ(s.eclipse, want.eclipse);
        EXPECT_EQ(s.temp_C, want.temp_C);
        ASSERT_EQ(s.hk.size(), 1u);
        EXPECT_EQ(s.hk[0], 1.5);
        ASSERT_EQ(s.extra.size(), 1u);
        EXPECT_EQ(s.extra[0], "abc");
    }
    auto end = r->next(s);
    ASSERT_TRUE(end);
    EXPECT_FALSE(*end);
}

TEST(TelemetryCsv, UncommittedWriterLeavesNothing) {
    const fs::path p = tempDir() / "never.csv";
    fs::remove(p);
    {
        auto w = CsvWriter::create(p, Columns{});
        ASSERT_TRUE(w);
        Sample s;
        ASSERT_TRUE(w->write(s));
        EXPECT_TRUE(fs::exists(p.string() + ".tmp"));
    }
    EXPECT_FALSE(fs::exists(p));
    EXPECT_FALSE(fs::exists(p.string() + ".tmp"));
    auto bad = CsvWriter::create(tempDir() / "no-such-dir" / "x.csv", Columns{});
    ASSERT_FALSE(bad);
    EXPECT_NE(bad.error().message.find("no-such-dir"), std::string::npos);
}

TEST(TelemetryCsv, CommitReplacesAnExistingFileWhole) {
    const fs::path p = tempDir() / "replace.csv";
    { std::ofstream(p) << "old content\n"; }
    auto w = CsvWriter::create(p, Columns{});
    ASSERT_TRUE(w);
    EXPECT_EQ(slurp(p), "old content\n");  // untouched until commit
    ASSERT_TRUE(w->commit());
    EXPECT_EQ(slurp(p), "t_unix_s,eci_x_m,eci_y_m,eci_z_m,mag_x,mag_y,mag_z\n");
}

TEST(TelemetryCsvBadInput, MissingFileNamesThePath) {
    auto r = CsvReader::open(tempDir() / "absent.csv", {});
    ASSERT_FALSE(r);
    EXPECT_NE(r.error().message.find("absent.csv"), std::string::npos);
}

TEST(TelemetryCsvBadInput, EmptyFile) {
    expectError("", "t.csv:1: empty file");
}

TEST(TelemetryCsvBadInput, MissingColumns) {
    expectError("t_unix_s,eci_x_m,eci_y_m,mag_x,mag_y,mag_z\n", "t.csv:1: missing column eci_z_m");
    expectError("t_unix_s,eci_x_m,eci_y_m,eci_z_m,mag_x,mag_y\n", "t.csv:1: missing column mag_z");
    expectError("eci_x_m,eci_y_m,eci_z_m,mag_x,mag_y,mag_z\n", "t.csv:1: missing time column");
    expectError("t_unix_s,mag_x,mag_y,mag_z\n", "t.csv:1: missing position columns");
}

TEST(TelemetryCsvBadInput, MixedFrames) {
    expectError("t_unix_s,eci_x_m,eci_y_m,eci_z_m,ecef_x_m,ecef_y_m,ecef_z_m,mag_x,mag_y,mag_z\n",
                "t.csv:1: mixed position frames");
    expectError("t_unix_s,eci_x_m,eci_y_m,eci_z_m,lat_deg,mag_x,mag_y,mag_z\n",
                "t.csv:1: mixed position frames");
}

TEST(TelemetryCsvBadInput, UnknownUnit) {
    expectError("t_unix_s,eci_x_m,eci_y_m,eci_z_m,mag_x_furlong,mag_y_furlong,mag_z_furlong\n",
                "t.csv:1: unknown magnetic field unit 'furlong'");
    auto u = parseMagUnit("gauss");
    ASSERT_FALSE(u);
    EXPECT_NE(u.error().message.find("'gauss'"), std::string::npos);
}

TEST(TelemetryCsvBadInput, DuplicateColumn) {
    expectError("t_unix_s,eci_x_m,eci_y_m,eci_z_m,mag_x,mag_y,mag_z,mag_x\n",
                "t.csv:1: duplicate column mag_x");
}

TEST(TelemetryCsvBadInput, TruncatedRowAtEndOfFile) {
    expectError(std::string(GOOD) + "102,7000000,2,0,7", "t.csv:4: truncated row");
}

TEST(TelemetryCsvBadInput, WrongFieldCount) {
    expectError(std::string(GOOD) + "102,7000000,2,0,7,8\n", "t.csv:4: 6 fields, the header has 7");
    expectError(std::string(GOOD) + "102,7000000,2,0,7,8,9,10\n",
                "t.csv:4: 8 fields, the header has 7");
}

TEST(TelemetryCsvBadInput, TimeNotIncreasing) {
    expectError(std::string(GOOD) + "101,7000000,2,0,7,8,9\n", "t.csv:4: time not increasing");
}

TEST(TelemetryCsvBadInput, BadNumbers) {
    expectError(std::string(GOOD) + "102,7000000,2,0,7,x8,9\n", "t.csv:4: bad mag_y 'x8'");
    expectError(std::string(GOOD) + "102,,2,0,7,8,9\n", "t.csv:4: bad eci_x_m ''");
    expectError("time_utc,ecef_x_m,ecef_y_m,ecef_z_m,mag_x,mag_y,mag_z\nyesterday,1,2,3,4,5,6\n",
                "t.csv:2: bad time_utc 'yesterday'");
}

TEST(TelemetryCsvBadInput, NonStrictSkipsAndCountsWithLineNumbers) {
    const std::string text = std::string(GOOD) +
                             "101.5,7000000,2,0,7,8,9\n"  // good
                             "101.5,7000000,2,0,7,8,9\n"  // line 5: time not increasing
                             "102,7000000,2,0,7,8\n"      // line 6: short
                             "\n"                         // blank: ignored
                             "103,7000000,2,0,7,8,9";     // no final newline, complete: kept
    auto r = CsvReader::fromString(text, {}, "t.csv");
    ASSERT_TRUE(r);
    auto rows = readAll(*r);
    ASSERT_EQ(rows.size(), 4u);
    EXPECT_EQ(rows.back().line, 8u);
    EXPECT_EQ(r->skippedRows(), 2u);
    ASSERT_EQ(r->skippedMessages().size(), 2u);
    EXPECT_NE(r->skippedMessages()[0].find("t.csv:5: time not increasing"), std::string::npos);
    EXPECT_NE(r->skippedMessages()[1].find("t.csv:6: 6 fields"), std::string::npos);
}

TEST(TelemetryCsvBadInput, RowLongerThanChunkIsFatal) {
    ReaderOptions o;
    o.chunkBytes = 256;
    const std::string text =
        std::string(GOOD) + "102,7000000,2,0,7,8," + std::string(400, '9') + "\n";
    auto r = CsvReader::fromString(text, o, "t.csv");
    ASSERT_TRUE(r);
    Sample s;
    ASSERT_TRUE(r->next(s));
    ASSERT_TRUE(r->next(s));
    auto got = r->next(s);
    ASSERT_FALSE(got);
    EXPECT_NE(got.error().message.find("t.csv:4: row longer than"), std::string::npos);
}

TEST(TelemetryCsv, CarriesUnknownColumnsAndCrlf) {
    auto r = CsvReader::fromString(
        "t_unix_s,teme_x_m,teme_y_m,teme_z_m,mag_x,mag_y,mag_z,eclipse,hk_mtq_x,comment\r\n"
        "5,1,2,3,4,5,6,1,,hello\r\n",
        {});
    ASSERT_TRUE(r) << r.error().message;
    EXPECT_EQ(r->columns().frame, PositionFrame::TEME);
    auto rows = readAll(*r);
    ASSERT_EQ(rows.size(), 1u);
    EXPECT_EQ(rows[0].eclipse, 1);
    ASSERT_EQ(rows[0].hk.size(), 1u);
    EXPECT_TRUE(std::isnan(rows[0].hk[0]));
    ASSERT_EQ(rows[0].extra.size(), 1u);
    EXPECT_EQ(rows[0].extra[0], "hello");
}

// The numeric fast path (from_chars straight from the row) must accept and reject exactly
// what the general path does: blanks, '+', '\r' inside a row, inf/nan, exponents, a trailing
// comma, an empty or half-numeric field, a non-finite time.
TEST(TelemetryCsv, NumericFastPathMatchesTheGeneralParse) {
    const std::string header = "t_unix_s,eci_x_m,eci_y_m,eci_z_m,mag_x,mag_y,mag_z\n";
    struct Case {
        std::string row;
        bool ok;
        std::array<double, 7> v;  // t, pos, mag (nT)
        std::string error;
    };
    const double inf = std::numeric_limits<double>::infinity();
    const std::vector<Case> cases{
        {"100,1,2,3,4,5,6", true, {100, 1, 2, 3, 4, 5, 6}, ""},
        {" 100, 1 ,+2,3\t,4 , 5,6 ", true, {100, 1, 2, 3, 4, 5, 6}, ""},
        {"1e2,-1.5e6,2.25,0,7E1,-0,6", true, {100, -1.5e6, 2.25, 0, 70, -0.0, 6}, ""},
        {"100,inf,2,3,4,5,6", true, {100, inf, 2, 3, 4, 5, 6}, ""},
        {"100,1\r,2,3,4,5,6", true, {100, 1, 2, 3, 4, 5, 6}, ""},
        {"100,1,2,3,4,5,6,", false, {}, "8 fields"},
        {"100,1,2,3,4,5x,6", false, {}, "bad mag_y '5x'"},
        {"100,1,,3,4,5,6", false, {}, "bad eci_y_m ''"},
        {"inf,1,2,3,4,5,6", false, {}, "bad t_unix_s 'inf'"},
        {"100,1,2,3,4,5,6 7", false, {}, "bad mag_z '6 7'"},
        {"100,1,2,3,4,5", false, {}, "6 fields"},
        // plain decimals at the edges: leading zeros, -0.0, mantissas either side of 2^53
        {"100,00012.50,-0.0,9007199254740992,9007199254740993,1.,-7",
         true,
         {100, 12.5, -0.0, 9007199254740992.0, 9007199254740992.0, 1, -7},
         ""},
        {"100,.5,2,3,4,5,6", true, {100, 0.5, 2, 3, 4, 5, 6}, ""},  // parseFloat takes it
        {"100,1.5.2,2,3,4,5,6", false, {}, "bad eci_x_m '1.5.2'"},
        {"100,-,2,3,4,5,6", false, {}, "bad eci_x_m '-'"},
        {"100,--1,2,3,4,5,6", false, {}, "bad eci_x_m '--1'"},
    };
    for (const Case& c : cases) {
        SCOPED_TRACE(c.row);
        ReaderOptions o;
        o.strict = true;
        auto r = CsvReader::fromString(header + c.row + "\n", o, "t.csv");
        ASSERT_TRUE(r) << r.error().message;
        Sample s;
        auto got = r->next(s);
        if (!c.ok) {
            ASSERT_FALSE(got.has_value());
            EXPECT_NE(got.error().message.find(c.error), std::string::npos) << got.error().message;
            continue;
        }
        ASSERT_TRUE(got.has_value()) << got.error().message;
        ASSERT_TRUE(*got);
        const std::array<double, 7> v{s.t_unix_s,  s.pos[0],    s.pos[1],   s.pos[2],
                                      s.mag_nT[0], s.mag_nT[1], s.mag_nT[2]};
        for (std::size_t k = 0; k < 7; ++k) {
            EXPECT_EQ(v[k], c.v[k]) << "column " << k;
            EXPECT_EQ(std::signbit(v[k]), std::signbit(c.v[k])) << "column " << k;
        }
    }
}

// Every plain decimal the reader takes must be the very double std::from_chars gives for the
// same text (the reader parses with fast_float plus from_chars' range rule): 1-19
// significant digits, 0-22 fraction digits, both signs, magnitudes 1e-6 .. 1e9.
TEST(TelemetryCsv, PlainDecimalsAreBitIdenticalToFromChars) {
    std::mt19937_64 rng(42);
    std::uniform_real_distribution<double> mag(-6.0, 9.0);
    std::uniform_int_distribution<int> frac(0, 22), sign(0, 1);
    std::string text = "t_unix_s,eci_x_m,eci_y_m,eci_z_m,mag_x,mag_y,mag_z\n";
    std::vector<std::array<std::string, 6>> fields;
    constexpr int ROWS = 4000;
    for (int i = 0; i < ROWS; ++i) {
        std::array<std::string, 6> f;
        for (auto& x : f) {
            const double v = (sign(rng) ? -1.0 : 1.0) * std::pow(10.0, mag(rng));
            char buf[64];
            std::snprintf(buf, sizeof buf, "%.*f", frac(rng), v);
            x = buf;
        }
        text += std::to_string(1000 + i);
        for (const auto& x : f) {
            text += "," + x;
        }
        text += "\n";
        fields.push_back(f);
    }
    ReaderOptions o;
    o.strict = true;
    auto r = CsvReader::fromString(text, o, "plain.csv");
    ASSERT_TRUE(r) << r.error().message;
    Sample s;
    int compared = 0;
    for (int i = 0; i < ROWS; ++i) {
        auto got = r->next(s);
        ASSERT_TRUE(got.has_value()) << got.error().message;
        ASSERT_TRUE(*got);
        const double v[6] = {s.pos[0], s.pos[1], s.pos[2], s.mag_nT[0], s.mag_nT[1], s.mag_nT[2]};
        for (int k = 0; k < 6; ++k) {
            const std::string& x = fields[static_cast<std::size_t>(i)][static_cast<std::size_t>(k)];
            double want = 0.0;
            const auto [ptr, ec] = std::from_chars(x.data(), x.data() + x.size(), want);
            ASSERT_EQ(ec, std::errc());
            ASSERT_EQ(ptr, x.data() + x.size());
            ASSERT_EQ(std::bit_cast<std::uint64_t>(v[k]), std::bit_cast<std::uint64_t>(want))
                << "'" << x << "' read as " << v[k];
            ++compared;
        }
    }
    EXPECT_EQ(compared, 6 * ROWS);
}

}  // namespace
