// SPDX-License-Identifier: Apache-2.0
// Test and benchmark helper (not a test): a separate ADCS process for magcald's hardware path,
// which takes orbit and housekeeping only from DDS. Publishes adcs/orbit (a circular 500 km,
// 97.4° orbit in GCRS, stamped with the wall clock) and adcs/housekeeping (payload off, no
// eclipse) at RATE Hz for SECONDS on DOMAIN.
// Usage: magcald_adcs_publisher DOMAIN SECONDS [RATE_HZ]
#include <time.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <thread>

#include "dds/participant.hpp"
#include "dds/topics.hpp"
#include "dds/writer.hpp"

int main(int argc, char** argv) {
    if (argc < 3) {
        std::fprintf(stderr, "usage: %s DOMAIN SECONDS [RATE_HZ]\n", argv[0]);
        return 2;
    }
    const auto domain = static_cast<std::uint32_t>(std::atoi(argv[1]));
    const double seconds = std::atof(argv[2]);
    const double rate_hz = argc > 3 ? std::atof(argv[3]) : 10.0;
    magcal::dds::ParticipantOptions po;
    po.domainId = domain;
    po.shm = magcal::dds::ShmMode::OFF;
    auto participant = magcal::dds::Participant::create(po);
    if (!participant) {
        std::fprintf(stderr, "participant: %s\n", participant.error().message.c_str());
        return 1;
    }
    auto orbit = magcal::dds::Writer<magcal_OrbitState>::create(*participant);
    auto hk = magcal::dds::Writer<magcal_Housekeeping>::create(*participant);
    if (!orbit || !hk) {
        std::fprintf(stderr, "writer failed\n");
        return 1;
    }
    constexpr double MU_m3_s2 = 3.986004418e14;
    constexpr double R_m = 6378137.0 + 500e3;
    const double incl_rad = 97.4 * M_PI / 180.0;
    const double n_rad_s = std::sqrt(MU_m3_s2 / (R_m * R_m * R_m));
    const auto wallNs = [] {
        timespec ts{};
        ::clock_gettime(CLOCK_REALTIME, &ts);
        return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
    };
    const std::int64_t t0 = wallNs();
    const auto period = std::chrono::nanoseconds(static_cast<std::int64_t>(1e9 / rate_hz));
    auto next = std::chrono::steady_clock::now();
    const auto end = next + std::chrono::milliseconds(static_cast<long>(seconds * 1000));
    std::uint64_t seq = 0;
    while (std::chrono::steady_clock::now() < end) {
        const std::int64_t t = wallNs();
        const double u = n_rad_s * static_cast<double>(t - t0) * 1e-9;
        ++seq;
        (void)orbit->publish([&](magcal_OrbitState& o) {
            o.seq = seq;
            o.epoch_unix_ns = t;
            o.frame = magcal_FRAME_GCRS;
            o.pos_m[0] = R_m * std::cos(u);
            o.pos_m[1] = R_m * std::sin(u) * std::cos(incl_rad);
            o.pos_m[2] = R_m * std::sin(u) * std::sin(incl_rad);
            o.vel_m_s[0] = -R_m * n_rad_s * std::sin(u);
            o.vel_m_s[1] = R_m * n_rad_s * std::cos(u) * std::cos(incl_rad);
            o.vel_m_s[2] = R_m * n_rad_s * std::cos(u) * std::sin(incl_rad);
            o.pos_sigma_m = 10.0;
            o.source = magcal_ORBIT_SOURCE_GNSS;
            o.valid = true;
        });
        (void)hk->publish([&](magcal_Housekeeping& h) {
            h.seq = seq;
            h.time_unix_ns = t;
            h.payload_current_A = 0.0;
            h.payload_on = false;
            h.array_current_A = 1.0;
            h.sensor_temperature_C = 20.0;
            h.board_temperature_C = 20.0;
            h.eclipse = false;
            h.valid_mask = 0x3F;
        });
        next += period;
        std::this_thread::sleep_until(next);
    }
    std::printf("published %llu orbit + housekeeping samples\n",
                static_cast<unsigned long long>(seq));
    return 0;
}
