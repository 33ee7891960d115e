/// @file cmd_doctor.cpp
/// @brief `magcal doctor`: checks a payload computer for magcald, one line per check with
/// ok/warn/fail and what to do. This file gathers the facts (users, device nodes, processes,
/// limits, files, the clock); the verdicts are doctor_checks.cpp, unit-tested with injected facts.

#include <grp.h>
#include <ifaddrs.h>
#include <net/if.h>
#include <pwd.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include <toml++/toml.h>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "command_registry.hpp"
#include "core/time.hpp"
#include "doctor_checks.hpp"
#include "field/model_catalogue.hpp"

#ifndef MAGCAL_DOCTOR_CONFIG_DIR
#error "MAGCAL_DOCTOR_CONFIG_DIR (the installed /etc/magcald) must be defined by CMakeLists.txt"
#endif

namespace {

namespace fs = std::filesystem;
namespace dr = magcal::cli::doctor;
using magcal::cli::ExitCode;

const std::vector<std::string> SERVICE_GROUPS{"spi", "gpio", "iceoryx"};

struct DoctorOptions {
    std::string config{MAGCAL_DOCTOR_CONFIG_DIR "/magcald.toml"};
    std::string ddsConfig{MAGCAL_DOCTOR_CONFIG_DIR "/cyclonedds.xml"};
    std::string user{"magcald"};
};

std::optional<std::string> readText(const std::string& path) {
    std::ifstream in(path);
    if (!in) {
        return std::nullopt;
    }
    std::ostringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

// The keys of DaemonConfig from magcald.toml; missing keys keep magcald's defaults.
magcal::Result<dr::DaemonConfig> readDaemonConfig(const std::string& path) {
    dr::DaemonConfig cfg;
    cfg.path = path;
    const auto text = readText(path);
    if (!text) {
        return magcal::fail(magcal::ErrorCode::NOT_FOUND, "cannot read " + path);
    }
    toml::table root;
    try {
        root = toml::parse(*text, path);
    } catch (const toml::parse_error& e) {
        return magcal::fail(magcal::ErrorCode::CORRUPT,
                            path + ":" + std::to_string(e.source().begin.line) +
                                ": TOML syntax error: " + std::string(e.description()));
    }
    cfg.driver = root["sensor"]["driver"].value_or(cfg.driver);
    cfg.spiDevice = root["sensor"]["spi_device"].value_or(cfg.spiDevice);
    cfg.drdyChip = root["sensor"]["drdy_chip"].value_or(cfg.drdyChip);
    cfg.domain = root["dds"]["domain"].value_or(cfg.domain);
    cfg.schedFifo = root["realtime"]["sched_fifo"].value_or(cfg.schedFifo);
    cfg.priority = root["realtime"]["priority"].value_or(cfg.priority);
    cfg.mlockall = root["realtime"]["mlockall"].value_or(cfg.mlockall);
    cfg.stateDir = root["state"]["dir"].value_or(cfg.stateDir);
    cfg.fieldModel = root["field"]["model"].value_or(cfg.fieldModel);
    cfg.allowLeapExtrapolation =
        root["frames"]["allow_leap_table_extrapolation"].value_or(cfg.allowLeapExtrapolation);
    return cfg;
}

std::string groupName(gid_t gid) {
    const group* g = getgrgid(gid);
    return g != nullptr ? std::string(g->gr_name) : std::to_string(gid);
}

std::string userName(uid_t uid) {
    const passwd* p = getpwuid(uid);
    return p != nullptr ? std::string(p->pw_name) : std::to_string(uid);
}

dr::AccountFacts accountFacts(const std::string& user) {
    dr::AccountFacts f;
    const passwd* pw = getpwnam(user.c_str());
    f.userExists = pw != nullptr;
    std::vector<gid_t> gids(64);
    int n = static_cast<int>(gids.size());
    if (pw != nullptr) {
        if (getgrouplist(user.c_str(), pw->pw_gid, gids.data(), &n) < 0) {
            gids.resize(static_cast<std::size_t>(n));
            getgrouplist(user.c_str(), pw->pw_gid, gids.data(), &n);
        }
        gids.resize(static_cast<std::size_t>(std::max(n, 0)));
    } else {
        gids.clear();
    }
    for (const auto& name : SERVICE_GROUPS) {
        const group* g = getgrnam(name.c_str());
        if (g == nullptr) {
            continue;
        }
        f.existingGroups.push_back(name);
        if (std::find(gids.begin(), gids.end(), g->gr_gid) != gids.end()) {
            f.memberOf.push_back(name);
        }
    }
    return f;
}

dr::NodeFacts nodeFacts(const std::string& path) {
    dr::NodeFacts f;
    struct stat st {};
    if (stat(path.c_str(), &st) != 0) {
        return f;
    }
    f.exists = true;
    f.isCharDevice = S_ISCHR(st.st_mode);
    f.group = groupName(st.st_gid);
    f.mode = static_cast<std::uint32_t>(st.st_mode & 07777);
    return f;
}

// Processes named `comm` (from /proc/PID/comm): their pids.
std::vector<std::string> processesNamed(const std::string& comm) {
    std::vector<std::string> pids;
    std::error_code ec;
    for (const auto& e : fs::directory_iterator("/proc", ec)) {
        const std::string pid = e.path().filename().string();
        if (pid.empty() || pid.find_first_not_of("0123456789") != std::string::npos) {
            continue;
        }
        auto text = readText(e.path() / "comm");
        if (text && text->substr(0, text->find('\n')) == comm) {
            pids.push_back(pid);
        }
    }
    return pids;
}

dr::RoudiFacts roudiFacts(const std::string& ddsConfig, const std::string& xml) {
    dr::RoudiFacts f;
    f.ddsConfigPath = ddsConfig;
    static const std::regex shm(R"(<SharedMemory>\s*<Enable>\s*true\s*</Enable>)",
                                std::regex::icase);
    f.sharedMemoryEnabled = std::regex_search(xml, shm);
    f.roudiRunning = !processesNamed("iox-roudi").empty();
    return f;
}

dr::DdsFacts ddsFacts(const std::string& ddsConfig, const std::optional<std::string>& xml) {
    dr::DdsFacts f;
    f.ddsConfigPath = ddsConfig;
    f.ddsConfigReadable = xml.has_value();
    if (xml) {
        static const std::regex pinned(R"re(<NetworkInterface\b[^>]*\b(name|address)="([^"]+)")re");
        std::smatch m;
        if (std::regex_search(*xml, m, pinned)) {
            f.pinnedInterface = m[2].str();
        }
    }
    ifaddrs* list = nullptr;
    if (getifaddrs(&list) == 0) {
        for (const ifaddrs* a = list; a != nullptr; a = a->ifa_next) {
            const std::string name = a->ifa_name != nullptr ? a->ifa_name : "";
            auto it = std::find_if(f.interfaces.begin(), f.interfaces.end(),
                                   [&name](const dr::InterfaceFacts& i) { return i.name == name; });
            if (it == f.interfaces.end()) {
                f.interfaces.push_back({name, (a->ifa_flags & IFF_UP) != 0,
                                        (a->ifa_flags & IFF_LOOPBACK) != 0,
                                        (a->ifa_flags & IFF_MULTICAST) != 0});
            }
        }
        freeifaddrs(list);
    }
    return f;
}

std::optional<std::uint64_t> parseLimit(const std::string& text) {
    if (text.empty() || text == "infinity" || text == "unlimited") {
        return std::nullopt;
    }
    return std::strtoull(text.c_str(), nullptr, 10);
}

// The limits magcald runs with: a running magcald's, else the unit's (systemctl show), else
// this process's (which are the shell's, not the service's: said in `source`).
dr::LimitFacts limitFacts() {
    dr::LimitFacts f;
    const auto pids = processesNamed("magcald");
    if (!pids.empty()) {
        if (auto text = readText("/proc/" + pids.front() + "/limits")) {
            std::istringstream in(*text);
            std::string line;
            while (std::getline(in, line)) {
                std::istringstream words(line.substr(std::min<std::size_t>(26, line.size())));
                std::string soft;
                words >> soft;
                if (line.rfind("Max realtime priority", 0) == 0) {
                    f.rtprio = parseLimit(soft);
                } else if (line.rfind("Max locked memory", 0) == 0) {
                    f.memlock_B = parseLimit(soft);
                }
            }
            f.source = "running magcald pid " + pids.front();
            return f;
        }
    }
    std::unique_ptr<FILE, int (*)(FILE*)> p(
        popen("systemctl show magcald.service -p LimitRTPRIOSoft -p LimitMEMLOCKSoft 2>/dev/null",
              "r"),
        pclose);
    if (p) {
        char buf[256];
        bool any = false;
        while (std::fgets(buf, sizeof buf, p.get()) != nullptr) {
            std::string line(buf);
            line = line.substr(0, line.find('\n'));
            const auto eq = line.find('=');
            if (eq == std::string::npos) {
                continue;
            }
            const std::string key = line.substr(0, eq);
            const std::string value = line.substr(eq + 1);
            if (key == "LimitRTPRIOSoft") {
                f.rtprio = parseLimit(value);
                any = true;
            } else if (key == "LimitMEMLOCKSoft") {
                f.memlock_B = parseLimit(value);
                any = true;
            }
        }
        if (any) {
            f.source = "magcald.service";
            return f;
        }
    }
    rlimit r{};
    getrlimit(RLIMIT_RTPRIO, &r);
    f.rtprio =
        r.rlim_cur == RLIM_INFINITY ? std::nullopt : std::optional<std::uint64_t>(r.rlim_cur);
    getrlimit(RLIMIT_MEMLOCK, &r);
    f.memlock_B =
        r.rlim_cur == RLIM_INFINITY ? std::nullopt : std::optional<std::uint64_t>(r.rlim_cur);
    f.source = "this shell, not the service: no systemd";
    return f;
}

dr::ModelFacts modelFacts(const dr::DaemonConfig& cfg, double now_year) {
    namespace field = magcal::field;
    dr::ModelFacts f;
    std::string name = cfg.fieldModel;
    if (name == "auto") {
        auto chosen = field::autoModelName(now_year);
        if (!chosen) {
            f.error = chosen.error().message;
            return f;
        }
        name = std::string(*chosen);
    }
    const auto dirs = field::modelSearchPath({}, field::SearchEnvironment::from(std::getenv),
                                             field::runningFromBuildTree());
    auto dir = field::findModelDir(name, dirs);
    if (!dir) {
        f.error = dir.error().message;
        return f;
    }
    auto model = field::loadModel(name, dirs);
    if (!model) {
        f.error = model.error().message;
        return f;
    }
    f.loaded = true;
    f.name = name;
    f.dir = dir->string();
    f.maxTime_year = model->info().maxTime_year;
    return f;
}

dr::StateDirFacts stateDirFacts(const std::string& path) {
    dr::StateDirFacts f;
    f.path = path;
    struct stat st {};
    if (stat(path.c_str(), &st) != 0) {
        return f;
    }
    f.exists = true;
    f.isDirectory = S_ISDIR(st.st_mode);
    f.owner = userName(st.st_uid);
    f.mode = static_cast<std::uint32_t>(st.st_mode & 07777);
    return f;
}

ExitCode runDoctor(const DoctorOptions& o) {
    auto cfg = readDaemonConfig(o.config);
    if (!cfg) {
        std::fprintf(stderr, "magcal doctor: %s (--config FILE)\n", cfg.error().message.c_str());
        return magcal::cli::EXIT_BAD_INPUT;
    }
    const double now_unix_s =
        std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
    const double now_year = magcal::time::decimalYear(now_unix_s).value_or(0.0);
    const bool flight = dr::isFlightDriver(cfg->driver);
    const auto xml = readText(o.ddsConfig);

    std::vector<dr::Check> checks;
    checks.push_back(dr::checkDataSource(*cfg));
    checks.push_back(dr::checkAccounts(o.user, SERVICE_GROUPS, accountFacts(o.user)));
    checks.push_back(dr::checkDeviceNode("spi device", cfg->spiDevice, "spi", flight,
                                         nodeFacts(cfg->spiDevice)));
    const std::string chip = dr::gpioChipPath(cfg->drdyChip);
    checks.push_back(dr::checkDeviceNode("gpio device", chip, "gpio", flight, nodeFacts(chip)));
    checks.push_back(dr::checkRoudi(roudiFacts(o.ddsConfig, xml.value_or(""))));
    checks.push_back(dr::checkDdsDomain(cfg->domain));
    checks.push_back(dr::checkDdsInterface(ddsFacts(o.ddsConfig, xml)));
    const auto limits = limitFacts();
    checks.push_back(dr::checkRtprio(*cfg, limits));
    checks.push_back(dr::checkMemlock(*cfg, limits));
    checks.push_back(dr::checkModel(modelFacts(*cfg, now_year), now_year));
    checks.push_back(dr::checkLeapTable(now_unix_s, magcal::time::leapTableEnd_unix_s(),
                                        cfg->allowLeapExtrapolation));
    checks.push_back(dr::checkStateDir(
        o.user, stateDirFacts(cfg->stateDir.empty() ? "/var/lib/magcald" : cfg->stateDir)));
    for (const auto& c : checks) {
        std::printf("%s\n", dr::formatLine(c).c_str());
    }
    return dr::allPassed(checks) ? magcal::cli::EXIT_OK : magcal::cli::EXIT_BAD_INPUT;
}

void setupDoctor(CLI::App& sub, ExitCode& exitCode) {
    auto opts = std::make_shared<DoctorOptions>();
    sub.footer(
        "Checks this computer for magcald, one line per check: ok, warn (works; act before it "
        "matters) or fail (magcald will not run correctly), with what to do after '->'.\n"
        "Checks: the data source of the configuration (flight or simulated); the user and its "
        "groups spi, gpio, iceoryx; the SPI and GPIO device nodes of the configuration and their "
        "group and mode; RouDi (when the DDS configuration enables shared memory); the DDS "
        "domain and network interface; RLIMIT_RTPRIO and RLIMIT_MEMLOCK of magcald (a running "
        "magcald's, else the unit's); the field model's validity left at today's date; the "
        "leap-second table's end date; the state directory.\n"
        "Exit status: 0 when no check failed, 1 when one did or the configuration cannot be "
        "read, 2 usage.");
    sub.add_option("--config", opts->config, "magcald configuration to check")
        ->capture_default_str();
    sub.add_option("--dds-config", opts->ddsConfig,
                   "Cyclone DDS XML of the service (its CYCLONEDDS_URI)")
        ->capture_default_str();
    sub.add_option("--user", opts->user, "service user")->capture_default_str();
    sub.callback([opts, &exitCode] { exitCode = runDoctor(*opts); });
}

const bool registered = magcal::cli::registerCommand(
    {"doctor", "Check this payload computer for magcald (users, devices, limits, model, state)",
     &setupDoctor});

}  // namespace
