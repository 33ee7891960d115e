// SPDX-License-Identifier: Apache-2.0
#include "app/run_options.hpp"

#include <charconv>

namespace magcal::daemon {

Result<Config> buildConfig(const RunOptions& opt) {
    Config cfg = defaultConfig();
    if (opt.configFile) {
        auto loaded = loadConfigFile(*opt.configFile);
        if (!loaded) {
            return tl::unexpected<Error>(loaded.error());
        }
        cfg = std::move(*loaded);
    }
    const auto set = [&](std::string_view key, const std::string& value,
                         std::string_view flag) -> Result<void> {
        auto r = setConfigValue(cfg, key, value);
        if (!r) {
            return fail(r.error().code, std::string(flag) + ": " + r.error().message);
        }
        return {};
    };
    Result<void> r;
    if (opt.sim && r) {
        r = set("sim.scenario", *opt.sim, "--sim");
        if (r) {
            r = set("sensor.driver", "emulator", "--sim");
        }
    }
    if (opt.speed && r) {
        char buf[32];
        const auto res = std::to_chars(buf, buf + sizeof buf, *opt.speed);
        r = set("sim.speed", std::string(buf, res.ptr), "--speed");
    }
    if (opt.stateDir && r) {
        r = set("state.dir", *opt.stateDir, "--state-dir");
    }
    if (opt.ddsConfig && r) {
        r = set("dds.config_file", *opt.ddsConfig, "--dds-config");
    }
    if (opt.logLevel && r) {
        r = set("log.level", *opt.logLevel, "--log-level");
    }
    if (opt.domain && r) {
        r = set("dds.domain", std::to_string(*opt.domain), "--domain");
    }
    if (!r) {
        return tl::unexpected<Error>(r.error());
    }
    return cfg;
}

}  // namespace magcal::daemon
