/// @file doctor_checks.cpp
/// @brief The verdicts of `magcal doctor` from injected facts (doctor_checks.hpp).

#include "doctor_checks.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace magcal::cli::doctor {

namespace {

bool contains(const std::vector<std::string>& v, const std::string& x) {
    return std::find(v.begin(), v.end(), x) != v.end();
}

std::string join(const std::vector<std::string>& v) {
    std::string out;
    for (const auto& s : v) {
        out += (out.empty() ? "" : ", ") + s;
    }
    return out;
}

std::string octal(std::uint32_t mode) {
    char buf[16];
    std::snprintf(buf, sizeof buf, "%04o", static_cast<unsigned>(mode));
    return buf;
}

std::string fixed(double v, int digits) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.*f", digits, v);
    return buf;
}

// UTC calendar date of a Unix time, for messages (proleptic Gregorian, days from civil).
std::string isoDate(double t_unix_s) {
    const auto days = static_cast<long long>(std::floor(t_unix_s / 86400.0));
    const long long z = days + 719468;
    const long long era = (z >= 0 ? z : z - 146096) / 146097;
    const long long doe = z - era * 146097;
    const long long yoe = (doe - doe / 1460 + doe / 36524 - doe / 146096) / 365;
    const long long doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    const long long mp = (5 * doy + 2) / 153;
    const long long d = doy - (153 * mp + 2) / 5 + 1;
    const long long m = mp < 10 ? mp + 3 : mp - 9;
    const long long y = yoe + era * 400 + (m <= 2 ? 1 : 0);
    char buf[96];
    std::snprintf(buf, sizeof buf, "%04lld-%02lld-%02lld", y, m, d);
    return buf;
}

Check make(std::string name, Verdict v, std::string detail, std::string action = {}) {
    return Check{std::move(name), v, std::move(detail), std::move(action)};
}

}  // namespace

const char* verdictName(Verdict v) noexcept {
    switch (v) {
        case Verdict::OK:
            return "ok";
        case Verdict::WARN:
            return "warn";
        case Verdict::FAIL:
            return "fail";
    }
    return "fail";
}

std::string formatLine(const Check& c) {
    char verdict[8];
    std::snprintf(verdict, sizeof verdict, "%-4s", verdictName(c.verdict));
    std::string line = std::string(verdict) + " " + c.name + ": " + c.detail;
    if (!c.action.empty()) {
        line += " -> " + c.action;
    }
    return line;
}

bool isFlightDriver(const std::string& driver) noexcept {
    return driver == "rm3100";
}

Check checkDataSource(const DaemonConfig& cfg) {
    if (isFlightDriver(cfg.driver)) {
        return make("data source", Verdict::OK,
                    "sensor.driver = \"rm3100\" in " + cfg.path + " (real hardware)");
    }
    return make("data source", Verdict::WARN,
                "sensor.driver = \"" + cfg.driver + "\" in " + cfg.path +
                    ": magcald publishes SIMULATED data (flagged simulated)",
                "for flight use /etc/magcald/magcald.toml (driver = \"rm3100\")");
}

Check checkAccounts(const std::string& user, const std::vector<std::string>& groups,
                    const AccountFacts& facts) {
    std::vector<std::string> missingGroups;
    std::vector<std::string> notMember;
    for (const auto& g : groups) {
        if (!contains(facts.existingGroups, g)) {
            missingGroups.push_back(g);
        } else if (!contains(facts.memberOf, g)) {
            notMember.push_back(g);
        }
    }
    const std::string fix = "reinstall magcald or run: systemd-sysusers magcald.conf";
    if (!facts.userExists) {
        return make("user", Verdict::FAIL, "no user " + user + " (the service cannot start)", fix);
    }
    if (!missingGroups.empty()) {
        return make("user", Verdict::FAIL, "group(s) " + join(missingGroups) + " do not exist",
                    fix);
    }
    if (!notMember.empty()) {
        return make("user", Verdict::FAIL, user + " is not in group(s) " + join(notMember),
                    "run: systemd-sysusers magcald.conf (or usermod -aG " + join(notMember) + " " +
                        user + ")");
    }
    return make("user", Verdict::OK, user + " exists, in " + join(groups));
}

std::string gpioChipPath(const std::string& drdyChip) {
    if (drdyChip.find('/') != std::string::npos) {
        return drdyChip;
    }
    return "/dev/" + drdyChip;
}

Check checkDeviceNode(const std::string& what, const std::string& path, const std::string& group,
                      bool needed, const NodeFacts& facts) {
    if (!needed) {
        return make(what, Verdict::OK, path + " not used by the simulated driver");
    }
    if (!facts.exists) {
        return make(what, Verdict::FAIL,
                    path + " does not exist (the flight configuration needs it)",
                    what == "spi device"
                        ? "enable the SPI controller and spidev on this board (device tree), "
                          "or fix sensor.spi_device"
                        : "enable the GPIO controller (device tree), or fix sensor.drdy_chip");
    }
    if (!facts.isCharDevice) {
        return make(what, Verdict::FAIL, path + " is not a character device",
                    "fix the path in the configuration");
    }
    const bool groupRw = (facts.mode & 060U) == 060U;
    if (facts.group != group || !groupRw) {
        return make(what, Verdict::FAIL,
                    path + " is group " + facts.group + " mode " + octal(facts.mode) +
                        ", magcald needs group " + group + " with rw",
                    "udevadm trigger (60-magcald.rules), or a udev rule for this board");
    }
    return make(what, Verdict::OK, path + " group " + group + " mode " + octal(facts.mode));
}

Check checkRoudi(const RoudiFacts& facts) {
    if (!facts.sharedMemoryEnabled) {
        return make("roudi", Verdict::OK,
                    std::string("not needed (shared memory off in ") + facts.ddsConfigPath +
                        (facts.roudiRunning ? "; iox-roudi runs anyway)" : ")"));
    }
    if (!facts.roudiRunning) {
        return make("roudi", Verdict::FAIL,
                    facts.ddsConfigPath + " enables shared memory but iox-roudi is not running",
                    "systemctl enable --now iox-roudi.service (package iceoryx)");
    }
    return make("roudi", Verdict::OK, "iox-roudi running (shared memory on)");
}

Check checkDdsDomain(std::int64_t domain) {
    if (domain < 0 || domain > 230) {
        return make("dds domain", Verdict::FAIL,
                    "dds.domain = " + std::to_string(domain) + " is outside 0..230",
                    "set dds.domain to the mission's domain id");
    }
    return make("dds domain", Verdict::OK, "domain " + std::to_string(domain));
}

Check checkDdsInterface(const DdsFacts& facts) {
    if (!facts.ddsConfigReadable) {
        return make("dds interface", Verdict::FAIL,
                    "cannot read " + facts.ddsConfigPath + " (CYCLONEDDS_URI of the unit)",
                    "reinstall magcald or fix the path");
    }
    if (!facts.pinnedInterface.empty()) {
        for (const auto& i : facts.interfaces) {
            if (i.name == facts.pinnedInterface) {
                if (!i.up) {
                    return make("dds interface", Verdict::FAIL,
                                i.name + " (pinned in " + facts.ddsConfigPath + ") is down",
                                "bring it up (ip link set " + i.name + " up)");
                }
                return make("dds interface", Verdict::OK,
                            i.name + " (pinned), up" + (i.multicast ? ", multicast" : ""));
            }
        }
        return make(
            "dds interface", Verdict::FAIL,
            "no interface " + facts.pinnedInterface + " (pinned in " + facts.ddsConfigPath + ")",
            "fix NetworkInterface in " + facts.ddsConfigPath);
    }
    std::vector<std::string> usable;
    for (const auto& i : facts.interfaces) {
        if (i.up && !i.loopback) {
            usable.push_back(i.name);
        }
    }
    if (usable.empty()) {
        return make("dds interface", Verdict::WARN,
                    "autodetermined, but only loopback is up: only this computer sees the data",
                    "bring up the payload network interface");
    }
    return make("dds interface", Verdict::OK,
                "autodetermined among " + join(usable) + " (pin one in " + facts.ddsConfigPath +
                    " on flight hardware)");
}

Check checkRtprio(const DaemonConfig& cfg, const LimitFacts& facts) {
    const std::string value = facts.rtprio ? std::to_string(*facts.rtprio) : "unlimited";
    const bool enough = !facts.rtprio || static_cast<std::int64_t>(*facts.rtprio) >= cfg.priority;
    if (!cfg.schedFifo) {
        return make("rlimit rtprio", Verdict::OK,
                    value + " (" + facts.source + "); realtime.sched_fifo is off");
    }
    if (!enough) {
        return make(
            "rlimit rtprio", Verdict::FAIL,
            value + " (" + facts.source + ") < realtime.priority " + std::to_string(cfg.priority),
            "LimitRTPRIO= in the unit (shipped: 60) or lower realtime.priority");
    }
    return make(
        "rlimit rtprio", Verdict::OK,
        value + " (" + facts.source + ") >= realtime.priority " + std::to_string(cfg.priority));
}

Check checkMemlock(const DaemonConfig& cfg, const LimitFacts& facts) {
    const std::string value =
        facts.memlock_B ? std::to_string(*facts.memlock_B) + " B" : "unlimited";
    if (!cfg.mlockall) {
        return make("rlimit memlock", Verdict::OK,
                    value + " (" + facts.source + "); realtime.mlockall is off");
    }
    if (facts.memlock_B) {
        return make("rlimit memlock", Verdict::FAIL,
                    value + " (" + facts.source + "): realtime.mlockall locks all memory",
                    "LimitMEMLOCK=infinity in the unit (shipped) or turn realtime.mlockall off");
    }
    return make("rlimit memlock", Verdict::OK, value + " (" + facts.source + ")");
}

Check checkModel(const ModelFacts& facts, double now_year) {
    if (!facts.loaded) {
        return make("field model", Verdict::FAIL, facts.error,
                    "install magcal-data or set MAGCAL_MODEL_PATH");
    }
    const double daysLeft = (facts.maxTime_year - now_year) * 365.25;
    const std::string what =
        facts.name + " (" + facts.dir + ") valid to " + fixed(facts.maxTime_year, 1);
    if (daysLeft <= 0.0) {
        return make("field model", Verdict::FAIL,
                    what + ": expired " + fixed(-daysLeft, 0) + " days ago",
                    "install a newer model (magcal field import-cof) and set field.model");
    }
    if (daysLeft < 180.0) {
        return make("field model", Verdict::WARN, what + ": " + fixed(daysLeft, 0) + " days left",
                    "plan the next model release (magcal field import-cof)");
    }
    return make("field model", Verdict::OK, what + ": " + fixed(daysLeft, 0) + " days left");
}

Check checkLeapTable(double now_unix_s, double tableEnd_unix_s, bool allowExtrapolation) {
    const double daysLeft = (tableEnd_unix_s - now_unix_s) / 86400.0;
    const std::string end = "leap-second table ends " + isoDate(tableEnd_unix_s);
    if (daysLeft <= 0.0) {
        if (!allowExtrapolation) {
            return make("leap seconds", Verdict::FAIL,
                        end +
                            " (passed) and frames.allow_leap_table_extrapolation is off: "
                            "GCRS orbits are refused",
                        "update liberfa, or set frames.allow_leap_table_extrapolation after "
                        "checking IERS Bulletin C");
        }
        return make("leap seconds", Verdict::WARN,
                    end + " (passed): TAI-UTC held at its last value",
                    "check IERS Bulletin C for a new leap second; update liberfa");
    }
    if (daysLeft < 30.0) {
        return make("leap seconds", Verdict::WARN,
                    end + " (" + fixed(daysLeft, 0) + " days left)" +
                        (allowExtrapolation ? "; then TAI-UTC is held at its last value"
                                            : "; then GCRS orbits are refused"),
                    "check IERS Bulletin C; update liberfa when a leap second is announced");
    }
    return make("leap seconds", Verdict::OK, end + " (" + fixed(daysLeft, 0) + " days left)");
}

Check checkStateDir(const std::string& user, const StateDirFacts& facts) {
    if (!facts.exists) {
        return make("state dir", Verdict::FAIL, facts.path + " does not exist",
                    "systemd-tmpfiles --create magcald.conf (or reinstall magcald)");
    }
    if (!facts.isDirectory) {
        return make("state dir", Verdict::FAIL, facts.path + " is not a directory",
                    "move it away; systemd-tmpfiles --create magcald.conf");
    }
    if (facts.owner != user || (facts.mode & 0700U) != 0700U) {
        return make(
            "state dir", Verdict::FAIL,
            facts.path + " is owned by " + facts.owner + " mode " + octal(facts.mode) +
                ", magcald needs it as owner with rwx",
            "chown " + user + ":" + user + " " + facts.path + " && chmod 0750 " + facts.path);
    }
    if ((facts.mode & 0007U) != 0U) {
        return make("state dir", Verdict::WARN,
                    facts.path + " mode " + octal(facts.mode) + " is open to other users",
                    "chmod 0750 " + facts.path);
    }
    return make("state dir", Verdict::OK,
                facts.path + " owned by " + user + " mode " + octal(facts.mode));
}

bool allPassed(const std::vector<Check>& checks) noexcept {
    return std::none_of(checks.begin(), checks.end(),
                        [](const Check& c) { return c.verdict == Verdict::FAIL; });
}

}  // namespace magcal::cli::doctor
