/// @file bench_dds.cpp
/// @brief DDS benchmarks for magcal/calibrated-shaped traffic (MagCalibrated, 160 B):
/// - BM_PingPong/0 (loopback UDP) and /1 (iceoryx SHM): round trip to a pong process and back,
///   back to back, like `ddsperf ping` + `ddsperf pong`; counters p50/p99 round trip and
///   one-way (= round trip / 2), in µs.
/// - BM_Throughput1kHz/0/10000 and /1/10000: 10 000 samples at 1 kHz (absolute-time pacing) to
///   a sink process with the production QoS; the sink counts seq gaps (`lost` must be 0).
/// The SHM variants need a running RouDi (tools/dds/bench-dds.sh starts one); without it they
/// report an error instead of blocking. The peer is this same binary run with --peer.

#include <benchmark/benchmark.h>
#include <signal.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "dds/reader.hpp"
#include "dds/writer.hpp"

namespace {

using namespace magcal::dds;
using namespace std::chrono_literals;

constexpr unsigned long END_MARKER = 0xE0Du;

std::string loopbackConfig() {
    return "<CycloneDDS><Domain id=\"any\"><General><Interfaces><NetworkInterface name=\"lo\"/>"
           "</Interfaces><AllowMulticast>false</AllowMulticast></General><Discovery>"
           "<ParticipantIndex>auto</ParticipantIndex><Peers><Peer address=\"127.0.0.1\"/></Peers>"
           "</Discovery><Tracing><Verbosity>severe</Verbosity></Tracing></Domain></CycloneDDS>";
}

ParticipantOptions options(std::uint32_t domain, bool shm) {
    ParticipantOptions o;
    o.domainId = domain;
    o.config = loopbackConfig();
    o.shm = shm ? ShmMode::REQUIRED : ShmMode::OFF;
    return o;
}

long long monoNs() {
    timespec ts{};
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec * 1000000000LL + ts.tv_nsec;
}

double percentile(std::vector<double> v, double p) {
    if (v.empty()) {
        return 0.0;
    }
    std::sort(v.begin(), v.end());
    const auto idx = static_cast<std::size_t>(p * static_cast<double>(v.size() - 1) + 0.5);
    return v[std::min(idx, v.size() - 1)];
}

/// Sequence-gap bookkeeping of the sink: which samples never arrived, and how bursty the
/// deliveries were (samples per take; at 64 the reader queue was full).
struct GapStats {
    unsigned long long received{0};
    unsigned long long expected{1};  // next seq
    unsigned long long lost{0};
    unsigned long long gaps{0};
    unsigned long long firstLostSeq{0};
    unsigned long long maxGap{0};
    unsigned long long maxBatch{0};
    std::vector<double> latency_us;  // publish -> take, CLOCK_MONOTONIC stamps (same host)
    GapStats() { latency_us.reserve(1 << 16); }
    void sample(unsigned long long seq, long long published_ns) {
        if (latency_us.size() < latency_us.capacity()) {
            latency_us.push_back(static_cast<double>(monoNs() - published_ns) * 1e-3);
        }
        ++received;
        if (seq > expected) {
            const unsigned long long n = seq - expected;
            lost += n;
            ++gaps;
            maxGap = std::max(maxGap, n);
            if (firstLostSeq == 0) {
                firstLostSeq = expected;
            }
        }
        expected = seq + 1;
    }
};

/// Peer process: "pong" echoes every ping back; "sink" checks seq continuity and, on the end
/// marker (which carries the last seq sent), replies once with its GapStats.
int runPeer(const std::string& mode, std::uint32_t domain, bool shm) {
    auto pp = Participant::create(options(domain, shm));
    if (!pp) {
        std::fprintf(stderr, "peer: %s\n", pp.error().message.c_str());
        return 1;
    }
    auto in = Reader<magcal_MagCalibrated>::create(*pp, "magcal/bench/ping");
    auto out = Writer<magcal_MagCalibrated>::create(*pp, "magcal/bench/pong");
    if (!in || !out) {
        return 2;
    }
    GapStats g;
    bool replied = false;
    const auto deadline = std::chrono::steady_clock::now() + 60s;
    while (std::chrono::steady_clock::now() < deadline) {
        (void)in->waitForData(200ms);
        bool quit = false;
        unsigned long long batch = 0;
        in->take(
            [&](const magcal_MagCalibrated& s, const dds_sample_info_t&) {
                if (s.quality_flags == END_MARKER) {
                    if (mode == "sink" && !replied) {
                        if (s.seq + 1 > g.expected) {  // lost at the tail
                            g.lost += s.seq + 1 - g.expected;
                            ++g.gaps;
                        }
                        (void)out->publish([&](magcal_MagCalibrated& r) {
                            r.quality_flags = END_MARKER;
                            r.seq = g.received;
                            r.param_version = g.lost;
                            r.field_S_nT[0] = static_cast<double>(g.gaps);
                            r.field_S_nT[1] = static_cast<double>(g.firstLostSeq);
                            r.field_S_nT[2] = static_cast<double>(g.maxGap);
                            r.ref_magnitude_nT = static_cast<double>(g.maxBatch);
                            r.covariance_S_nT2[0] = percentile(g.latency_us, 0.50);
                            r.covariance_S_nT2[1] = percentile(g.latency_us, 0.99);
                        });
                        replied = true;
                    }
                    quit = mode == "pong";
                    return;
                }
                if (mode == "pong") {
                    (void)out->publish([&](magcal_MagCalibrated& r) { r = s; });
                } else {
                    ++batch;
                    g.sample(s.seq, s.sample_time_unix_ns);
                }
            },
            64);
        g.maxBatch = std::max(g.maxBatch, batch);
        if (quit) {
            break;
        }
    }
    return 0;
}

/// A peer process, killed at scope exit if it is still running.
class Peer {
public:
    Peer(const char* mode, std::uint32_t domain, bool shm) {
        char exe[4096] = {};
        const ssize_t n = ::readlink("/proc/self/exe", exe, sizeof exe - 1);
        const std::string dom = std::to_string(domain);
        std::fflush(nullptr);
        m_pid = ::fork();
        if (m_pid == 0) {
            ::execl(n > 0 ? exe : "/proc/self/exe", "bench_dds", "--peer", mode, dom.c_str(),
                    shm ? "1" : "0", static_cast<char*>(nullptr));
            ::_exit(127);
        }
    }
    ~Peer() {
        int st = 0;
        for (int i = 0; i < 200; ++i) {
            if (::waitpid(m_pid, &st, WNOHANG) == m_pid) {
                return;
            }
            std::this_thread::sleep_for(10ms);
        }
        ::kill(m_pid, SIGTERM);
        ::waitpid(m_pid, &st, 0);
    }
    Peer(const Peer&) = delete;
    Peer& operator=(const Peer&) = delete;

private:
    pid_t m_pid{-1};
};

struct Endpoints {
    std::optional<Participant> pp;
    std::optional<Writer<magcal_MagCalibrated>> out;
    std::optional<Reader<magcal_MagCalibrated>> in;
};

bool connect(benchmark::State& state, Endpoints& e, std::uint32_t domain, bool shm) {
    auto pp = Participant::create(options(domain, shm));
    if (!pp) {
        state.SkipWithError(pp.error().message.c_str());
        return false;
    }
    e.pp.emplace(std::move(*pp));
    auto w = Writer<magcal_MagCalibrated>::create(*e.pp, "magcal/bench/ping");
    auto r = Reader<magcal_MagCalibrated>::create(*e.pp, "magcal/bench/pong");
    if (!w || !r) {
        state.SkipWithError("writer/reader creation failed");
        return false;
    }
    e.out.emplace(std::move(*w));
    e.in.emplace(std::move(*r));
    if (!e.out->waitForReaders(1, 10s) || !e.in->waitForWriters(1, 10s)) {
        state.SkipWithError("peer did not match within 10 s");
        return false;
    }
    if (shm && !e.out->loanAvailable()) {
        state.SkipWithError("SHM requested but no loan on the writer");
        return false;
    }
    std::this_thread::sleep_for(300ms);  // best effort: the peer must know us too
    return true;
}

void sendEnd(Endpoints& e) {
    for (int i = 0; i < 5; ++i) {
        (void)e.out->publish([](magcal_MagCalibrated& s) { s.quality_flags = END_MARKER; });
        std::this_thread::sleep_for(20ms);
    }
}

void BM_PingPong(benchmark::State& state) {
    const bool shm = state.range(0) != 0;
    const std::uint32_t domain = shm ? 196 : 195;
    Peer pong("pong", domain, shm);
    Endpoints e;
    if (!connect(state, e, domain, shm)) {
        return;
    }
    std::vector<double> rtt_us;
    rtt_us.reserve(static_cast<std::size_t>(state.max_iterations));
    unsigned long long seq = 0;
    int lost = 0;
    for (auto _ : state) {
        ++seq;
        const long long t0 = monoNs();
        (void)e.out->publish([&](magcal_MagCalibrated& s) {
            s.seq = seq;
            s.sample_time_unix_ns = t0;
        });
        bool got = false;
        while (!got) {
            auto ready = e.in->waitForData(200ms);
            if (!ready || !*ready) {
                break;  // a lost best-effort sample: count it, go on
            }
            e.in->take([&](const magcal_MagCalibrated& s, const dds_sample_info_t&) {
                got = got || s.seq == seq;
            });
        }
        const double dt = static_cast<double>(monoNs() - t0) * 1e-9;
        if (!got) {
            ++lost;
        } else {
            rtt_us.push_back(dt * 1e6);
        }
        state.SetIterationTime(dt);
    }
    sendEnd(e);
    state.counters["rtt_p50_us"] = percentile(rtt_us, 0.50);
    state.counters["rtt_p99_us"] = percentile(rtt_us, 0.99);
    state.counters["oneway_p50_us"] = percentile(rtt_us, 0.50) / 2.0;
    state.counters["oneway_p99_us"] = percentile(rtt_us, 0.99) / 2.0;
    state.counters["lost"] = lost;
    state.SetLabel(shm ? "shm" : "udp-loopback");
}
BENCHMARK(BM_PingPong)
    ->Arg(0)
    ->Arg(1)
    ->Iterations(2000)
    ->UseManualTime()
    ->Unit(benchmark::kMicrosecond);

/// Args: {shm, samples}. Counters: lost (seq gaps seen by the sink, incl. the tail), gaps
/// (number of holes), first_lost_seq, max_gap, max_batch (samples in one take, capped at the
/// take buffer of 64), rate_Hz, oneway_p50_us / oneway_p99_us (publish -> take in the sink, from
/// CLOCK_MONOTONIC stamps: both processes are on this host).
void BM_Throughput1kHz(benchmark::State& state) {
    const bool shm = state.range(0) != 0;
    const auto samples = static_cast<unsigned long long>(state.range(1));
    const std::uint32_t domain = shm ? 198 : 197;
    for (auto _ : state) {
        Peer sink("sink", domain, shm);
        Endpoints e;
        if (!connect(state, e, domain, shm)) {
            return;
        }
        timespec next{};
        clock_gettime(CLOCK_MONOTONIC, &next);
        const long long t0 = monoNs();
        for (unsigned long long i = 1; i <= samples; ++i) {
            next.tv_nsec += 1000000;
            if (next.tv_nsec >= 1000000000L) {
                next.tv_nsec -= 1000000000L;
                ++next.tv_sec;
            }
            clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, nullptr);
            (void)e.out->publish([&](magcal_MagCalibrated& s) {
                s.seq = i;
                s.sample_time_unix_ns = monoNs();
            });
        }
        const double elapsed = static_cast<double>(monoNs() - t0) * 1e-9;
        for (int i = 0; i < 5; ++i) {  // end marker with the last seq, so tail losses count
            (void)e.out->publish([&](magcal_MagCalibrated& s) {
                s.quality_flags = END_MARKER;
                s.seq = samples;
            });
            std::this_thread::sleep_for(20ms);
        }
        bool have = false;
        magcal_MagCalibrated reply{};
        const auto deadline = std::chrono::steady_clock::now() + 5s;
        while (!have && std::chrono::steady_clock::now() < deadline) {
            (void)e.in->waitForData(100ms);
            e.in->take([&](const magcal_MagCalibrated& s, const dds_sample_info_t&) {
                if (s.quality_flags == END_MARKER) {
                    reply = s;
                    have = true;
                }
            });
        }
        state.counters["rate_Hz"] = static_cast<double>(samples) / elapsed;
        state.counters["received"] = static_cast<double>(reply.seq);
        state.counters["lost"] = have ? static_cast<double>(reply.param_version) : -1.0;
        state.counters["gaps"] = reply.field_S_nT[0];
        state.counters["first_lost_seq"] = reply.field_S_nT[1];
        state.counters["max_gap"] = reply.field_S_nT[2];
        state.counters["max_batch"] = reply.ref_magnitude_nT;
        state.counters["oneway_p50_us"] = reply.covariance_S_nT2[0];
        state.counters["oneway_p99_us"] = reply.covariance_S_nT2[1];
    }
    state.SetLabel(shm ? "shm" : "udp-loopback");
}
BENCHMARK(BM_Throughput1kHz)
    ->Args({0, 10000})
    ->Args({1, 10000})
    ->Iterations(1)
    ->Unit(benchmark::kMillisecond);

}  // namespace

int main(int argc, char** argv) {
    if (argc >= 5 && std::strcmp(argv[1], "--peer") == 0) {
        return runPeer(argv[2], static_cast<std::uint32_t>(std::stoul(argv[3])),
                       std::strcmp(argv[4], "1") == 0);
    }
    benchmark::Initialize(&argc, argv);
    if (benchmark::ReportUnrecognizedArguments(argc, argv)) {
        return 1;
    }
    benchmark::RunSpecifiedBenchmarks();
    benchmark::Shutdown();
    return 0;
}
