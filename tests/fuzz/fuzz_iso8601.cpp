/// @file fuzz_iso8601.cpp
/// @brief The time parser of every input: lib/core's parseTime (ISO 8601 / RFC 3339 and
/// `@SECONDS`, used by `--time`) and parseIso8601 (the `time_utc` column of the telemetry CSV,
/// `magcal field --csv` and the config). A parsed time must be finite and must survive
/// formatting: format (formatIso8601, and formatIso8601To as the CSV writer uses it), then parse
/// again, gives the same instant (to the printed digits and the double's resolution).

#include <cmath>
#include <span>
#include <string>

#include "core/time.hpp"
#include "harness.hpp"

namespace {

// Formatting rounds to 1e-9 s or 1e-6 s; a double near year 9999 resolves 3e-5 s.
constexpr double ROUND_TRIP_TOLERANCE_S = 1e-4;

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

    if (auto t = time::parseIso8601(text)) {
        // The CSV writer's form: six fraction digits into a fixed buffer.
        char buf[64];
        const std::size_t n = time::formatIso8601To(*t, 6, std::span<char>(buf, sizeof buf));
        if (n > 0 && n < sizeof buf) {
            const std::string f(buf, n);
            auto back = time::parseIso8601(f);
            FUZZ_CHECK(back.has_value(), "formatIso8601To wrote '" + f + "', which does not parse");
            FUZZ_CHECK(std::fabs(*back - *t) <= ROUND_TRIP_TOLERANCE_S,
                       "'" + text + "' -> " + f + " -> a different time");
        }
    }
    return 0;
}
