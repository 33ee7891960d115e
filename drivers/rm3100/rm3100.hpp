// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file rm3100.hpp
/// @brief RM3100 device logic over the bus seams: probe, self-test, configuration, DRDY-driven
/// reads, register integrity checks, recovery and health counters. No allocation after
/// construction; every call does bounded work and waits only through DataReadyLine::waitEdge.

#include <array>
#include <chrono>
#include <cstdint>
#include <span>
#include <string>

#include <tl/expected.hpp>

#include "bus/data_ready_line.hpp"
#include "bus/spi_bus.hpp"
#include "core/result.hpp"
#include "rm3100/rm3100_registers.hpp"

namespace magcal::rm3100 {

/// How conversions are started.
enum class Mode : std::uint8_t {
    CONTINUOUS,  ///< CMM with START at the TMRC rate; DRDY after each full XYZ sequence
    POLL,        ///< one POLL (XYZ) per read(); DRDY when the three axes are done
};

/// Driver settings (the struct is the schema; defaults live here only).
struct Rm3100Config {
    std::uint16_t cycleCount{200};            ///< [-] CC on all axes, 50..400; sets gain and noise
    Mode mode{Mode::CONTINUOUS};              ///< CONTINUOUS or POLL
    std::uint8_t tmrc{TMRC_DEFAULT_WRITE};    ///< [-] TMRC code 0x92 (~600 Hz)..0x9F (~0.075 Hz)
    bool selfTestAtInit{true};                ///< run BIST in init()
    std::chrono::nanoseconds drdyTimeout{0};  ///< [ns, line clock] 0 = auto (see drdyTimeout())
    std::chrono::nanoseconds bistTimeout{std::chrono::milliseconds(40)};  ///< [ns] PX4: 3 x 13 ms
    std::uint32_t maxConsecutiveFailures{10};  ///< [-] failed reads before a re-init, >= 1
    std::chrono::nanoseconds powerCycleOff{std::chrono::milliseconds(20)};  ///< [ns] gate off time
};

/// Check ranges; the message names the bad field and value.
Result<void> validate(const Rm3100Config& cfg);

/// What failed at device level.
enum class DeviceErrc : std::uint8_t {
    BUS,              ///< SPI/DRDY call failed: see DeviceError::bus (path, errno)
    WRONG_REVID,      ///< REVID read `got`, expected 0x22: wrong part, dead bus or no power
    BIST_FAILED,      ///< self-test ran; `got` is the BIST byte (STE ZOK YOK XOK ...)
    BIST_TIMEOUT,     ///< no DRDY and no STATUS.DRDY within bistTimeout
    CONFIG_READBACK,  ///< register `reg` read `got`, expected `expected` after writing it
    DRDY_TIMEOUT,     ///< no edge within drdyTimeout and STATUS.DRDY clear
    NOT_INITIALISED,  ///< read() while faulted and the re-init attempt failed
};

std::string_view toString(DeviceErrc code) noexcept;

/// A device error: trivially copyable (hot-path safe). `bus.device` always names the SPI device.
struct DeviceError {
    DeviceErrc code{DeviceErrc::BUS};
    std::uint8_t reg{0};       ///< register concerned (CONFIG_READBACK), else 0
    std::uint8_t got{0};       ///< value read (REVID, BIST, register)
    std::uint8_t expected{0};  ///< value expected
    bus::BusError bus{};       ///< the bus error for BUS, else just the device name
};

template <typename T>
using DeviceResult = tl::expected<T, DeviceError>;

/// "RM3100 on /dev/spidev0.0: WRONG_REVID: REVID 0xff, expected 0x22". Allocates.
std::string describe(const DeviceError& e);
/// As a project-wide error: BUS -> via bus::toError, WRONG_REVID/BIST -> DEVICE_FAULT,
/// timeouts -> TIMEOUT.
Error toError(const DeviceError& e);

/// Flags on a sample.
namespace sample_flag {
inline constexpr std::uint8_t FROM_STATUS_POLL =
    0x01;                                        ///< no DRDY edge: found by STATUS; time = now
inline constexpr std::uint8_t SATURATED = 0x02;  ///< an axis at the 24-bit limit
inline constexpr std::uint8_t REGISTER_UPSET =
    0x04;                                  ///< an upset was found this cycle (reconfigured)
inline constexpr std::uint8_t GAP = 0x08;  ///< samples were missed before this one
/// The edge was older than one period when read (a stalled reader): the data is from a later
/// conversion, so sampleTime_ns = edge + k periods (nominal grid; error up to the TMRC jitter).
inline constexpr std::uint8_t TIME_ESTIMATED = 0x10;
}  // namespace sample_flag

/// One measurement.
struct Sample {
    std::array<std::int32_t, 3> counts{};  ///< [LSB] raw X, Y, Z, sensor frame
    std::array<double, 3> field_S_nT{};    ///< [nT] counts / gain, sensor frame, uncalibrated
    std::int64_t sampleTime_ns{0};         ///< [ns, line clock] DRDY edge = end of the XYZ sequence
    std::uint64_t seq{0};                  ///< [-] 1, 2, ... per successful read since construction
    std::uint8_t flags{0};                 ///< sample_flag bits
};

/// Counters (PX4 perf counters / ArduPilot _error_count). Monotonic except consecutiveFailures.
struct Rm3100Health {
    std::uint64_t samples{0};              ///< successful reads
    std::uint64_t readFailures{0};         ///< read() calls that returned an error
    std::uint64_t busErrors{0};            ///< SPI or line calls that failed
    std::uint64_t drdyTimeouts{0};         ///< waits that saw no edge
    std::uint64_t statusPollSamples{0};    ///< samples found by polling STATUS after a timeout
    std::uint64_t registerUpsets{0};       ///< read-back mismatches in the running check
    std::uint64_t reconfigures{0};         ///< configuration rewrites after an upset
    std::uint64_t reinits{0};              ///< successful re-initialisations after a fault
    std::uint64_t reinitFailures{0};       ///< failed init attempts (first init included)
    std::uint64_t missedSamples{0};        ///< CONTINUOUS: periods with no sample (from time gaps)
    std::uint64_t saturatedSamples{0};     ///< samples with an axis at the 24-bit limit
    std::uint64_t bistRuns{0};             ///< self-tests run
    std::uint64_t bistFailures{0};         ///< self-tests failed or timed out
    std::uint32_t consecutiveFailures{0};  ///< resets to 0 on a good read
    std::uint8_t lastRevid{0};             ///< last REVID read
    std::uint8_t lastBist{0};              ///< last BIST byte read
};

/// Driver state (PX4-style state machine, reduced to what a DRDY-driven loop needs).
enum class DeviceState : std::uint8_t { UNINITIALISED, RUNNING, FAULTED };

/// The RM3100 driver. Not thread-safe: one thread owns it (the sample loop).
class Rm3100 {
public:
    /// No I/O here. `gate` may be nullptr (no power switch). The references must outlive this.
    Rm3100(bus::SpiBus& spi, bus::DataReadyLine& drdy, const Rm3100Config& cfg,
           bus::PowerGate* gate = nullptr) noexcept;

    /// Power on (if gated), probe REVID, self-test (if configured), write and verify the
    /// configuration, start conversions (CONTINUOUS), drop stale edges. Bounded: a few SPI
    /// transfers plus at most bistTimeout of waiting.
    DeviceResult<void> init() noexcept;

    /// Read REVID; error WRONG_REVID unless 0x22.
    DeviceResult<std::uint8_t> probe() noexcept;

    /// PX4's sequence: stop CMM, HSHAKE 0x08, BIST 0x8F, POLL XYZ, wait DRDY (edge, then
    /// STATUS), read BIST, require STE|XOK|YOK|ZOK, clear BIST. Leaves conversions stopped;
    /// call configure() (init() does). @return the BIST byte read.
    DeviceResult<std::uint8_t> selfTest() noexcept;

    /// Write the configuration table, read every entry back, start CMM (CONTINUOUS).
    DeviceResult<void> configure() noexcept;

    /// One sample: (POLL: request) -> wait for the DRDY edge up to drdyTimeout -> on timeout
    /// poll STATUS -> burst-read MX..MZ -> decode -> check one configuration register.
    /// Failures are counted; maxConsecutiveFailures in a row mark the device FAULTED and the
    /// next read() re-initialises it (power-cycling through the gate if there is one), after
    /// waiting one drdyTimeout so a dead device is retried at a bounded rate.
    /// Real-time: no allocation; worst case ~2 x drdyTimeout + bistTimeout of waiting.
    DeviceResult<Sample> read() noexcept;

    /// Burst register access with RM3100 framing (byte 0 = addr | 0x80 for reads). At most 16
    /// data bytes. Exposed for tools and tests.
    DeviceResult<void> readRegisters(Reg first, std::span<std::uint8_t> out) noexcept;
    DeviceResult<void> writeRegisters(Reg first, std::span<const std::uint8_t> data) noexcept;

    const Rm3100Health& health() const noexcept { return m_health; }
    DeviceState state() const noexcept { return m_state; }
    /// True while the line is silent and read() finds samples by polling STATUS at the sample
    /// rate (it then paces itself; a caller's own poll on the line fd would see no edge).
    bool statusFallback() const noexcept { return m_statusFallback; }
    const Rm3100Config& config() const noexcept { return m_cfg; }
    /// [LSB/uT] gain for the configured cycle count (gainLsbPerUt).
    double gain_lsb_per_uT() const noexcept { return m_gain; }
    /// [ns] expected time between samples: CONTINUOUS max(TMRC period, 3 axis conversions);
    /// POLL 3 axis conversions (the caller paces POLL).
    std::int64_t expectedPeriod_ns() const noexcept { return m_period_ns; }
    /// [ns] the DRDY wait used by read(): cfg.drdyTimeout, or if 0: 1.5 x period + 1 ms.
    std::int64_t drdyTimeout_ns() const noexcept { return m_timeout_ns; }

    static constexpr std::size_t MAX_BURST = 16;

private:
    struct CheckedRegister {
        Reg reg;
        std::uint8_t value;
        std::uint8_t mask;  ///< bits compared on read-back
    };
    static constexpr std::size_t N_CHECKED = 9;

    DeviceResult<Sample> readOnce() noexcept;
    DeviceResult<void> waitForData(Sample& s) noexcept;
    DeviceResult<void> stampFromEdge(Sample& s, std::int64_t edge_ns) noexcept;
    DeviceResult<bool> statusReady() noexcept;
    DeviceResult<void> recover() noexcept;
    DeviceResult<void> checkNextRegister(bool& upset) noexcept;
    DeviceError busError(const bus::BusError& e) noexcept;
    DeviceError deviceError(DeviceErrc code, std::uint8_t reg, std::uint8_t got,
                            std::uint8_t expected) const noexcept;
    tl::unexpected<DeviceError> failRead(const DeviceError& e) noexcept;
    void drainEdges() noexcept;

    bus::SpiBus& m_spi;
    bus::DataReadyLine& m_drdy;
    bus::PowerGate* m_gate;
    Rm3100Config m_cfg;
    double m_gain;
    std::int64_t m_period_ns;
    std::int64_t m_timeout_ns;
    std::array<CheckedRegister, N_CHECKED> m_checked{};
    std::size_t m_nextCheck{0};
    DeviceState m_state{DeviceState::UNINITIALISED};
    bool m_everRunning{false};
    std::int64_t m_lastSampleTime_ns{0};
    bool m_haveLastSample{false};
    bool m_statusFallback{false};  ///< the line is silent: poll STATUS at the sample rate
    std::uint64_t m_seq{0};
    Rm3100Health m_health{};
};

}  // namespace magcal::rm3100
