#pragma once
/// @file doctor_checks.hpp
/// @brief The verdicts of `magcal doctor` (cmd_doctor.cpp), as pure functions of facts the
/// command gathers from the system (users, device nodes, processes, limits, files, the clock).
/// Kept apart from the gathering so every verdict is unit-tested with injected facts
/// (tests/deploy/doctor_checks_test.cpp).
///
/// Each check gives one line: ok (nothing to do), warn (works, but act before it matters) or
/// fail (magcald will not run correctly), with what was found and what to do.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace magcal::cli::doctor {

enum class Verdict : std::uint8_t { OK, WARN, FAIL };

/// "ok", "warn" or "fail".
const char* verdictName(Verdict v) noexcept;

/// One line of the report.
struct Check {
    std::string name;  ///< short topic, e.g. "user", "spi device"
    Verdict verdict{Verdict::OK};
    std::string detail;  ///< what was found
    std::string action;  ///< what to do; empty for ok
};

/// `"<verdict> <name>: <detail>[ -> <action>]"`, the verdict padded to 4 characters.
std::string formatLine(const Check& c);

/// The keys of magcald.toml that the checks need, with magcald's defaults.
struct DaemonConfig {
    std::string path;                ///< file they came from (for the messages)
    std::string driver{"emulator"};  ///< sensor.driver
    std::string spiDevice{"/dev/spidev0.0"};
    std::string drdyChip{"gpiochip0"};  ///< name or /dev path
    std::int64_t domain{0};             ///< dds.domain
    bool schedFifo{false};              ///< realtime.sched_fifo
    std::int64_t priority{50};          ///< realtime.priority
    bool mlockall{false};               ///< realtime.mlockall
    std::string stateDir;               ///< state.dir ("" = $STATE_DIRECTORY = /var/lib/magcald)
    std::string fieldModel{"auto"};     ///< field.model
    bool allowLeapExtrapolation{true};  ///< frames.allow_leap_table_extrapolation
};

/// True when `driver` reads real hardware (rm3100); the others produce simulated data.
bool isFlightDriver(const std::string& driver) noexcept;

/// The configured data source: ok for rm3100, warn for a simulated source.
Check checkDataSource(const DaemonConfig& cfg);

// ---- user and groups
struct AccountFacts {
    bool userExists{false};
    std::vector<std::string> existingGroups;  ///< of the wanted groups, those that exist
    std::vector<std::string> memberOf;        ///< of the wanted groups, those the user is in
};
/// The service user and its supplementary groups (sysusers.d/magcald.conf).
Check checkAccounts(const std::string& user, const std::vector<std::string>& groups,
                    const AccountFacts& facts);

// ---- device nodes
struct NodeFacts {
    bool exists{false};
    bool isCharDevice{false};
    std::string group;      ///< owning group name (or its number)
    std::uint32_t mode{0};  ///< permission bits (st_mode & 07777)
};
/// One device node the flight configuration needs, owned by `group` with group rw
/// (60-magcald.rules). With a simulated driver the node is not needed: ok, saying so.
Check checkDeviceNode(const std::string& what, const std::string& path, const std::string& group,
                      bool needed, const NodeFacts& facts);

/// `drdy_chip` as a device path: "gpiochip0" -> "/dev/gpiochip0"; a path stays.
std::string gpioChipPath(const std::string& drdyChip);

// ---- RouDi
struct RoudiFacts {
    bool sharedMemoryEnabled{false};  ///< the DDS configuration enables iceoryx
    std::string ddsConfigPath;
    bool roudiRunning{false};  ///< an iox-roudi process exists
};
Check checkRoudi(const RoudiFacts& facts);

// ---- DDS domain and interface
struct InterfaceFacts {
    std::string name;
    bool up{false};
    bool loopback{false};
    bool multicast{false};
};
struct DdsFacts {
    std::string ddsConfigPath;
    bool ddsConfigReadable{false};
    std::string pinnedInterface;  ///< NetworkInterface name/address; "" = autodetermine
    std::vector<InterfaceFacts> interfaces;
};
/// The domain id must be one Cyclone DDS can map to ports (0..230).
Check checkDdsDomain(std::int64_t domain);
/// The interface DDS will use: a pinned one must exist and be up; autodetermined needs some
/// non-loopback interface up (else warn: only local processes see the data).
Check checkDdsInterface(const DdsFacts& facts);

// ---- limits
struct LimitFacts {
    std::string source;                      ///< where they were read, e.g. "magcald.service"
    std::optional<std::uint64_t> rtprio;     ///< soft RLIMIT_RTPRIO; nullopt = infinity
    std::optional<std::uint64_t> memlock_B;  ///< soft RLIMIT_MEMLOCK [B]; nullopt = infinity
};
Check checkRtprio(const DaemonConfig& cfg, const LimitFacts& facts);
Check checkMemlock(const DaemonConfig& cfg, const LimitFacts& facts);

// ---- model and leap seconds
struct ModelFacts {
    bool loaded{false};
    std::string error;  ///< why not (names the directories searched)
    std::string name;   ///< the model chosen for today
    double maxTime_year{0.0};
    std::string dir;
};
/// Days of validity left in the model for `now_year` (decimal year): fail when none is left
/// (magcald refuses samples), warn under 180 days (plan the next WMM release).
Check checkModel(const ModelFacts& facts, double now_year);
/// The leap-second table's end: warn within 30 days of it, fail after it when extrapolation is
/// off (magcald then refuses GCRS orbits), warn after it when it is on.
Check checkLeapTable(double now_unix_s, double tableEnd_unix_s, bool allowExtrapolation);

// ---- state directory
struct StateDirFacts {
    std::string path;
    bool exists{false};
    bool isDirectory{false};
    std::string owner;  ///< user name (or number)
    std::uint32_t mode{0};
};
Check checkStateDir(const std::string& user, const StateDirFacts& facts);

/// True when no check failed.
bool allPassed(const std::vector<Check>& checks) noexcept;

}  // namespace magcal::cli::doctor
