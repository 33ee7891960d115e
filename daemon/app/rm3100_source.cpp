// SPDX-License-Identifier: Apache-2.0
#include "app/rm3100_source.hpp"

#include <poll.h>
#include <sys/stat.h>
#include <time.h>

#include <Eigen/Dense>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>

#include "app/clock_map.hpp"

namespace magcal::daemon {

namespace {

Result<void> mustExist(const std::string& node, const char* key, const char* what) {
    struct stat st {};
    if (::stat(node.c_str(), &st) != 0) {
        const int err = errno;
        return fail(err == ENOENT ? ErrorCode::NOT_FOUND : ErrorCode::IO_ERROR,
                    std::string(key) + " = \"" + node + "\": no " + what + " (" +
                        std::strerror(err) + "); set " + key +
                        " to the device node of the RM3100 " + what +
                        ", or use sensor.driver = \"emulator\"");
    }
    return {};
}

}  // namespace

std::string gpiochipNode(const std::string& chip) {
    if (chip.empty()) {
        return {};
    }
    if (chip.front() == '/') {
        return chip;
    }
    if (std::all_of(chip.begin(), chip.end(), [](unsigned char c) { return std::isdigit(c); })) {
        return "/dev/gpiochip" + chip;
    }
    if (chip.rfind("gpiochip", 0) == 0) {
        return "/dev/" + chip;
    }
    return {};
}

rm3100::Rm3100Config driverConfig(const SensorConfig& cfg) {
    rm3100::Rm3100Config dc;
    dc.mode = rm3100::Mode::CONTINUOUS;
    dc.cycleCount = static_cast<std::uint16_t>(cfg.cycleCount);
    dc.tmrc = static_cast<std::uint8_t>(cfg.tmrc);
    dc.drdyTimeout = std::chrono::nanoseconds(static_cast<std::int64_t>(cfg.drdyTimeout_s * 1e9));
    dc.maxConsecutiveFailures = static_cast<std::uint32_t>(cfg.reinitAfterFaults);
    return dc;
}

Result<std::unique_ptr<Rm3100Source>> Rm3100Source::open(const SensorConfig& cfg) {
    // Both nodes are checked before either is opened, so a missing one is named first.
    if (auto r = mustExist(cfg.spiDevice, "sensor.spi_device", "spidev node"); !r) {
        return tl::unexpected(r.error());
    }
    const std::string chipNode = gpiochipNode(cfg.drdyChip);
    if (!chipNode.empty()) {
        if (auto r = mustExist(chipNode, "sensor.drdy_chip", "gpiochip"); !r) {
            return tl::unexpected(r.error());
        }
    }
    std::unique_ptr<Rm3100Source> self(new Rm3100Source());
    bus::SpiConfig sc;
    sc.mode = static_cast<std::uint8_t>(cfg.spiMode);
    sc.speed_hz = static_cast<std::uint32_t>(cfg.speed_hz);
    auto spi = bus::LinuxSpidev::open(cfg.spiDevice, sc);
    if (!spi) {
        return fail(bus::toError(spi.error()).code,
                    "sensor.spi_device: " + bus::describe(spi.error(), "open"));
    }
    self->m_spi = std::move(*spi);
    bus::LineSpec ls{cfg.drdyChip, std::to_string(cfg.drdyLine)};
    auto line = bus::GpiodDataReadyLine::open(ls, bus::LineBias::AS_IS, "magcald");
    if (!line) {
        return fail(bus::toError(line.error()).code,
                    "sensor.drdy_chip/sensor.drdy_line: " + bus::describe(line.error(), "open"));
    }
    self->m_gpio = std::move(*line);
    self->m_description =
        std::string(self->m_spi->name()) + " + " + std::string(self->m_gpio->name());
    if (auto r = self->start(*self->m_spi, *self->m_gpio, driverConfig(cfg)); !r) {
        return fail(r.error().code,
                    "sensor (rm3100 on " + cfg.spiDevice + "): " + r.error().message);
    }
    return self;
}

Result<std::unique_ptr<Rm3100Source>> Rm3100Source::openEmulated(const SensorConfig& cfg,
                                                                 const EmulatedSensorOptions& emu) {
    rm3100::EmulatorConfig ec;
    ec.timeMode = rm3100::TimeMode::REAL_TIME;
    ec.speed = 1.0;
    ec.noise_nT = emu.noise_nT;
    ec.seed = emu.seed;
    // A field of constant magnitude tumbling about a fixed axis (Rodrigues' rotation of b0).
    const Eigen::Vector3d axis = Eigen::Vector3d(1.0, 2.0, 3.0).normalized();
    const Eigen::Vector3d b0 =
        Eigen::Vector3d(0.6, 0.3, -0.74).normalized() * emu.fieldMagnitude_nT;
    const double rate = emu.tumbleRate_rad_s;
    auto chip = rm3100::Rm3100Emulator::create(ec, [axis, b0, rate](double t_s) -> rm3100::Field3 {
        const double th = rate * t_s;
        const Eigen::Vector3d v = b0 * std::cos(th) + axis.cross(b0) * std::sin(th) +
                                  axis * axis.dot(b0) * (1.0 - std::cos(th));
        return {v.x(), v.y(), v.z()};
    });
    if (!chip) {
        return tl::unexpected<Error>(chip.error());
    }
    std::unique_ptr<Rm3100Source> self(new Rm3100Source());
    self->m_emu = std::move(*chip);
    auto line = rm3100::EmulatorMonotonicLine::create(*self->m_emu);
    if (!line) {
        return tl::unexpected<Error>(line.error());
    }
    self->m_emuLine = std::move(*line);
    self->m_description = "rm3100 emulator (real time, CLOCK_MONOTONIC DRDY timerfd)";
    if (auto r = self->start(*self->m_emuLine, *self->m_emuLine, driverConfig(cfg)); !r) {
        return fail(r.error().code, "sensor (rm3100-emulated): " + r.error().message);
    }
    return self;
}

Result<std::unique_ptr<Rm3100Source>> Rm3100Source::create(bus::SpiBus& spi,
                                                           bus::DataReadyLine& drdy,
                                                           const rm3100::Rm3100Config& dc,
                                                           std::string description) {
    std::unique_ptr<Rm3100Source> self(new Rm3100Source());
    self->m_description = std::move(description);
    if (auto r = self->start(spi, drdy, dc); !r) {
        return tl::unexpected<Error>(r.error());
    }
    return self;
}

Result<void> Rm3100Source::start(bus::SpiBus& spi, bus::DataReadyLine& drdy,
                                 const rm3100::Rm3100Config& dc) {
    if (auto v = rm3100::validate(dc); !v) {
        return tl::unexpected<Error>(v.error());
    }
    if (dc.mode != rm3100::Mode::CONTINUOUS) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    "the DRDY-driven source needs the driver in CONTINUOUS mode");
    }
    m_line = &drdy;
    m_polledLine = std::make_unique<PolledLine>(drdy);
    m_dev = std::make_unique<rm3100::Rm3100>(spi, *m_polledLine, dc);
    if (auto r = m_dev->init(); !r) {
        return tl::unexpected<Error>(rm3100::toError(r.error()));
    }
    (void)m_clock.refresh();
    // An EMULATED-clock line (the bare emulator) has its own timeline: date it now.
    m_emulatedEpoch_ns = m_clock.toUtc_ns(readClocks().mono1_ns) - drdy.now_ns();
    m_lastRead_ns = drdy.now_ns();
    return {};
}

std::int64_t Rm3100Source::toUtc_ns(std::int64_t line_ns) const noexcept {
    return m_line->clock() == bus::LineClock::MONOTONIC ? m_clock.toUtc_ns(line_ns)
                                                        : m_emulatedEpoch_ns + line_ns;
}

SourceStatus Rm3100Source::next(SampleInput& in, double deadline_mono_s, int wakeFd) noexcept {
    const double wait_s = deadline_mono_s - monotonic_s();
    return nextWithin(in, wait_s > 0 ? static_cast<std::int64_t>(wait_s * 1e9) + 1 : 0, wakeFd);
}

Rm3100Source::Next Rm3100Source::nextWithin(SampleInput& in, std::int64_t maxWait_ns,
                                            int wakeFd) noexcept {
    const std::int64_t now = m_line->now_ns();
    if (m_line->clock() == bus::LineClock::MONOTONIC && m_clock.refreshDue(now)) {
        (void)m_clock.refresh();  // before the wait, never between an edge and its publish
    }
    // While the driver polls STATUS (silent line) or is faulted it paces itself: call it.
    const bool selfPaced = m_dev->state() != rm3100::DeviceState::RUNNING ||
                           m_dev->statusFallback() || m_line->fd() < 0;
    if (!selfPaced) {
        const std::int64_t deadline = m_lastRead_ns + m_dev->drdyTimeout_ns();
        const std::int64_t waitEnd = std::min(now + maxWait_ns, deadline);
        pollfd fds[2] = {{m_line->fd(), POLLIN, 0}, {wakeFd, POLLIN, 0}};
        const nfds_t nfds = wakeFd >= 0 ? 2 : 1;
        // 0: nothing, 1: an edge is pending, 2: the wake fd is readable.
        const auto pollFor = [&](std::int64_t t_ns) noexcept {
            timespec ts{};
            t_ns = std::max<std::int64_t>(t_ns, 0);
            ts.tv_sec = static_cast<time_t>(t_ns / 1'000'000'000);
            ts.tv_nsec = static_cast<long>(t_ns % 1'000'000'000);
            const int n = ::ppoll(fds, nfds, &ts, nullptr);
            if (n > 0 && wakeFd >= 0 && (fds[1].revents & POLLIN) != 0) {
                return 2;
            }
            return n > 0 && (fds[0].revents & POLLIN) != 0 ? 1 : 0;
        };
        int got = 0;
        if (m_spin_ns > 0 && m_lastEdge_ns > 0) {
            // Sleep until `spin` before the expected edge, then poll without blocking until it
            // comes (at most `spin` after it is due): the wake-up latency of a blocking wait
            // (~50 µs p50 on this VM even with 1 ns timer slack) leaves the DRDY → publish path.
            const std::int64_t expected = m_lastEdge_ns + m_dev->expectedPeriod_ns();
            const std::int64_t sleepEnd = std::min(expected - m_lead.lead_ns(), waitEnd);
            if (now < sleepEnd) {
                got = pollFor(sleepEnd - now);
                if (got == 0) {
                    m_lead.onTimedWake(m_line->now_ns() - sleepEnd);
                }
            }
            const std::int64_t spinEnd = std::min(expected + m_spin_ns, waitEnd);
            while (got == 0 && m_line->now_ns() < spinEnd) {
                got = pollFor(0);
            }
        }
        if (got == 0) {
            const std::int64_t left = waitEnd - m_line->now_ns();
            got = left > 0 ? pollFor(left) : 0;
        }
        if (got == 2) {
            return Next::WAKE;
        }
        if (got == 0 && m_line->now_ns() < deadline) {
            return Next::IDLE;
        }
        // An edge, or DRDY is overdue: read() takes it or runs the timeout path, without
        // waiting again.
    }
    m_polledLine->setPolled(!selfPaced);
    auto s = m_dev->read();
    m_polledLine->setPolled(false);
    m_lastRead_ns = m_line->now_ns();
    if (!s) {
        m_lastError = s.error();
        return Next::SENSOR_FAULT;
    }
    m_lastEdge_ns = s->sampleTime_ns;
    in.t_unix_s = static_cast<double>(toUtc_ns(s->sampleTime_ns)) * 1e-9;
    in.field_S_nT = s->field_S_nT;
    in.saturated = (s->flags & rm3100::sample_flag::SATURATED) != 0;
    in.payloadCurrent_A = 0.0;  // from adcs/housekeeping (SamplePipeline)
    return Next::SAMPLE;
}

std::string Rm3100Source::summary() const {
    char ids[48];
    std::snprintf(ids, sizeof ids, ", REVID 0x%02X, BIST 0x%02X",
                  static_cast<unsigned>(m_dev->health().lastRevid),
                  static_cast<unsigned>(m_dev->health().lastBist));
    return m_description + ids;
}

}  // namespace magcal::daemon
