// SPDX-License-Identifier: Apache-2.0
// CPU time per RM3100 sample, from DRDY wake-up to decoded counts (plus the one-register
// integrity check that read() does every cycle).
//  - *_Emulator: Rm3100::read() against the register-level emulator in simulated time. This
//    includes the emulator's own work (conversion, field callback, the eventfd write and read).
//  - DriverOnly: the driver's share alone, with a canned in-memory bus and a line that always
//    has an edge ready (no syscalls): what the driver adds on top of the real spidev ioctls.
#include <benchmark/benchmark.h>

#include <array>
#include <cstring>

#include "rm3100/rm3100.hpp"
#include "rm3100/rm3100_emulator.hpp"

namespace rm = magcal::rm3100;
namespace bus = magcal::bus;

namespace {

std::unique_ptr<rm::Rm3100Emulator> makeEmu() {
    rm::EmulatorConfig cfg;
    cfg.noise_nT = 15.0;
    auto e = rm::Rm3100Emulator::create(cfg, [](double t) {
        return rm::Field3{21'000.0 + t, -4'500.0, 38'000.0};
    });
    return std::move(e.value());
}

void runEmulator(benchmark::State& state, rm::Mode mode) {
    auto emu = makeEmu();
    rm::Rm3100Config cfg;
    cfg.mode = mode;
    rm::Rm3100 dev(*emu, *emu, cfg);
    if (!dev.init()) {
        state.SkipWithError("init failed");
        return;
    }
    for (auto _ : state) {
        auto s = dev.read();
        benchmark::DoNotOptimize(s);
    }
    state.counters["failures"] = static_cast<double>(dev.health().readFailures);
}

void BM_Rm3100Read_Continuous_Emulator(benchmark::State& state) {
    runEmulator(state, rm::Mode::CONTINUOUS);
}
void BM_Rm3100Read_Poll_Emulator(benchmark::State& state) {
    runEmulator(state, rm::Mode::POLL);
}

/// A register image that always reads back the configuration the driver writes.
class CannedBus final : public bus::SpiBus {
public:
    CannedBus() {
        for (int a = 0; a < 3; ++a) {
            m_reg[static_cast<std::size_t>(0x04 + 2 * a)] = 0;
            m_reg[static_cast<std::size_t>(0x05 + 2 * a)] = 200;
        }
        m_reg[rm::addr(rm::Reg::TMRC)] = rm::TMRC_DEFAULT_WRITE;
        m_reg[rm::addr(rm::Reg::HSHAKE)] = rm::hshake::DEFAULT;
        m_reg[rm::addr(rm::Reg::REVID)] = rm::REVID_EXPECTED;
        const std::array<std::uint8_t, 9> mxyz{0x00, 0x06, 0x27, 0xFF, 0xFE,
                                               0xAE, 0x00, 0x0B, 0x23};
        std::memcpy(&m_reg[rm::addr(rm::Reg::MX)], mxyz.data(), mxyz.size());
    }
    bus::BusResult<void> transfer(std::span<const std::byte> tx,
                                  std::span<std::byte> rx) noexcept override {
        const auto cmd = static_cast<std::uint8_t>(tx[0]);
        std::uint8_t a = cmd & rm::ADDR_MASK;
        for (std::size_t i = 1; i < tx.size(); ++i, a = static_cast<std::uint8_t>((a + 1) & 0x7F)) {
            rx[i] = (cmd & rm::READ_BIT) != 0 ? static_cast<std::byte>(m_reg[a]) : std::byte{0};
        }
        return {};
    }
    std::string_view name() const noexcept override { return "canned"; }

private:
    std::array<std::uint8_t, 128> m_reg{};
};

class AlwaysReadyLine final : public bus::DataReadyLine {
public:
    bus::BusResult<std::optional<bus::EdgeEvent>> waitEdge(
        std::chrono::nanoseconds timeout) noexcept override {
        if (timeout.count() == 0) {
            return std::optional<bus::EdgeEvent>{};  // nothing more queued
        }
        m_t += 13'333'333;
        return std::optional<bus::EdgeEvent>(bus::EdgeEvent{m_t});
    }
    int fd() const noexcept override { return -1; }
    std::int64_t now_ns() const noexcept override { return m_t; }
    bus::LineClock clock() const noexcept override { return bus::LineClock::EMULATED; }
    std::string_view name() const noexcept override { return "always-ready"; }

private:
    std::int64_t m_t{0};
};

void BM_Rm3100Read_DriverOnly(benchmark::State& state) {
    CannedBus spi;
    AlwaysReadyLine line;
    rm::Rm3100Config cfg;
    cfg.selfTestAtInit = false;
    rm::Rm3100 dev(spi, line, cfg);
    if (!dev.init()) {
        state.SkipWithError("init failed");
        return;
    }
    for (auto _ : state) {
        auto s = dev.read();
        benchmark::DoNotOptimize(s);
    }
    state.counters["failures"] = static_cast<double>(dev.health().readFailures);
}

void BM_DecodeS24(benchmark::State& state) {
    std::array<std::uint8_t, 9> raw{0x80, 0x00, 0x01, 0x7F, 0xFF, 0xFE, 0x12, 0x34, 0x56};
    for (auto _ : state) {
        benchmark::DoNotOptimize(raw);
        std::int32_t sum = 0;
        for (std::size_t a = 0; a < 3; ++a)
            sum += rm::decodeS24(raw[3 * a], raw[3 * a + 1], raw[3 * a + 2]);
        benchmark::DoNotOptimize(sum);
    }
}

}  // namespace

BENCHMARK(BM_Rm3100Read_Continuous_Emulator);
BENCHMARK(BM_Rm3100Read_Poll_Emulator);
BENCHMARK(BM_Rm3100Read_DriverOnly);
BENCHMARK(BM_DecodeS24);
BENCHMARK_MAIN();
