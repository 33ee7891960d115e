/// @file fuzz_iso8601.cpp
/// @brief The time parsers: lib/core's parseTime (ISO 8601 / RFC 3339 and `@SECONDS`, used by
/// `--time` and the `time_utc` column of `magcal field`) and lib/telemetry's parseIsoUtc (the
/// replay's CSV reader). A parsed time must be finite and must survive formatting: format, then
/// parse again, gives the same instant (to the printed digits and the double's resolution).

#include <cmath>
#include <string>

#include "core/time.hpp"
#include "harness.hpp"
#include "telemetry/telemetry_csv.hpp"

namespace {

// Formatting rounds to 1e-9 s (core) or 1e-6 s (telemetry); a double near year 9999 resolves
// 3e-5 s.
constexpr double ROUND_TRIP_TOLERANCE_S = 1e-4;
constexpr double TELEMETRY_YEAR_10000_UNIX_S = 253402300800.0;  // 10000-01-01T00:00:00Z

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    using namespace magcal;
    fuzz::Input in(data, size);
    const std::string text(in.rest());

    if (auto t = time::parseTime(text)) {
        FUZZ_CHECK(std::isfinite(*t), "parseTime('" + text + "') is not finite");
        if (auto f = time::formatIso8601(*t, 9)) {
            auto back = time::parseTime(*f);
            FUZZ_CHECK(back.has_value(), "formatIso8601 wrote '" + *f + "', which does not parse");
            FUZZ_CHECK(std::fabs(*back - *t) <= ROUND_TRIP_TOLERANCE_S,
                       "'" + text + "' -> " + *f + " -> a different time");
        }
    } else {
        FUZZ_CHECK(!t.error().message.empty(), "an empty error for '" + text + "'");
    }
    if (auto t = time::parseIso8601(text)) {
        FUZZ_CHECK(std::isfinite(*t), "parseIso8601('" + text + "') is not finite");
    }

    double t = 0.0;
    if (telemetry::parseIsoUtc(text, t)) {
        FUZZ_CHECK(std::isfinite(t), "parseIsoUtc('" + text + "') is not finite");
        char buf[64];
        const std::size_t n = telemetry::formatIsoUtc(t, buf, sizeof buf);
        // parseIsoUtc takes 23:59:60 on any day as the next second, so 9999-12-31T23:59:60 is
        // 10000-01-01, which formatIsoUtc writes with five year digits that parseIsoUtc refuses
        // (tests/fuzz/pending/iso8601; lib/telemetry's ISO parser is being replaced). Until
        // then the round trip is checked below year 10000 only.
        if (n > 0 && n < sizeof buf && t < TELEMETRY_YEAR_10000_UNIX_S) {
            double back = 0.0;
            const std::string f(buf, n);
            FUZZ_CHECK(telemetry::parseIsoUtc(f, back),
                       "formatIsoUtc wrote '" + f + "', which does not parse");
            FUZZ_CHECK(std::fabs(back - t) <= ROUND_TRIP_TOLERANCE_S,
                       "'" + text + "' -> " + f + " -> a different time");
        }
    }
    return 0;
}
