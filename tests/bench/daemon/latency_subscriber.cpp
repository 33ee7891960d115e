// SPDX-License-Identifier: Apache-2.0
// Benchmark helper (not a test): a separate DDS subscriber of magcal/calibrated that measures,
// per sample, receive wall-clock time − sample_time_unix_ns. With magcald at sim.epoch = "now"
// and --speed 1 the sample time is the wall-clock instant of the emulated DRDY edge (the
// pacing due time), so this is DRDY → published calibrated sample → this process. Also counts
// seq gaps, and reads magcal/status for the daemon's own sample counter.
// Usage: magcald_latency_subscriber DOMAIN SECONDS SKIP_SECONDS [SERIES_FILE]
// (SERIES_FILE: one "seconds_since_first_sample latency_us seq" line per measured sample.)
// Prints one line: n, p50/p90/p99/max [us], seq gaps, daemon samples_total, device faults.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "dds/participant.hpp"
#include "dds/reader.hpp"
#include "dds/topics.hpp"

int main(int argc, char** argv) {
    if (argc < 4) {
        std::fprintf(stderr, "usage: %s DOMAIN SECONDS SKIP_SECONDS\n", argv[0]);
        return 2;
    }
    const auto domain = static_cast<std::uint32_t>(std::atoi(argv[1]));
    const double seconds = std::atof(argv[2]);
    const double skip = std::atof(argv[3]);
    magcal::dds::ParticipantOptions po;
    po.domainId = domain;
    po.shm = magcal::dds::ShmMode::OFF;
    auto participant = magcal::dds::Participant::create(po);
    if (!participant) {
        std::fprintf(stderr, "participant: %s\n", participant.error().message.c_str());
        return 1;
    }
    auto cal = magcal::dds::Reader<magcal_MagCalibrated>::create(*participant);
    auto status = magcal::dds::Reader<magcal_Status>::create(*participant);
    if (!cal || !status) {
        std::fprintf(stderr, "reader failed\n");
        return 1;
    }
    using clock = std::chrono::system_clock;
    std::FILE* series = argc > 4 ? std::fopen(argv[4], "w") : nullptr;
    std::vector<double> latency_us;
    latency_us.reserve(static_cast<std::size_t>(seconds * 2000) + 16);
    std::uint64_t lastSeq = 0;
    std::uint64_t gaps = 0;
    std::uint64_t received = 0;
    std::uint64_t daemonSamples = 0;
    std::uint64_t deviceFaults = 0;
    std::int64_t firstNs = 0;
    const auto end = std::chrono::steady_clock::now() +
                     std::chrono::milliseconds(static_cast<long>((seconds + 30) * 1000));
    bool done = false;
    while (!done && std::chrono::steady_clock::now() < end) {
        (void)cal->waitForData(std::chrono::milliseconds(100));
        (void)cal->take(
            [&](const magcal_MagCalibrated& m, const dds_sample_info_t&) {
                const std::int64_t nowNs = std::chrono::duration_cast<std::chrono::nanoseconds>(
                                               clock::now().time_since_epoch())
                                               .count();
                if (firstNs == 0) {
                    firstNs = nowNs;
                }
                ++received;
                if (lastSeq != 0 && m.seq > lastSeq + 1) {
                    gaps += m.seq - lastSeq - 1;
                }
                lastSeq = std::max(lastSeq, m.seq);
                const double sinceFirst_s = static_cast<double>(nowNs - firstNs) * 1e-9;
                if (sinceFirst_s >= skip && sinceFirst_s < skip + seconds) {
                    latency_us.push_back(static_cast<double>(nowNs - m.sample_time_unix_ns) * 1e-3);
                    if (series != nullptr) {
                        std::fprintf(series, "%.6f %.1f %llu\n", sinceFirst_s, latency_us.back(),
                                     static_cast<unsigned long long>(m.seq));
                    }
                }
                if (sinceFirst_s >= skip + seconds) {
                    done = true;
                }
            },
            64);
        (void)status->take(
            [&](const magcal_Status& s, const dds_sample_info_t&) {
                daemonSamples = s.samples_total;
                deviceFaults = s.device_faults;
            },
            8);
    }
    if (series != nullptr) {
        std::fclose(series);
    }
    if (latency_us.empty()) {
        std::printf("no samples\n");
        return 1;
    }
    std::sort(latency_us.begin(), latency_us.end());
    const auto pct = [&](double p) {
        return latency_us[std::min(
            latency_us.size() - 1,
            static_cast<std::size_t>(p * static_cast<double>(latency_us.size())))];
    };
    std::printf(
        "n %zu p50_us %.1f p90_us %.1f p99_us %.1f max_us %.1f received %llu seq_gaps %llu "
        "daemon_samples %llu device_faults %llu\n",
        latency_us.size(), pct(0.5), pct(0.9), pct(0.99), latency_us.back(),
        static_cast<unsigned long long>(received), static_cast<unsigned long long>(gaps),
        static_cast<unsigned long long>(daemonSamples),
        static_cast<unsigned long long>(deviceFaults));
    return 0;
}
