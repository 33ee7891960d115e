// SPDX-License-Identifier: Apache-2.0
// Benchmark helper (not a test): a separate DDS subscriber of magcal/calibrated that measures,
// per sample, receive wall-clock time − sample_time_unix_ns. With magcald at sim.epoch = "now"
// and --speed 1 the sample time is the wall-clock instant of the emulated DRDY edge (the
// pacing due time), so this is DRDY → published calibrated sample → this process. Also counts
// seq gaps, and reads magcal/status for the daemon's own sample counter.
// Usage: magcald_latency_subscriber DOMAIN SECONDS SKIP_SECONDS [listener|waitset] [SERIES_FILE]
//   listener (default, as ddsperf's default): the samples are taken and stamped inside the
//     reader's on_data_available callback, on Cyclone's receive thread — the same path as
//     `ddsperf ping`/`pong` in their default (listener) mode, so the comparison is like-for-like.
//   waitset: this program's own thread waits on the reader's waitset, then takes and stamps
//     (one more thread wake-up; compare with `ddsperf ping ... waitset` / `pong waitset`).
//   SERIES_FILE: one "seconds_since_first_sample latency_us seq" line per measured sample,
//     written at the end (nothing is written while samples arrive).
//   MAGCAL_LAT_RAW=1 (diagnostics): also subscribe to magcal/raw and print to stderr the
//     daemon's own share, raw publish_time − sample time (p50/p99/max), i.e. without transport.
// The per-sample work in either mode is one clock read and stores into preallocated arrays: no
// allocation, no I/O, no lock (the main thread only reads the arrays after the listener is
// removed, which waits for a callback in progress).
// Prints one line: n, p50/p90/p99/max [us], seq gaps, daemon samples_total, device faults.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <optional>
#include <thread>
#include <vector>

#include "dds/participant.hpp"
#include "dds/reader.hpp"
#include "dds/topics.hpp"

namespace {

using Clock = std::chrono::system_clock;

std::int64_t nowNs() noexcept {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now().time_since_epoch())
        .count();
}

/// The receive side's state. In listener mode only the callback touches it until the listener
/// is removed; in waitset mode only the main thread.
struct Recorder {
    magcal::dds::Reader<magcal_MagCalibrated>* reader{nullptr};
    double seconds{0};
    double skip{0};
    std::size_t capacity{0};
    std::vector<double> latency_us;  // reserved up front: push_back never reallocates
    std::vector<double> since_s;
    std::vector<std::uint64_t> seqs;
    std::uint64_t lastSeq{0};
    std::uint64_t gaps{0};
    std::uint64_t received{0};
    std::int64_t firstNs{0};
    std::atomic<bool> done{false};

    void onSample(const magcal_MagCalibrated& m) noexcept {
        const std::int64_t t = nowNs();
        if (firstNs == 0) {
            firstNs = t;
        }
        ++received;
        if (lastSeq != 0 && m.seq > lastSeq + 1) {
            gaps += m.seq - lastSeq - 1;
        }
        lastSeq = std::max(lastSeq, m.seq);
        const double sinceFirst_s = static_cast<double>(t - firstNs) * 1e-9;
        if (sinceFirst_s >= skip && sinceFirst_s < skip + seconds && latency_us.size() < capacity) {
            latency_us.push_back(static_cast<double>(t - m.sample_time_unix_ns) * 1e-3);
            since_s.push_back(sinceFirst_s);
            seqs.push_back(m.seq);
        }
        if (sinceFirst_s >= skip + seconds) {
            done.store(true, std::memory_order_release);
        }
    }

    void drain() noexcept {
        if (done.load(std::memory_order_acquire)) {
            return;
        }
        (void)reader->take(
            [this](const magcal_MagCalibrated& m, const dds_sample_info_t&) { onSample(m); }, 64);
    }
};

void onDataAvailable(dds_entity_t, void* arg) {
    static_cast<Recorder*>(arg)->drain();
}

/// Diagnostics (MAGCAL_LAT_RAW=1): magcal/raw carries the daemon's publish wall clock, so
/// publish − sample time is the daemon's own share (DRDY → raw write, which follows the
/// calibrated write by one write), without the transport. Same threading as Recorder.
struct RawRecorder {
    magcal::dds::Reader<magcal_MagRaw>* reader{nullptr};
    double seconds{0};
    double skip{0};
    std::size_t capacity{0};
    std::vector<double> daemon_us;
    std::int64_t firstNs{0};
    std::atomic<bool> done{false};

    void drain() noexcept {
        if (done.load(std::memory_order_acquire)) {
            return;
        }
        (void)reader->take(
            [this](const magcal_MagRaw& m, const dds_sample_info_t&) {
                const std::int64_t t = nowNs();
                if (firstNs == 0) {
                    firstNs = t;
                }
                const double since_s = static_cast<double>(t - firstNs) * 1e-9;
                if (since_s >= skip && since_s < skip + seconds && daemon_us.size() < capacity) {
                    daemon_us.push_back(
                        static_cast<double>(m.publish_time_unix_ns - m.sample_time_unix_ns) * 1e-3);
                }
                if (since_s >= skip + seconds) {
                    done.store(true, std::memory_order_release);
                }
            },
            64);
    }
};

void onRawAvailable(dds_entity_t, void* arg) {
    static_cast<RawRecorder*>(arg)->drain();
}

double percentile(std::vector<double>& v, double p) {
    std::sort(v.begin(), v.end());
    return v[std::min(v.size() - 1, static_cast<std::size_t>(p * static_cast<double>(v.size())))];
}

}  // namespace

int main(int argc, char** argv) {
    if (argc < 4) {
        std::fprintf(stderr, "usage: %s DOMAIN SECONDS SKIP_SECONDS [listener|waitset] [SERIES]\n",
                     argv[0]);
        return 2;
    }
    const auto domain = static_cast<std::uint32_t>(std::atoi(argv[1]));
    const double seconds = std::atof(argv[2]);
    const double skip = std::atof(argv[3]);
    const char* mode = argc > 4 ? argv[4] : "listener";
    const bool listener = std::strcmp(mode, "listener") == 0;
    if (!listener && std::strcmp(mode, "waitset") != 0) {
        std::fprintf(stderr, "mode must be listener or waitset, not '%s'\n", mode);
        return 2;
    }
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
    Recorder rec;
    rec.reader = &*cal;
    rec.seconds = seconds;
    rec.skip = skip;
    rec.capacity = static_cast<std::size_t>(seconds * 2000) + 16;
    rec.latency_us.reserve(rec.capacity);
    rec.since_s.reserve(rec.capacity);
    rec.seqs.reserve(rec.capacity);

    const char* rawEnv = std::getenv("MAGCAL_LAT_RAW");
    const bool withRaw = rawEnv != nullptr && std::strcmp(rawEnv, "1") == 0;
    std::optional<magcal::dds::Reader<magcal_MagRaw>> rawReader;
    RawRecorder raw;
    dds_listener_t* rl = nullptr;
    if (withRaw) {
        auto r = magcal::dds::Reader<magcal_MagRaw>::create(*participant);
        if (!r) {
            std::fprintf(stderr, "raw reader failed\n");
            return 1;
        }
        rawReader.emplace(std::move(*r));
        raw.reader = &*rawReader;
        raw.seconds = seconds;
        raw.skip = skip;
        raw.capacity = rec.capacity;
        raw.daemon_us.reserve(raw.capacity);
        if (listener) {
            rl = dds_create_listener(&raw);
            dds_lset_data_available(rl, onRawAvailable);
            (void)dds_set_listener(rawReader->handle(), rl);
        }
    }
    dds_listener_t* l = nullptr;
    if (listener) {
        l = dds_create_listener(&rec);
        dds_lset_data_available(l, onDataAvailable);
        if (const dds_return_t rc = dds_set_listener(cal->handle(), l); rc < 0) {
            std::fprintf(stderr, "dds_set_listener: %d\n", static_cast<int>(rc));
            return 1;
        }
        rec.drain();  // anything that arrived before the listener was set (none is measured)
    }
    std::uint64_t daemonSamples = 0;
    std::uint64_t deviceFaults = 0;
    const auto end = std::chrono::steady_clock::now() +
                     std::chrono::milliseconds(static_cast<long>((seconds + 30) * 1000));
    while (!rec.done.load(std::memory_order_acquire) && std::chrono::steady_clock::now() < end) {
        if (listener) {
            std::this_thread::sleep_for(std::chrono::milliseconds(100));
        } else {
            (void)cal->waitForData(std::chrono::milliseconds(100));
            rec.drain();
            if (withRaw) {
                raw.drain();
            }
        }
        (void)status->take(
            [&](const magcal_Status& s, const dds_sample_info_t&) {
                daemonSamples = s.samples_total;
                deviceFaults = s.device_faults;
            },
            8);
    }
    if (l != nullptr) {
        // Removing the listener waits for a callback in progress; then the arrays are ours.
        (void)dds_set_listener(cal->handle(), nullptr);
        dds_delete_listener(l);
    }
    if (rl != nullptr) {
        (void)dds_set_listener(rawReader->handle(), nullptr);
        dds_delete_listener(rl);
    }
    if (argc > 5) {
        if (std::FILE* series = std::fopen(argv[5], "w"); series != nullptr) {
            for (std::size_t i = 0; i < rec.latency_us.size(); ++i) {
                std::fprintf(series, "%.6f %.1f %llu\n", rec.since_s[i], rec.latency_us[i],
                             static_cast<unsigned long long>(rec.seqs[i]));
            }
            std::fclose(series);
        }
    }
    std::vector<double> latency_us = rec.latency_us;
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
        "daemon_samples %llu device_faults %llu mode %s\n",
        latency_us.size(), pct(0.5), pct(0.9), pct(0.99), latency_us.back(),
        static_cast<unsigned long long>(rec.received), static_cast<unsigned long long>(rec.gaps),
        static_cast<unsigned long long>(daemonSamples),
        static_cast<unsigned long long>(deviceFaults), mode);
    if (withRaw && !raw.daemon_us.empty()) {
        // Printed on its own line so the script's one-line parsing is unchanged.
        std::vector<double> d = raw.daemon_us;
        const double p50 = percentile(d, 0.5);
        const double p99 = percentile(d, 0.99);
        std::fprintf(stderr,
                     "raw n %zu daemon_publish_minus_sample p50_us %.1f p99_us %.1f max_us %.1f\n",
                     d.size(), p50, p99, d.back());
    }
    return 0;
}
