/// @file fuzz_telemetry_csv.cpp
/// @brief lib/telemetry's CsvReader (what `magcal replay` reads) over an in-memory text, with
/// the options taken from the first two bytes (strict, the mag unit, a small chunk size so
/// rows straddle chunk boundaries). Every row it returns has a finite time and increasing line
/// numbers (positions and fields may be NaN: the replay's screening rejects those); every error
/// names the source.

#include <cmath>
#include <string>

#include "harness.hpp"
#include "telemetry/telemetry_csv.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    using namespace magcal;
    fuzz::Input in(data, size);
    const std::uint8_t flags = in.byte();
    const std::uint8_t chunk = in.byte();
    telemetry::ReaderOptions opts;
    opts.strict = (flags & 1U) != 0;
    opts.magUnit = static_cast<telemetry::MagUnit>((flags >> 1U) % 5U);
    opts.maxKeptMessages = (flags >> 4U) & 3U;
    // 16 .. 4111 bytes: small enough that the fuzzer's short rows cross chunk boundaries.
    opts.chunkBytes = 16U + 16U * chunk;
    const std::string name = "fuzz.csv";
    auto reader = telemetry::CsvReader::fromString(std::string(in.rest()), opts, name);
    if (!reader) {
        FUZZ_CHECK(fuzz::namesSource(reader.error().message, name), reader.error().message);
        return 0;
    }
    telemetry::Sample s;
    std::uint64_t rows = 0;
    std::uint64_t lastLine = 1;
    for (;;) {
        auto more = reader->next(s);
        if (!more) {
            FUZZ_CHECK(fuzz::namesSource(more.error().message, name), more.error().message);
            break;
        }
        if (!*more) {
            break;
        }
        ++rows;
        FUZZ_CHECK(std::isfinite(s.t_unix_s), "a row with a non-finite time");
        FUZZ_CHECK(s.line > lastLine, "line numbers must increase");
        lastLine = s.line;
        FUZZ_CHECK(s.hk.size() == reader->columns().hk.size(), "hk values != hk columns");
        FUZZ_CHECK(s.extra.size() == reader->columns().extra.size(), "extras != extra columns");
    }
    FUZZ_CHECK(reader->skippedMessages().size() <= opts.maxKeptMessages,
               "more skipped-row messages kept than asked for");
    FUZZ_CHECK(reader->linesRead() >= rows, "fewer lines read than rows returned");
    return 0;
}
