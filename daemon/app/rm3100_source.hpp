// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file rm3100_source.hpp
/// @brief The DRDY-driven sensor source of the hardware path (`sensor.driver = "rm3100"`, and
/// `"rm3100-emulated"`, the same path on an emulated chip in real time).
///
/// - `open()`: the real RM3100 over Linux spidev (drivers/bus LinuxSpidev) with DRDY on a
///   gpiochip line (GpiodDataReadyLine, libgpiod 1.6). Both device nodes are checked before
///   either is opened; every failure names the device and the configuration key to fix.
/// - `openEmulated()`: the register-level emulator in REAL_TIME at speed 1 behind
///   `rm3100::EmulatorMonotonicLine` (edges on CLOCK_MONOTONIC, a timerfd that wakes poll() at
///   the edge), so everything from the poll on is the production code.
/// - `create()`: over any `bus::SpiBus` + `bus::DataReadyLine` (the seams; tests).
/// All three run the same `rm3100::Rm3100` driver in CONTINUOUS mode: init() = REVID probe +
/// BIST + configure.
///
/// `next()` is the sample wait: poll {DRDY fd, a wake fd (the signalfd)} up to the caller's
/// deadline for control work; on an edge `Rm3100::read()`, the edge's CLOCK_MONOTONIC stamp
/// mapped to UTC (`MonotonicToUtc`, refreshed every 5 s before the wait, never between edge and
/// publish). No edge within the driver's DRDY timeout → `read()` anyway, which runs the
/// driver's fault path (STATUS poll, counted timeouts, re-init after
/// `sensor.reinit_after_faults`). DRDY is waited on once: after this poll the driver's own
/// wait (DataReadyLine::waitEdge) only takes the pending edge, through a line wrapper that
/// turns its timeout into 0. While the driver is in STATUS-poll fallback or faulted it paces
/// itself, so `next()` calls it directly and its waits are its own.

#include <cstdint>
#include <memory>
#include <string>

#include "app/clock_map.hpp"
#include "app/config.hpp"
#include "app/sample_loop.hpp"
#include "app/sample_source.hpp"
#include "app/wake_lead.hpp"
#include "bus/data_ready_line.hpp"
#include "bus/linux_gpiod.hpp"
#include "bus/linux_spidev.hpp"
#include "bus/spi_bus.hpp"
#include "core/result.hpp"
#include "rm3100/emulator_monotonic_line.hpp"
#include "rm3100/rm3100.hpp"
#include "rm3100/rm3100_emulator.hpp"

namespace magcal::daemon {

/// The emulated chip of `sensor.driver = "rm3100-emulated"`: it sees a field of constant
/// magnitude tumbling about a fixed axis (no environment model: orbit and housekeeping come
/// only from DDS, so most samples are screened out against the WMM; this path is for flow,
/// faults and latency, not for calibration accuracy).
struct EmulatedSensorOptions {
    double fieldMagnitude_nT{40000.0};  ///< [nT] |B| the chip sees
    double tumbleRate_rad_s{0.1};       ///< [rad/s] rotation rate of the field in the sensor frame
    double noise_nT{15.0};              ///< [nT] 1σ per axis (RM3100 at CC = 200)
    std::uint64_t seed{1};
};

/// The driver settings from `[sensor]` (CONTINUOUS mode).
rm3100::Rm3100Config driverConfig(const SensorConfig& cfg);

class Rm3100Source final : public SampleSource {
public:
    /// SAMPLE, SENSOR_FAULT, IDLE (the wait ended with the DRDY deadline not yet reached) or
    /// WAKE; never END or SIM_FAULT.
    using Next = SourceStatus;

    /// Open spidev + DRDY line from `[sensor]` and initialise the sensor.
    /// @return the source, or an error naming the device and its key (sensor.spi_device,
    /// sensor.drdy_chip / sensor.drdy_line), or the driver's probe/BIST failure.
    static Result<std::unique_ptr<Rm3100Source>> open(const SensorConfig& cfg);
    /// The emulated chip in real time (see EmulatedSensorOptions); `[sensor]` sets CC, TMRC,
    /// timeouts as on hardware.
    static Result<std::unique_ptr<Rm3100Source>> openEmulated(const SensorConfig& cfg,
                                                              const EmulatedSensorOptions& emu);
    /// Over caller-owned seams (they must outlive the source). `description` for summary().
    static Result<std::unique_ptr<Rm3100Source>> create(bus::SpiBus& spi, bus::DataReadyLine& drdy,
                                                        const rm3100::Rm3100Config& dc,
                                                        std::string description);

    /// Nothing to set up: the spin comes from setSpin().
    void begin(double) noexcept override {}
    /// Wait for and read the next sample (see the file comment), up to `deadline_mono_s`.
    SourceStatus next(SampleInput& in, double deadline_mono_s, int wakeFd) noexcept override;
    /// The same with the wait given as a duration.
    /// @param[in] maxWait_ns [ns] longest wait for an edge before returning IDLE (control work)
    /// @param[in] wakeFd a fd that ends the wait when readable (-1: none)
    /// Real-time: no allocation; blocks at most maxWait_ns, or the driver's bounded read().
    Next nextWithin(SampleInput& in, std::int64_t maxWait_ns, int wakeFd) noexcept;

    /// [ns] spin window (`realtime.spin_us`): sleep until this long before the expected edge,
    /// then poll the DRDY fd without blocking until the edge comes (at most this long after it
    /// is due). 0 (default): block in poll. Costs up to 2 × spin of CPU per sample.
    /// `adaptive` (`realtime.spin_adaptive`): the sleep ends WakeLead's measured lead before
    /// the expected edge instead (at most spin_ns; wake_lead.hpp).
    void setSpin(std::int64_t spin_ns, bool adaptive = false) noexcept {
        m_spin_ns = spin_ns;
        m_lead = WakeLead(spin_ns, adaptive);
    }
    const WakeLead& wakeLead() const noexcept { return m_lead; }

    rm3100::Rm3100& device() noexcept { return *m_dev; }
    const rm3100::Rm3100& device() const noexcept override { return *m_dev; }
    rm3100::DeviceError lastError() const noexcept override { return m_lastError; }
    const MonotonicToUtc& clockMap() const noexcept { return m_clock; }
    /// [ns, line clock] the last sample's edge (DRDY) time.
    std::int64_t lastEdge_ns() const noexcept { return m_lastEdge_ns; }
    /// The emulated chip (fault injection), nullptr on hardware.
    rm3100::Rm3100Emulator* emulator() noexcept { return m_emu.get(); }
    /// e.g. "/dev/spidev0.0 + gpiochip0:17, REVID 0x22, BIST 0x70".
    std::string summary() const;

private:
    /// The line the driver sees: the real one, except that after next()'s own poll a wait is
    /// only a check for the pending edge (timeout 0), so DRDY is not waited on twice.
    class PolledLine final : public bus::DataReadyLine {
    public:
        explicit PolledLine(bus::DataReadyLine& line) noexcept : m_line(line) {}
        void setPolled(bool polled) noexcept { m_polled = polled; }
        bus::BusResult<std::optional<bus::EdgeEvent>> waitEdge(
            std::chrono::nanoseconds timeout) noexcept override {
            return m_line.waitEdge(m_polled ? std::chrono::nanoseconds(0) : timeout);
        }
        int fd() const noexcept override { return m_line.fd(); }
        std::int64_t now_ns() const noexcept override { return m_line.now_ns(); }
        bus::LineClock clock() const noexcept override { return m_line.clock(); }
        std::string_view name() const noexcept override { return m_line.name(); }

    private:
        bus::DataReadyLine& m_line;
        bool m_polled{false};
    };

    Rm3100Source() = default;
    Result<void> start(bus::SpiBus& spi, bus::DataReadyLine& drdy, const rm3100::Rm3100Config& dc);
    std::int64_t toUtc_ns(std::int64_t line_ns) const noexcept;

    // Owned seams (open/openEmulated); create() borrows.
    std::unique_ptr<bus::LinuxSpidev> m_spi;
    std::unique_ptr<bus::GpiodDataReadyLine> m_gpio;
    std::unique_ptr<rm3100::Rm3100Emulator> m_emu;
    std::unique_ptr<rm3100::EmulatorMonotonicLine> m_emuLine;
    bus::DataReadyLine* m_line{nullptr};
    std::unique_ptr<PolledLine> m_polledLine;  ///< what the driver waits on
    std::unique_ptr<rm3100::Rm3100> m_dev;
    std::string m_description;
    MonotonicToUtc m_clock;
    std::int64_t m_emulatedEpoch_ns{0};  ///< [ns Unix] line time 0 for an EMULATED-clock line
    std::int64_t m_lastRead_ns{0};       ///< [ns, line clock] end of the last read() call
    std::int64_t m_lastEdge_ns{0};
    std::int64_t m_spin_ns{0};
    WakeLead m_lead;
    rm3100::DeviceError m_lastError{};
};

/// The /dev node of a gpiochip given as a name ("gpiochip0"), a number ("0") or a path; empty
/// for a label (libgpiod looks labels up itself).
std::string gpiochipNode(const std::string& chip);

}  // namespace magcal::daemon
