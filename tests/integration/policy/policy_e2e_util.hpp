#pragma once
/// @file policy_e2e_util.hpp
/// @brief Helpers of the online-policy acceptance tests: magcald in simulation as a child
/// process, `magcal command` as a separate process, and a DDS observer (this test process)
/// that follows magcal/status, magcal/params and the per-sample topics.

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "child_process.hpp"
#include "dds/participant.hpp"
#include "dds/reader.hpp"
#include "dds/topics.hpp"

extern char** environ;

namespace magcal::policy_e2e {

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

inline fs::path tempDir(const std::string& name) {
    const fs::path p = fs::path(MAGCAL_BINARY_DIR) / "test-tmp" / "policy-e2e" / name;
    fs::remove_all(p);
    fs::create_directories(p);
    return p;
}

/// Domain ids of these tests: 212..229, pid-derived so parallel runs do not meet. Others: the
/// daemon e2e tests 20..119, the daemon process tests 120..149, the DDS integration tests
/// 150..199, bench-magcald.sh 211; `magcal --domain` accepts 0..230.
inline std::uint32_t domainFor(int k) {
    return 212U + static_cast<std::uint32_t>((::getpid() * 7 + k) % 18);
}

using test::Proc;
using test::Reaper;
using test::running;
using test::slurp;
using test::spawn;
using test::stop;
using test::waitFor;

struct CliResult {
    int code{-1};
    std::string out;
    std::string err;
};

/// `magcal ARGS...` as a separate process, bounded in time.
inline CliResult runCli(const fs::path& dir, const std::vector<std::string>& args,
                        std::chrono::milliseconds bound = 60s) {
    static int n = 0;
    const std::string tag = "cli-" + std::to_string(++n);
    Proc p = spawn(MAGCAL_CLI_PATH, args, dir, tag);
    CliResult r;
    r.code = waitFor(p, bound);
    r.out = slurp(p.out);
    r.err = slurp(p.err);
    std::string line = "magcal";
    for (const auto& a : args) {
        line += " " + a;
    }
    std::fprintf(stderr, "[cli] %s -> %d\n%s%s", line.c_str(), r.code, r.out.c_str(),
                 r.err.c_str());
    return r;
}

using test::loopbackXml;

/// A file with loopbackXml(), as a Cyclone config URI (for `magcal --dds-config`).
inline std::string loopbackUri() {
    const fs::path p = fs::path(MAGCAL_BINARY_DIR) / "test-tmp" / "policy-e2e" / "lo.xml";
    if (!fs::exists(p)) {
        fs::create_directories(p.parent_path());
        std::ofstream(p) << loopbackXml();
    }
    return "file://" + p.string();
}

/// Write the daemon's TOML: domain, fast status, loopback transport, plus `extra` keys.
inline fs::path writeConfig(const fs::path& dir, std::uint32_t domain, const std::string& extra,
                            const std::string& ddsConfig = "") {
    const fs::path xml = dir / "cyclonedds.xml";
    std::ofstream(xml) << loopbackXml();
    const std::string cfgText = ddsConfig.empty() ? "file://" + xml.string() : ddsConfig;
    const fs::path p = dir / "magcald.toml";
    std::ofstream(p) << "[dds]\ndomain = " << domain << "\nstatus_rate_hz = 20.0\nconfig_file = \""
                     << cfgText << "\"\n[state]\ncheckpoint_s = 1.0\n"
                     << extra;
    return p;
}

inline std::string dumpSet(const magcal_ParamSet& s) {
    std::ostringstream o;
    o.precision(10);
    o << "M=";
    for (int i = 0; i < 9; ++i) {
        o << s.matrix[i] << (i < 8 ? "," : "");
    }
    o << ";o=" << s.offset_S_nT[0] << "," << s.offset_S_nT[1] << "," << s.offset_S_nT[2];
    return o.str();
}

inline double maxDiff(const magcal_ParamSet& a, const magcal_ParamSet& b) {
    double d = 0.0;
    for (int i = 0; i < 9; ++i) {
        d = std::max(d, std::fabs(a.matrix[i] - b.matrix[i]));
    }
    for (int i = 0; i < 3; ++i) {
        d = std::max(d, std::fabs(a.offset_S_nT[i] - b.offset_S_nT[i]) * 1e-3);  // µT vs gain
    }
    return d;
}

/// One calibrated sample as the observer keeps it.
struct CalSample {
    std::uint64_t seq;
    std::int64_t t_ns;
    double residual_nT;
    std::uint64_t version;
    std::uint32_t flags;
    bool accepted;
};

/// This process as a DDS subscriber of the daemon's outputs. poll() takes everything new.
class Observer {
public:
    explicit Observer(std::uint32_t domain, bool samples, const std::string& ddsConfig = "") {
        magcal::dds::ParticipantOptions po;
        po.domainId = domain;
        po.config = ddsConfig.empty() ? loopbackXml() : ddsConfig;
        po.shm = magcal::dds::ShmMode::OFF;
        auto pp = magcal::dds::Participant::create(po);
        if (!pp) {
            ADD_FAILURE() << pp.error().message;
            return;
        }
        m_pp.emplace(std::move(*pp));
        const bool made = make(m_status) && make(m_params) &&
                          (!samples || (make(m_cal) && make(m_raw) && make(m_orbit)));
        if (!made) {
            m_pp.reset();
        }
    }
    bool ok() const { return m_pp.has_value(); }

    void poll() {
        if (!m_pp) {
            return;
        }
        m_status->take([&](const magcal_Status& s, const dds_sample_info_t& i) {
            if (i.valid_data) {
                status = s;
                ++statusCount;
            }
        });
        m_params->take([&](const magcal_CalibrationParams& p, const dds_sample_info_t& i) {
            if (i.valid_data) {
                params = p;
                paramsHistory.push_back(p);
            }
        });
        if (m_cal) {
            for (int k = 0; k < 64; ++k) {
                const int n = m_cal->take(
                    [&](const magcal_MagCalibrated& c, const dds_sample_info_t& i) {
                        if (i.valid_data) {
                            cal.push_back({c.seq, c.sample_time_unix_ns, c.residual_nT,
                                           c.param_version, c.quality_flags,
                                           c.reject_reason == magcal_REJECT_NONE});
                        }
                    },
                    64);
                const int m = m_raw->take(
                    [&](const magcal_MagRaw& r, const dds_sample_info_t& i) {
                        if (i.valid_data) {
                            raw[r.seq] = {r.field_S_nT[0], r.field_S_nT[1], r.field_S_nT[2]};
                            rawTime[r.seq] = r.sample_time_unix_ns;
                        }
                    },
                    64);
                const int q = m_orbit->take(
                    [&](const magcal_OrbitState& o, const dds_sample_info_t& i) {
                        if (i.valid_data && o.valid && o.frame == magcal_FRAME_GCRS) {
                            orbit[o.epoch_unix_ns] = {o.pos_m[0], o.pos_m[1], o.pos_m[2]};
                        }
                    },
                    64);
                if (n < 64 && m < 64 && q < 64) {
                    break;
                }
            }
        }
    }

    /// Poll until `pred()` holds or `bound` passes (or the daemon died); returns pred().
    bool waitUntil(const std::function<bool()>& pred, std::chrono::milliseconds bound,
                   Proc* daemon = nullptr) {
        const auto end = Clock::now() + bound;
        while (Clock::now() < end) {
            poll();
            if (pred()) {
                return true;
            }
            if (daemon != nullptr && !running(*daemon)) {
                ADD_FAILURE() << "magcald exited with " << daemon->status << ":\n"
                              << slurp(daemon->err);
                return false;
            }
            if (m_cal) {
                (void)m_cal->waitForData(5ms);
            } else {
                std::this_thread::sleep_for(10ms);
            }
        }
        poll();
        return pred();
    }

    std::optional<magcal_Status> status;
    int statusCount{0};
    std::optional<magcal_CalibrationParams> params;
    std::vector<magcal_CalibrationParams> paramsHistory;
    std::vector<CalSample> cal;
    std::map<std::uint64_t, std::array<double, 3>> raw;
    std::map<std::uint64_t, std::int64_t> rawTime;
    std::map<std::int64_t, std::array<double, 3>> orbit;

private:
    template <typename T>
    bool make(std::optional<magcal::dds::Reader<T>>& slot) {
        auto r = magcal::dds::Reader<T>::create(*m_pp);
        if (!r) {
            ADD_FAILURE() << r.error().message;
            return false;
        }
        slot.emplace(std::move(*r));
        return true;
    }

    std::optional<magcal::dds::Participant> m_pp;
    std::optional<magcal::dds::Reader<magcal_Status>> m_status;
    std::optional<magcal::dds::Reader<magcal_CalibrationParams>> m_params;
    std::optional<magcal::dds::Reader<magcal_MagCalibrated>> m_cal;
    std::optional<magcal::dds::Reader<magcal_MagRaw>> m_raw;
    std::optional<magcal::dds::Reader<magcal_OrbitState>> m_orbit;
};

/// Mean |residual| of the accepted calibrated samples that satisfy `keep`.
inline std::pair<double, std::size_t> meanAbs(const std::vector<CalSample>& s,
                                              const std::function<bool(const CalSample&)>& keep) {
    double sum = 0.0;
    std::size_t n = 0;
    for (const auto& c : s) {
        if (c.accepted && keep(c)) {
            sum += std::fabs(c.residual_nT);
            ++n;
        }
    }
    return {n == 0 ? std::nan("") : sum / static_cast<double>(n), n};
}

/// A `"key": number` value from a one-line JSON ack (the CLI's --json output).
inline std::optional<double> jsonNumber(const std::string& text, const std::string& key) {
    const auto pos = text.find("\"" + key + "\":");
    if (pos == std::string::npos) {
        return std::nullopt;
    }
    try {
        return std::stod(text.substr(pos + key.size() + 3));
    } catch (...) {
        return std::nullopt;
    }
}

}  // namespace magcal::policy_e2e
