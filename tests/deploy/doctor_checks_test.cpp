/// @file doctor_checks_test.cpp
/// @brief The verdicts of `magcal doctor` (tools/magcal/doctor_checks.hpp) from injected facts:
/// every check's ok, warn and fail cases, and the line format operators read.

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "doctor_checks.hpp"

namespace magcal::cli::doctor {
namespace {

const std::vector<std::string> GROUPS{"spi", "gpio", "iceoryx"};

DaemonConfig flightConfig() {
    DaemonConfig c;
    c.path = "/etc/magcald/magcald.toml";
    c.driver = "rm3100";
    return c;
}

TEST(DoctorFormat, OneLineWithVerdictDetailAndAction) {
    EXPECT_EQ(formatLine({"user", Verdict::OK, "magcald exists", ""}), "ok   user: magcald exists");
    EXPECT_EQ(formatLine({"spi device", Verdict::FAIL, "/dev/spidev0.0 missing", "enable it"}),
              "fail spi device: /dev/spidev0.0 missing -> enable it");
    EXPECT_EQ(formatLine({"x", Verdict::WARN, "d", "a"}), "warn x: d -> a");
}

TEST(DoctorDataSource, SimulatedDriversWarnFlightIsOk) {
    EXPECT_EQ(checkDataSource(flightConfig()).verdict, Verdict::OK);
    DaemonConfig sim = flightConfig();
    for (const char* d : {"emulator", "rm3100-emulated"}) {
        sim.driver = d;
        const Check c = checkDataSource(sim);
        EXPECT_EQ(c.verdict, Verdict::WARN) << d;
        EXPECT_NE(c.detail.find("SIMULATED"), std::string::npos) << c.detail;
    }
}

TEST(DoctorAccounts, UserGroupsAndMembership) {
    AccountFacts f;
    EXPECT_EQ(checkAccounts("magcald", GROUPS, f).verdict, Verdict::FAIL) << "no user";
    f.userExists = true;
    f.existingGroups = {"spi", "iceoryx"};
    f.memberOf = {"spi", "iceoryx"};
    Check c = checkAccounts("magcald", GROUPS, f);
    EXPECT_EQ(c.verdict, Verdict::FAIL);
    EXPECT_NE(c.detail.find("gpio"), std::string::npos) << c.detail;
    f.existingGroups = GROUPS;
    c = checkAccounts("magcald", GROUPS, f);
    EXPECT_EQ(c.verdict, Verdict::FAIL) << "gpio exists, magcald not in it";
    EXPECT_NE(c.detail.find("not in group(s) gpio"), std::string::npos) << c.detail;
    EXPECT_NE(c.action.find("usermod -aG gpio magcald"), std::string::npos) << c.action;
    f.memberOf = GROUPS;
    EXPECT_EQ(checkAccounts("magcald", GROUPS, f).verdict, Verdict::OK);
}

TEST(DoctorDevices, MissingWrongGroupOrModeFailUnlessSimulated) {
    NodeFacts missing;
    Check c = checkDeviceNode("spi device", "/dev/spidev0.0", "spi", true, missing);
    EXPECT_EQ(c.verdict, Verdict::FAIL);
    EXPECT_NE(c.detail.find("/dev/spidev0.0 does not exist"), std::string::npos) << c.detail;
    EXPECT_NE(c.action.find("spidev"), std::string::npos) << c.action;
    EXPECT_EQ(checkDeviceNode("spi device", "/dev/spidev0.0", "spi", false, missing).verdict,
              Verdict::OK)
        << "a simulated driver needs no device";
    NodeFacts node{true, true, "root", 0600};
    c = checkDeviceNode("gpio device", "/dev/gpiochip0", "gpio", true, node);
    EXPECT_EQ(c.verdict, Verdict::FAIL);
    EXPECT_NE(c.detail.find("group root mode 0600"), std::string::npos) << c.detail;
    node.group = "gpio";
    EXPECT_EQ(checkDeviceNode("gpio device", "/dev/gpiochip0", "gpio", true, node).verdict,
              Verdict::FAIL)
        << "right group without group rw";
    node.mode = 0660;
    EXPECT_EQ(checkDeviceNode("gpio device", "/dev/gpiochip0", "gpio", true, node).verdict,
              Verdict::OK);
    node.isCharDevice = false;
    EXPECT_EQ(checkDeviceNode("gpio device", "/dev/gpiochip0", "gpio", true, node).verdict,
              Verdict::FAIL);
    EXPECT_EQ(gpioChipPath("gpiochip0"), "/dev/gpiochip0");
    EXPECT_EQ(gpioChipPath("/dev/gpiochip3"), "/dev/gpiochip3");
}

TEST(DoctorRoudi, NeededOnlyWithSharedMemory) {
    RoudiFacts f{false, "/etc/magcald/cyclonedds.xml", false};
    EXPECT_EQ(checkRoudi(f).verdict, Verdict::OK);
    f.sharedMemoryEnabled = true;
    const Check c = checkRoudi(f);
    EXPECT_EQ(c.verdict, Verdict::FAIL);
    EXPECT_NE(c.action.find("iox-roudi.service"), std::string::npos) << c.action;
    f.roudiRunning = true;
    EXPECT_EQ(checkRoudi(f).verdict, Verdict::OK);
}

TEST(DoctorDds, DomainRangeAndInterface) {
    EXPECT_EQ(checkDdsDomain(0).verdict, Verdict::OK);
    EXPECT_EQ(checkDdsDomain(230).verdict, Verdict::OK);
    EXPECT_EQ(checkDdsDomain(231).verdict, Verdict::FAIL);
    EXPECT_EQ(checkDdsDomain(-1).verdict, Verdict::FAIL);

    DdsFacts f;
    f.ddsConfigPath = "/etc/magcald/cyclonedds.xml";
    EXPECT_EQ(checkDdsInterface(f).verdict, Verdict::FAIL) << "unreadable configuration";
    f.ddsConfigReadable = true;
    f.interfaces = {{"lo", true, true, false}};
    EXPECT_EQ(checkDdsInterface(f).verdict, Verdict::WARN) << "only loopback";
    f.interfaces.push_back({"eth0", true, false, true});
    EXPECT_EQ(checkDdsInterface(f).verdict, Verdict::OK);
    f.pinnedInterface = "eth1";
    Check c = checkDdsInterface(f);
    EXPECT_EQ(c.verdict, Verdict::FAIL);
    EXPECT_NE(c.detail.find("no interface eth1"), std::string::npos) << c.detail;
    f.interfaces.push_back({"eth1", false, false, true});
    c = checkDdsInterface(f);
    EXPECT_EQ(c.verdict, Verdict::FAIL);
    EXPECT_NE(c.detail.find("down"), std::string::npos) << c.detail;
    f.interfaces.back().up = true;
    EXPECT_EQ(checkDdsInterface(f).verdict, Verdict::OK);
}

TEST(DoctorLimits, NeededOnlyWhenRealtimeIsConfigured) {
    DaemonConfig cfg = flightConfig();
    LimitFacts none{"magcald.service", 0, 64 * 1024};
    EXPECT_EQ(checkRtprio(cfg, none).verdict, Verdict::OK) << "sched_fifo off";
    EXPECT_EQ(checkMemlock(cfg, none).verdict, Verdict::OK) << "mlockall off";
    cfg.schedFifo = true;
    cfg.priority = 50;
    cfg.mlockall = true;
    EXPECT_EQ(checkRtprio(cfg, none).verdict, Verdict::FAIL);
    EXPECT_EQ(checkMemlock(cfg, none).verdict, Verdict::FAIL);
    const LimitFacts unit{"magcald.service", 60, std::nullopt};
    EXPECT_EQ(checkRtprio(cfg, unit).verdict, Verdict::OK);
    EXPECT_EQ(checkMemlock(cfg, unit).verdict, Verdict::OK);
    cfg.priority = 61;
    EXPECT_EQ(checkRtprio(cfg, unit).verdict, Verdict::FAIL) << "60 < 61";
}

TEST(DoctorModel, DaysOfValidityLeft) {
    ModelFacts f;
    f.error = "model 'wmm2025' not found: no wmm2025.wmm in /usr/share/magcal/wmm";
    Check c = checkModel(f, 2026.97);
    EXPECT_EQ(c.verdict, Verdict::FAIL);
    EXPECT_NE(c.detail.find("not found"), std::string::npos);
    f = ModelFacts{true, "", "wmm2025", 2030.0, "/usr/share/magcal/wmm"};
    c = checkModel(f, 2026.97);
    EXPECT_EQ(c.verdict, Verdict::OK);
    EXPECT_NE(c.detail.find("1107 days left"), std::string::npos) << c.detail;
    EXPECT_EQ(checkModel(f, 2029.7).verdict, Verdict::WARN) << "110 days left";
    EXPECT_EQ(checkModel(f, 2030.01).verdict, Verdict::FAIL) << "expired";
}

TEST(DoctorLeapTable, EndDateAndExtrapolation) {
    const double end = 1798761600.0;  // 2027-01-01T00:00:00Z
    Check c = checkLeapTable(end - 400 * 86400.0, end, true);
    EXPECT_EQ(c.verdict, Verdict::OK);
    EXPECT_NE(c.detail.find("2027-01-01"), std::string::npos) << c.detail;
    c = checkLeapTable(end - 11 * 86400.0, end, true);
    EXPECT_EQ(c.verdict, Verdict::WARN);
    EXPECT_NE(c.detail.find("11 days left"), std::string::npos) << c.detail;
    EXPECT_EQ(checkLeapTable(end + 86400.0, end, true).verdict, Verdict::WARN);
    EXPECT_EQ(checkLeapTable(end + 86400.0, end, false).verdict, Verdict::FAIL);
}

TEST(DoctorStateDir, ExistsOwnedAndPrivate) {
    StateDirFacts f;
    f.path = "/var/lib/magcald";
    EXPECT_EQ(checkStateDir("magcald", f).verdict, Verdict::FAIL);
    f.exists = true;
    EXPECT_EQ(checkStateDir("magcald", f).verdict, Verdict::FAIL) << "not a directory";
    f.isDirectory = true;
    f.owner = "root";
    f.mode = 0755;
    Check c = checkStateDir("magcald", f);
    EXPECT_EQ(c.verdict, Verdict::FAIL);
    EXPECT_NE(c.action.find("chown magcald:magcald /var/lib/magcald"), std::string::npos);
    f.owner = "magcald";
    EXPECT_EQ(checkStateDir("magcald", f).verdict, Verdict::WARN) << "world-readable";
    f.mode = 0750;
    EXPECT_EQ(checkStateDir("magcald", f).verdict, Verdict::OK);
}

TEST(DoctorSummary, AnyFailFails) {
    std::vector<Check> checks{{"a", Verdict::OK, "", ""}, {"b", Verdict::WARN, "", ""}};
    EXPECT_TRUE(allPassed(checks));
    checks.push_back({"c", Verdict::FAIL, "", ""});
    EXPECT_FALSE(allPassed(checks));
}

}  // namespace
}  // namespace magcal::cli::doctor
