/// @file fuzz_daemon_config.cpp
/// @brief magcald's TOML configuration (daemon/app/config.*): parseConfig over any text. An
/// error must name the source; an accepted configuration must validate, and its
/// `--dump-config` text must parse back to the same configuration (dump is documented as valid
/// TOML for the same values).

#include <string>

#include "app/config.hpp"
#include "harness.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    using namespace magcal;
    fuzz::Input in(data, size);
    const std::string name = "fuzz.toml";
    auto cfg = daemon::parseConfig(in.rest(), name);
    if (!cfg) {
        FUZZ_CHECK(fuzz::namesSource(cfg.error().message, name), cfg.error().message);
        return 0;
    }
    FUZZ_CHECK(daemon::validateConfig(*cfg).has_value(), "parseConfig accepted an invalid config");
    const std::string dumped = daemon::dumpConfig(*cfg);
    auto again = daemon::parseConfig(dumped, "dump.toml");
    FUZZ_CHECK(again.has_value(),
               "dumpConfig wrote a text parseConfig refuses: " + again.error().message);
    FUZZ_CHECK(daemon::dumpConfig(*again) == dumped, "dump -> parse -> dump changed the config");
    return 0;
}
