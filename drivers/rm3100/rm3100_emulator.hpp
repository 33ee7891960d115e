// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file rm3100_emulator.hpp
/// @brief A register-level RM3100 behind the bus seams: it implements SpiBus (framing with
/// auto-increment), DataReadyLine (rising edges through an eventfd) and PowerGate, converts a
/// field taken from a callback, and injects faults. What it models and what is inferred is in
/// drivers/README.md ("Emulator").
///
/// Time: the emulator has its own timeline in ns from creation (LineClock::EMULATED).
/// - SIMULATED: time moves only when the user calls advance()/advanceTo(), when a waitEdge()
///   waits (it jumps to the next edge or to its deadline, instantly), and by the SPI clocking
///   time of each transfer. Deterministic; tests run thousands of samples in milliseconds.
/// - REAL_TIME: time = speed x (CLOCK_MONOTONIC - start). waitEdge() really sleeps (ppoll on the
///   eventfd) for (deadline - now) / speed. For the daemon, at any acceleration.
/// Not thread-safe: the thread that owns the driver owns the emulator.

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <random>

#include "bus/data_ready_line.hpp"
#include "bus/spi_bus.hpp"
#include "core/result.hpp"
#include "rm3100/rm3100_registers.hpp"

namespace magcal::rm3100 {

/// [nT] X, Y, Z in the sensor frame.
using Field3 = std::array<double, 3>;

/// Where the simulator plugs in: the true field [nT, sensor frame] at emulator time t_s [s since
/// emulator start]. Called once per completed conversion; must not allocate (std::function's
/// call does not; keep the callable's captures small or pass a reference wrapper).
using FieldFunction = std::function<Field3(double t_s)>;

enum class TimeMode : std::uint8_t { SIMULATED, REAL_TIME };

/// Emulator settings.
struct EmulatorConfig {
    TimeMode timeMode{TimeMode::SIMULATED};
    double speed{1.0};      ///< [-] REAL_TIME: emulated seconds per real second, > 0
    double noise_nT{0.0};   ///< [nT] white noise per axis, 1 sigma (RM3100: ~15 at CC=200)
    std::uint64_t seed{1};  ///< noise, jitter and bit-flip generator seed
    std::uint32_t spiClock_hz{1'000'000};     ///< [Hz] SIMULATED: each byte costs 8/clock; 0 = free
    std::int64_t bistDuration_ns{3'000'000};  ///< [ns] self-test run time after POLL with STE
};

/// Faults (Basilisk-style knobs). Change them at any time with setFaults().
struct EmulatorFaults {
    enum class Drdy : std::uint8_t { NONE, STUCK_LOW, STUCK_HIGH };
    enum class Bus : std::uint8_t { OK, DEAD_ZEROS, DEAD_ONES };

    Drdy drdy{Drdy::NONE};               ///< the pin (not STATUS.DRDY) stuck: no edges
    Bus bus{Bus::OK};                    ///< the chip sees nothing; MISO reads all 0x00 or all 0xff
    double misoBitFlipProbability{0.0};  ///< [-] per MISO bit, 0..1
    std::uint8_t revid{REVID_EXPECTED};  ///< value REVID reads
    double periodJitter{0.0};            ///< [-] 1 sigma fraction on each CMM period (part: 0.07)
    double clockScale{1.0};        ///< [-] TMRC oscillator rate error (1.05 = 5 % slow periods)
    std::uint8_t bistFailMask{0};  ///< bit 0 X, bit 1 Y, bit 2 Z: that axis's BIST fails
};

/// What the emulator saw and did.
struct EmulatorStats {
    std::uint64_t transfers{0};
    std::uint64_t conversions{0};   ///< completed XYZ (or POLL axis-set) conversions
    std::uint64_t overruns{0};      ///< a conversion completed while DRDY was still high
    std::uint64_t edges{0};         ///< rising edges queued on the line
    std::uint64_t edgesDropped{0};  ///< edges lost because 16 were queued (kernel kfifo size)
    std::uint64_t nacks{0};         ///< NACK flags raised
    std::uint64_t bitFlips{0};      ///< MISO bits flipped
    std::uint64_t bistRuns{0};
    std::uint64_t saturations{0};  ///< axis values clamped to 24 bits
};

/// The emulated part.
class Rm3100Emulator final : public bus::SpiBus, public bus::DataReadyLine, public bus::PowerGate {
public:
    /// Create (opens the eventfd). `field` may be empty: the field is then zero.
    static Result<std::unique_ptr<Rm3100Emulator>> create(const EmulatorConfig& cfg,
                                                          FieldFunction field);
    ~Rm3100Emulator() override;

    // SpiBus
    bus::BusResult<void> transfer(std::span<const std::byte> tx,
                                  std::span<std::byte> rx) noexcept override;
    // DataReadyLine
    bus::BusResult<std::optional<bus::EdgeEvent>> waitEdge(
        std::chrono::nanoseconds timeout) noexcept override;
    int fd() const noexcept override { return m_eventFd; }
    std::int64_t now_ns() const noexcept override;
    bus::LineClock clock() const noexcept override { return bus::LineClock::EMULATED; }
    // PowerGate: off = the chip is unpowered (reads 0x00, no conversions); on = power-on reset.
    bus::BusResult<void> setPowered(bool on) noexcept override;
    std::string_view name() const noexcept override { return "rm3100-emulator"; }

    /// SIMULATED: move time forward by dt (>= 0), completing conversions on the way.
    void advance(std::int64_t dt_ns) noexcept;
    /// SIMULATED: move time to t (ignored if t <= now).
    void advanceTo(std::int64_t t_ns) noexcept;

    void setFaults(const EmulatorFaults& f) noexcept { m_faults = f; }
    const EmulatorFaults& faults() const noexcept { return m_faults; }
    /// Flip bits of one register in place (a single-event upset). Effects follow (CMM START).
    void upsetRegister(std::uint8_t address, std::uint8_t xorMask) noexcept;
    /// Power-on reset: registers to reset values, conversions stopped, DRDY low, queue cleared.
    void reset() noexcept;

    /// The register file as the chip holds it (no side effects, no faults).
    std::uint8_t peekRegister(std::uint8_t address) const noexcept;
    bool drdyHigh() const noexcept { return m_drdy; }
    bool continuousRunning() const noexcept { return m_cmmActive; }
    const EmulatorStats& stats() const noexcept { return m_stats; }
    /// [ns, emulator time] when the running conversion ends (its DRDY edge is due), or INT64_MAX
    /// when none runs. For a line that must wake a poll() at the edge (EmulatorMonotonicLine).
    std::int64_t nextConversionEnd_ns() const noexcept;
    /// [ns, CLOCK_MONOTONIC] the instant emulator time 0 corresponds to (REAL_TIME mode).
    std::int64_t realStart_ns() const noexcept { return m_realStart_ns; }
    /// [-] REAL_TIME emulated seconds per real second.
    double speed() const noexcept { return m_cfg.speed; }
    TimeMode timeMode() const noexcept { return m_cfg.timeMode; }
    /// Edges queued on the line and not yet taken by waitEdge().
    std::size_t pendingEdges() const noexcept { return m_edgeCount; }
    /// [LSB/uT] gain the chip applies on an axis (from that axis's CC register).
    double axisGain(int axis) const noexcept;

private:
    enum class Conv : std::uint8_t { NONE, POLL, CMM, BIST };

    Rm3100Emulator(const EmulatorConfig& cfg, FieldFunction field, int eventFd) noexcept;
    void syncRealTime() noexcept;
    void advanceInternal(std::int64_t t_ns) noexcept;
    void complete(std::int64_t t_ns) noexcept;
    void latch(std::uint8_t axes, std::int64_t t_ns) noexcept;
    void setDrdy(std::int64_t t_ns) noexcept;
    std::uint8_t readReg(std::uint8_t a, bool& touchedResults) noexcept;
    void writeReg(std::uint8_t a, std::uint8_t v) noexcept;
    void startPoll(std::uint8_t axes) noexcept;
    void startCmm() noexcept;
    void stopCmm() noexcept;
    std::int64_t cmmPeriod_ns(bool withJitter) noexcept;
    std::int64_t axesConversion_ns(std::uint8_t axisBits) const noexcept;
    std::uint16_t cc(int axis) const noexcept;
    void nack(std::uint8_t bit) noexcept;

    EmulatorConfig m_cfg;
    FieldFunction m_field;
    int m_eventFd{-1};
    EmulatorFaults m_faults{};
    EmulatorStats m_stats{};
    std::mt19937_64 m_rng;
    std::normal_distribution<double> m_gauss{0.0, 1.0};
    std::uniform_real_distribution<double> m_uniform{0.0, 1.0};

    std::array<std::uint8_t, 128> m_reg{};
    std::int64_t m_now_ns{0};
    std::int64_t m_realStart_ns{0};
    bool m_powered{true};
    bool m_drdy{false};
    bool m_cmmActive{false};
    Conv m_conv{Conv::NONE};
    std::uint8_t m_convAxes{0};
    std::int64_t m_convEnd_ns{0};

    static constexpr std::size_t EDGE_QUEUE = 16;
    std::array<std::int64_t, EDGE_QUEUE> m_edges{};
    std::size_t m_edgeHead{0};
    std::size_t m_edgeCount{0};
};

}  // namespace magcal::rm3100
