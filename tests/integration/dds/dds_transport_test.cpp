/// @file dds_transport_test.cpp
/// @brief Transient-local late joiners, the shared-memory path with RouDi, and the network path
/// (and the non-blocking fallback) without it. Every DDS user here is a forked child: RouDi
/// SIGTERMs its clients when it stops, and each child needs a fresh iceoryx runtime.

#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <map>
#include <string>
#include <thread>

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

magcal_CalibrationParams params(unsigned sensor, unsigned long long version) {
    magcal_CalibrationParams p{};
    p.sensor_id = sensor;
    p.version = version;
    p.origin = magcal_ORIGIN_LEARNED;
    p.param_set.model = magcal_MODEL_DIAG;
    p.param_set.matrix[0] = p.param_set.matrix[4] = p.param_set.matrix[8] =
        1.0 + 0.01 * static_cast<double>(version);
    return p;
}

/// Writer side: 3 versions for each of 2 sensors, rapid-fire, then status; stays up `lifetime`
/// (transient-local history lives in the writer).
int publishParamsAndStay(std::uint32_t domain, ShmMode shm, std::chrono::milliseconds lifetime) {
    auto pp = Participant::create(test::loopbackOptions(domain, shm));
    CHILD_CHECK(pp, 10);
    auto w = Writer<magcal_CalibrationParams>::create(*pp);
    CHILD_CHECK(w, 11);
    CHILD_CHECK(!w->shmAvailable(), 12);  // params must stay off SHM (platform-notes §0.2)
    auto ws = Writer<magcal_Status>::create(*pp);
    CHILD_CHECK(ws, 13);
    CHILD_CHECK(!ws->shmAvailable(), 14);
    for (unsigned long long v = 1; v <= 3; ++v) {
        for (unsigned s = 1; s <= 2; ++s) {
            CHILD_CHECK(w->write(params(s, v * 10 + s)).ok(), 15);
        }
    }
    magcal_Status st{};
    st.sensor_id = 1;
    st.active_param_version = 31;
    st.health = magcal_HEALTH_OK;
    CHILD_CHECK(ws->write(st).ok(), 16);
    std::this_thread::sleep_for(lifetime);
    return 0;
}

/// Late reader: must get the newest version of both keys and the status.
int lateJoinerGetsCurrent(std::uint32_t domain, ShmMode shm) {
    auto pp = Participant::create(test::loopbackOptions(domain, shm));
    CHILD_CHECK(pp, 20);
    auto r = Reader<magcal_CalibrationParams>::create(*pp);
    CHILD_CHECK(r, 21);
    auto rs = Reader<magcal_Status>::create(*pp);
    CHILD_CHECK(rs, 22);
    CHILD_CHECK(r->waitForWriters(1, 5000ms), 23);
    std::map<unsigned, unsigned long long> newest;
    unsigned long long statusVersion = 0;
    const auto deadline = std::chrono::steady_clock::now() + 5s;
    while ((newest.size() < 2 || statusVersion == 0) &&
           std::chrono::steady_clock::now() < deadline) {
        (void)r->waitForData(100ms);
        r->take([&](const magcal_CalibrationParams& p, const dds_sample_info_t&) {
            newest[p.sensor_id] = std::max<unsigned long long>(newest[p.sensor_id], p.version);
        });
        rs->take([&](const magcal_Status& s, const dds_sample_info_t&) {
            statusVersion = s.active_param_version;
        });
    }
    std::fprintf(stderr, "late joiner: sensor1 v%llu sensor2 v%llu status v%llu\n", newest[1],
                 newest[2], statusVersion);
    CHILD_CHECK(newest[1] == 31, 24);
    CHILD_CHECK(newest[2] == 32, 25);
    CHILD_CHECK(statusVersion == 31, 26);
    return 0;
}

void runLateJoiner(std::uint32_t domain, ShmMode shm) {
    Child writer([&] { return publishParamsAndStay(domain, shm, 4000ms); });
    std::this_thread::sleep_for(1500ms);  // writes done long before the reader exists
    Child reader([&] { return lateJoinerGetsCurrent(domain, shm); });
    EXPECT_EQ(reader.wait(10s), 0);
    EXPECT_EQ(writer.wait(10s), 0);
}

TEST(DdsDurability, LateJoinerGetsCurrentParamsAndStatusOverNetwork) {
    runLateJoiner(test::DOMAIN_BASE + 10, ShmMode::OFF);
}

/// The verified bug (cyclonedds#1584): over iceoryx a TL late joiner got nothing. Our QoS keeps
/// params off SHM, so with RouDi up and SHM on the late joiner still gets everything.
TEST(DdsDurability, LateJoinerGetsCurrentParamsWithShmEnabled) {
    test::RoudiGuard roudi;
    if (!roudi.available()) {
        GTEST_SKIP() << "iox-roudi could not be started (is iceoryx installed?)";
    }
    runLateJoiner(test::DOMAIN_BASE + 11, ShmMode::REQUIRED);
}

/// SHM stream: loans on raw/calibrated, delivery through iceoryx, params/status/commands off.
int shmStreamChild(std::uint32_t domain) {
    auto pp = Participant::create(test::loopbackOptions(domain, ShmMode::REQUIRED));
    CHILD_CHECK(pp, 30);
    CHILD_CHECK(pp->shmEnabled(), 31);
    auto w = Writer<magcal_MagCalibrated>::create(*pp);
    CHILD_CHECK(w, 32);
    auto r = Reader<magcal_MagCalibrated>::create(*pp);
    CHILD_CHECK(r, 33);
    CHILD_CHECK(w->shmAvailable(), 34);
    CHILD_CHECK(w->loanAvailable(), 35);
    CHILD_CHECK(r->shmAvailable(), 36);
    auto wr = Writer<magcal_MagRaw>::create(*pp);
    CHILD_CHECK(wr && wr->loanAvailable(), 37);
    auto wp = Writer<magcal_CalibrationParams>::create(*pp);
    CHILD_CHECK(wp && !wp->shmAvailable(), 38);
    auto wc = Writer<magcal_Command>::create(*pp);
    CHILD_CHECK(wc && !wc->shmAvailable(), 39);
    auto wa = Writer<magcal_CommandAck>::create(*pp);
    CHILD_CHECK(wa && !wa->shmAvailable(), 40);
    CHILD_CHECK(w->waitForReaders(1, 3000ms), 41);
    int got = 0;
    unsigned long long lastSeq = 0;
    for (unsigned long long i = 1; i <= 50; ++i) {
        CHILD_CHECK(w->publish([&](magcal_MagCalibrated& s) {
                         s.seq = i;
                         s.field_S_nT[0] = 1000.0 + static_cast<double>(i);
                     }).ok(),
                    42);
        (void)r->waitForData(200ms);
        got += r->take([&](const magcal_MagCalibrated& s, const dds_sample_info_t&) {
            if (s.field_S_nT[0] == 1000.0 + static_cast<double>(s.seq)) {
                lastSeq = s.seq;
            }
        });
    }
    std::fprintf(stderr, "shm: received %d of 50, last seq %llu\n", got, lastSeq);
    CHILD_CHECK(got == 50, 43);
    CHILD_CHECK(lastSeq == 50, 44);
    return 0;
}

/// Network stream: SHM forced off (or no RouDi): no loans, delivery over loopback UDP.
int networkStreamChild(std::uint32_t domain, ShmMode mode, bool expectWarning) {
    bool warned = false;
    auto o = test::loopbackOptions(domain, mode);
    o.onWarning = [&](std::string_view w) {
        warned = w.find("RouDi is not running") != std::string_view::npos;
        std::fprintf(stderr, "warning: %.*s\n", static_cast<int>(w.size()), w.data());
    };
    const auto t0 = std::chrono::steady_clock::now();
    auto pp = Participant::create(o);
    const auto took = std::chrono::steady_clock::now() - t0;
    CHILD_CHECK(pp, 50);
    CHILD_CHECK(took < 2s, 51);  // never blocks waiting for RouDi
    CHILD_CHECK(!pp->shmEnabled(), 52);
    CHILD_CHECK(warned == expectWarning, 53);
    auto w = Writer<magcal_MagCalibrated>::create(*pp);
    CHILD_CHECK(w, 54);
    CHILD_CHECK(!w->shmAvailable() && !w->loanAvailable(), 55);
    auto r = Reader<magcal_MagCalibrated>::create(*pp);
    CHILD_CHECK(r && !r->shmAvailable(), 56);
    CHILD_CHECK(w->waitForReaders(1, 3000ms), 57);
    int got = 0;
    for (unsigned long long i = 1; i <= 20; ++i) {
        // publish() without a loan fills a stack sample: same code path for the daemon.
        CHILD_CHECK(w->publish([&](magcal_MagCalibrated& s) { s.seq = i; }).ok(), 58);
        (void)r->waitForData(200ms);
        got += r->take([](const magcal_MagCalibrated&, const dds_sample_info_t&) {});
    }
    CHILD_CHECK(got == 20, 59);
    return 0;
}

TEST(DdsTransport, NetworkFallbackWithoutRoudiDoesNotBlockAndWarns) {
    if (roudiRunning()) {
        GTEST_SKIP() << "a RouDi is running on this machine (another user?); the no-RouDi "
                        "fallback cannot be exercised now";
    }
    Child c([] { return networkStreamChild(test::DOMAIN_BASE + 12, ShmMode::AUTO, true); });
    EXPECT_EQ(c.wait(10s), 0);
    // REQUIRED fails fast and clearly instead.
    Child req([] {
        auto p =
            Participant::create(test::loopbackOptions(test::DOMAIN_BASE + 13, ShmMode::REQUIRED));
        CHILD_CHECK(!p, 60);
        CHILD_CHECK(p.error().code == ErrorCode::NOT_FOUND, 61);
        CHILD_CHECK(p.error().message.find("RouDi") != std::string::npos, 62);
        return 0;
    });
    EXPECT_EQ(req.wait(5s), 0);
}

TEST(DdsTransport, SharedMemoryPathWhenRoudiRunsAndNetworkWhenForcedOff) {
    test::RoudiGuard roudi;
    if (!roudi.available()) {
        GTEST_SKIP() << "iox-roudi could not be started (is iceoryx installed?)";
    }
    Child shm([] { return shmStreamChild(test::DOMAIN_BASE + 14); });
    EXPECT_EQ(shm.wait(10s), 0);
    Child net([] { return networkStreamChild(test::DOMAIN_BASE + 15, ShmMode::OFF, false); });
    EXPECT_EQ(net.wait(10s), 0);
}

}  // namespace
}  // namespace magcal::dds
