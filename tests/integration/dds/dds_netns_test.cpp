/// @file dds_netns_test.cpp
/// @brief Two "hosts": two network namespaces joined by a veth pair. A publisher of
/// magcal/calibrated in one and a subscriber in the other; the subscriber receives the samples
/// over real (virtual) Ethernet, not loopback. Needs root (ip netns) and an environment where
/// namespaces and a veth pair can be made; skips, naming the failing command and its output,
/// otherwise (a chroot: "mount --make-rslave /" fails).

#include <fcntl.h>
#include <sched.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <thread>
#include <utility>

#include "dds/reader.hpp"
#include "dds/writer.hpp"
#include "dds_test_util.hpp"

namespace magcal::dds {
namespace {

using namespace std::chrono_literals;
using test::Child;

#define CHILD_CHECK(cond, code)                                                 \
    do {                                                                        \
        if (!(cond)) {                                                          \
            std::fprintf(stderr, "child check failed (%d): %s\n", code, #cond); \
            return code;                                                        \
        }                                                                       \
    } while (0)

bool sh(const std::string& cmd) {
    return std::system((cmd + " 2>&1").c_str()) == 0;
}

/// Runs `cmd` in a shell; true on exit 0. `output` receives its stdout and stderr.
bool run(const std::string& cmd, std::string& output) {
    output.clear();
    std::FILE* p = ::popen((cmd + " 2>&1").c_str(), "r");
    if (p == nullptr) {
        output = "popen failed";
        return false;
    }
    char buf[512];
    std::size_t n = 0;
    while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) {
        output.append(buf, n);
    }
    while (!output.empty() && (output.back() == '\n' || output.back() == '\r')) {
        output.pop_back();
    }
    return ::pclose(p) == 0;
}

/// Two namespaces and a veth pair, removed on destruction (deleting a namespace deletes its
/// end of the veth, and with it the pair). Creation stops at the first failing command, which
/// is kept with its output: whether the environment can make namespaces at all is only known
/// by trying (a chroot, a container without CAP_SYS_ADMIN or a kernel without veth cannot).
class TwoHosts {
public:
    /// Which part of the set-up failed.
    enum class Failure { NONE, NAMESPACES, VETH, CONFIGURE };

    TwoHosts() {
        const std::string id = std::to_string(::getpid() % 100000);
        nsA = "magcal-dds-a-" + id;
        nsB = "magcal-dds-b-" + id;
        ifA = "mda" + id;
        ifB = "mdb" + id;
        const std::pair<Failure, std::string> steps[] = {
            {Failure::NAMESPACES, "ip netns add " + nsA},
            {Failure::NAMESPACES, "ip netns add " + nsB},
            {Failure::VETH, "ip link add " + ifA + " type veth peer name " + ifB},
            {Failure::CONFIGURE, "ip link set " + ifA + " netns " + nsA},
            {Failure::CONFIGURE, "ip link set " + ifB + " netns " + nsB},
            {Failure::CONFIGURE, "ip -n " + nsA + " addr add " + ipA + "/24 dev " + ifA},
            {Failure::CONFIGURE, "ip -n " + nsB + " addr add " + ipB + "/24 dev " + ifB},
            {Failure::CONFIGURE, "ip -n " + nsA + " link set " + ifA + " up"},
            {Failure::CONFIGURE, "ip -n " + nsB + " link set " + ifB + " up"},
            {Failure::CONFIGURE, "ip -n " + nsA + " link set lo up"},
            {Failure::CONFIGURE, "ip -n " + nsB + " link set lo up"},
        };
        for (const auto& [failure, cmd] : steps) {
            std::string out;
            if (!run(cmd, out)) {
                m_failure = failure;
                m_why = "'" + cmd + "' failed: " + (out.empty() ? "(no output)" : out);
                return;
            }
        }
    }
    ~TwoHosts() {
        (void)sh("ip netns del " + nsA + " >/dev/null");
        (void)sh("ip netns del " + nsB + " >/dev/null");
        (void)sh("ip link del " + ifA + " >/dev/null");  // if it never reached a namespace
    }
    TwoHosts(const TwoHosts&) = delete;
    TwoHosts& operator=(const TwoHosts&) = delete;
    [[nodiscard]] bool ok() const noexcept { return m_failure == Failure::NONE; }
    [[nodiscard]] Failure failure() const noexcept { return m_failure; }
    [[nodiscard]] const std::string& why() const noexcept { return m_why; }

    std::string nsA, nsB, ifA, ifB;
    const std::string ipA{"10.231.0.1"};
    const std::string ipB{"10.231.0.2"};

private:
    Failure m_failure{Failure::NONE};
    std::string m_why;
};

bool enterNetns(const std::string& name) {
    const int fd = ::open(("/var/run/netns/" + name).c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) {
        return false;
    }
    const bool ok = ::setns(fd, CLONE_NEWNET) == 0;
    ::close(fd);
    return ok;
}

constexpr int SAMPLES = 100;

TEST(DdsTwoHosts, SubscriberInOtherNamespaceReceivesCalibratedSamples) {
    if (::geteuid() != 0) {
        GTEST_SKIP() << "needs root to create network namespaces (ip netns); run as root";
    }
    if (!sh("command -v ip >/dev/null")) {
        GTEST_SKIP() << "iproute2 'ip' not found";
    }
    TwoHosts hosts;
    // The environment cannot provide two hosts (no namespaces, no veth): say why and skip.
    // Once both exist, a failure to configure them is a real failure.
    if (hosts.failure() == TwoHosts::Failure::NAMESPACES) {
        GTEST_SKIP() << "network namespaces cannot be created here: " << hosts.why();
    }
    if (hosts.failure() == TwoHosts::Failure::VETH) {
        GTEST_SKIP() << "a veth pair cannot be created here: " << hosts.why();
    }
    ASSERT_TRUE(hosts.ok()) << "could not configure namespaces " << hosts.nsA << "/" << hosts.nsB
                            << ": " << hosts.why();
    const std::uint32_t domain = test::DOMAIN_BASE + 30;

    Child subscriber([&] {
        CHILD_CHECK(enterNetns(hosts.nsB), 10);
        auto o = test::loopbackOptions(domain);
        o.config = test::loopbackConfig(hosts.ifB.c_str(), hosts.ipA.c_str());
        auto pp = Participant::create(o);
        CHILD_CHECK(pp, 11);
        auto r = Reader<magcal_MagCalibrated>::create(*pp);
        CHILD_CHECK(r, 12);
        CHILD_CHECK(r->waitForWriters(1, 8000ms), 13);
        int got = 0;
        unsigned long long lastSeq = 0;
        const auto deadline = std::chrono::steady_clock::now() + 5s;
        while (lastSeq < SAMPLES && std::chrono::steady_clock::now() < deadline) {
            (void)r->waitForData(100ms);
            got += r->take([&](const magcal_MagCalibrated& s, const dds_sample_info_t&) {
                if (s.residual_nT == 0.5 * static_cast<double>(s.seq)) {
                    lastSeq = s.seq;
                }
            });
        }
        std::fprintf(stderr, "subscriber in %s: %d of %d samples, last seq %llu\n",
                     hosts.nsB.c_str(), got, SAMPLES, lastSeq);
        CHILD_CHECK(got >= SAMPLES * 95 / 100, 14);
        CHILD_CHECK(lastSeq == SAMPLES, 15);
        return 0;
    });
    Child publisher([&] {
        CHILD_CHECK(enterNetns(hosts.nsA), 20);
        auto o = test::loopbackOptions(domain);
        o.config = test::loopbackConfig(hosts.ifA.c_str(), hosts.ipB.c_str());
        auto pp = Participant::create(o);
        CHILD_CHECK(pp, 21);
        auto w = Writer<magcal_MagCalibrated>::create(*pp);
        CHILD_CHECK(w, 22);
        CHILD_CHECK(w->waitForReaders(1, 8000ms), 23);
        std::this_thread::sleep_for(300ms);  // the reader must also know the writer (best effort)
        for (int i = 1; i <= SAMPLES; ++i) {
            CHILD_CHECK(w->publish([&](magcal_MagCalibrated& s) {
                             s.seq = static_cast<unsigned long long>(i);
                             s.residual_nT = 0.5 * i;
                         }).ok(),
                        24);
            std::this_thread::sleep_for(5ms);
        }
        std::this_thread::sleep_for(300ms);
        return 0;
    });
    EXPECT_EQ(subscriber.wait(15s), 0);
    EXPECT_EQ(publisher.wait(15s), 0);
}

}  // namespace
}  // namespace magcal::dds
