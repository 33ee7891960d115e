// SPDX-License-Identifier: Apache-2.0
/// @file cmd_probe.cpp
/// @brief `magcal probe`: first contact with an RM3100 on real hardware (interfaces.md). Probes
/// REVID, runs BIST, reads N samples and prints them with their rate. `--emulator` (hidden) runs
/// the same flow against the register-level emulator, so the output format is testable here.

#include <cinttypes>
#include <cstdio>
#include <memory>
#include <string>

#include "bus/linux_gpiod.hpp"
#include "bus/linux_spidev.hpp"
#include "command_registry.hpp"
#include "rm3100/rm3100.hpp"
#include "rm3100/rm3100_emulator.hpp"

namespace {

using magcal::cli::ExitCode;
namespace bus = magcal::bus;
namespace rm = magcal::rm3100;

struct ProbeOptions {
    std::string spi;
    std::uint32_t speed_hz{1'000'000};
    int mode{0};
    std::string drdy;
    std::string bias{"as-is"};
    std::string gate;
    int cc{200};
    int tmrc{rm::TMRC_DEFAULT_WRITE};
    bool poll{false};
    int samples{10};
    bool noBist{false};
    bool emulator{false};
    std::string emulatorFault{"none"};
};

ExitCode failWith(const std::string& msg) {
    std::fprintf(stderr, "magcal probe: %s\n", msg.c_str());
    return magcal::cli::EXIT_BAD_INPUT;
}

bool applyEmulatorFault(const std::string& name, rm::Rm3100Emulator& emu) {
    rm::EmulatorFaults f;
    if (name == "none") {
    } else if (name == "wrong-revid") {
        f.revid = 0x21;
    } else if (name == "dead-bus") {
        f.bus = rm::EmulatorFaults::Bus::DEAD_ONES;
    } else if (name == "drdy-stuck-low") {
        f.drdy = rm::EmulatorFaults::Drdy::STUCK_LOW;
    } else if (name == "bist-fail") {
        f.bistFailMask = 0x07;
    } else {
        return false;
    }
    emu.setFaults(f);
    return true;
}

ExitCode runProbe(const ProbeOptions& o) {
    rm::Rm3100Config cfg;
    cfg.cycleCount = static_cast<std::uint16_t>(o.cc);
    cfg.tmrc = static_cast<std::uint8_t>(o.tmrc);
    cfg.mode = o.poll ? rm::Mode::POLL : rm::Mode::CONTINUOUS;
    cfg.selfTestAtInit = false;  // run explicitly below, to report it
    if (auto v = rm::validate(cfg); !v) {
        return failWith(v.error().message);
    }

    std::unique_ptr<bus::SpiBus> spiOwner;
    std::unique_ptr<bus::DataReadyLine> lineOwner;
    std::unique_ptr<bus::PowerGate> gateOwner;
    std::unique_ptr<rm::Rm3100Emulator> emu;
    bus::SpiBus* spi = nullptr;
    bus::DataReadyLine* line = nullptr;
    bus::PowerGate* gate = nullptr;

    if (o.emulator) {
        rm::EmulatorConfig ecfg;
        ecfg.noise_nT = 15.0;
        auto e = rm::Rm3100Emulator::create(ecfg, [](double) {
            return rm::Field3{21'000.0, -4'500.0, 38'000.0};
        });
        if (!e) {
            return failWith(e.error().message);
        }
        emu = std::move(e.value());
        if (!applyEmulatorFault(o.emulatorFault, *emu)) {
            return failWith("unknown --emulator-fault '" + o.emulatorFault + "'");
        }
        spi = emu.get();
        line = emu.get();
        std::printf("RM3100 probe: emulator (simulated time), field 21000,-4500,38000 nT\n");
    } else {
        if (o.spi.empty() || o.drdy.empty()) {
            return failWith("--spi and --drdy are required (or --emulator)");
        }
        bus::SpiConfig scfg;
        scfg.mode = static_cast<std::uint8_t>(o.mode);
        scfg.speed_hz = o.speed_hz;
        auto s = bus::LinuxSpidev::open(o.spi, scfg);
        if (!s) {
            return failWith(bus::describe(s.error(), "cannot open SPI device"));
        }
        auto spec = bus::parseLineSpec(o.drdy);
        if (!spec) {
            return failWith("--drdy '" + o.drdy + "' is not CHIP:LINE (e.g. gpiochip0:17)");
        }
        bus::LineBias bias = bus::LineBias::AS_IS;
        if (o.bias == "pull-down")
            bias = bus::LineBias::PULL_DOWN;
        if (o.bias == "pull-up")
            bias = bus::LineBias::PULL_UP;
        if (o.bias == "disable")
            bias = bus::LineBias::DISABLE;
        auto l = bus::GpiodDataReadyLine::open(*spec, bias, "magcal-probe");
        if (!l) {
            return failWith(bus::describe(l.error(), "cannot open DRDY line"));
        }
        if (!o.gate.empty()) {
            auto gspec = bus::parseLineSpec(o.gate);
            if (!gspec) {
                return failWith("--gate '" + o.gate + "' is not CHIP:LINE");
            }
            auto g = bus::GpiodPowerGate::open(*gspec, false, true, "magcal-probe");
            if (!g) {
                return failWith(bus::describe(g.error(), "cannot open power gate line"));
            }
            gateOwner = std::move(g.value());
            gate = gateOwner.get();
        }
        spiOwner = std::move(s.value());
        lineOwner = std::move(l.value());
        spi = spiOwner.get();
        line = lineOwner.get();
        std::printf("RM3100 probe: spi %s mode %d %" PRIu32 " Hz, drdy %s\n", o.spi.c_str(), o.mode,
                    o.speed_hz, o.drdy.c_str());
    }

    rm::Rm3100 dev(*spi, *line, cfg, gate);
    if (gate != nullptr) {
        if (auto r = gate->setPowered(true); !r) {
            return failWith(bus::describe(r.error(), "cannot power the sensor through"));
        }
    }
    auto revid = dev.probe();
    if (!revid) {
        return failWith(rm::describe(revid.error()));
    }
    std::printf("REVID    0x%02x (expected 0x%02x): ok\n", *revid, rm::REVID_EXPECTED);
    if (!o.noBist) {
        auto b = dev.selfTest();
        if (!b) {
            return failWith(rm::describe(b.error()));
        }
        std::printf("BIST     0x%02x: X ok, Y ok, Z ok\n", *b);
    }
    if (auto r = dev.init(); !r) {
        return failWith(rm::describe(r.error()));
    }
    const double nominal_hz = 1e9 / static_cast<double>(dev.expectedPeriod_ns());
    std::printf("config   CC %d, gain %.2f LSB/uT, %s, TMRC 0x%02x, expected %.2f Hz\n", o.cc,
                dev.gain_lsb_per_uT(), o.poll ? "POLL single" : "CMM continuous", o.tmrc,
                nominal_hz);
    std::printf("%4s %12s %10s %10s %10s %12s %12s %12s %6s\n", "#", "t_s", "x_counts", "y_counts",
                "z_counts", "x_nT", "y_nT", "z_nT", "flags");

    int got = 0;
    int attempts = 0;
    std::int64_t first = 0;
    std::int64_t last = 0;
    while (got < o.samples && attempts < o.samples + 20) {
        ++attempts;
        auto s = dev.read();
        if (!s) {
            std::fprintf(stderr, "magcal probe: read %d: %s\n", attempts,
                         rm::describe(s.error()).c_str());
            continue;
        }
        if (got == 0) {
            first = s->sampleTime_ns;
        }
        last = s->sampleTime_ns;
        ++got;
        std::printf("%4d %12.6f %10d %10d %10d %12.1f %12.1f %12.1f   0x%02x\n", got,
                    static_cast<double>(s->sampleTime_ns - first) * 1e-9, s->counts[0],
                    s->counts[1], s->counts[2], s->field_S_nT[0], s->field_S_nT[1],
                    s->field_S_nT[2], s->flags);
    }
    const auto& h = dev.health();
    const double rate_hz = got > 1 && last > first ? static_cast<double>(got - 1) * 1e9 /
                                                         static_cast<double>(last - first)
                                                   : 0.0;
    std::printf("%d samples, measured rate %.2f Hz (expected %.2f Hz); DRDY timeouts %" PRIu64
                ", STATUS-polled %" PRIu64 ", register upsets %" PRIu64 ", read failures %" PRIu64
                "\n",
                got, rate_hz, nominal_hz, h.drdyTimeouts, h.statusPollSamples, h.registerUpsets,
                h.readFailures);
    if (got < o.samples) {
        return failWith("only " + std::to_string(got) + " of " + std::to_string(o.samples) +
                        " samples read from " + std::string(spi->name()));
    }
    return magcal::cli::EXIT_OK;
}

void setupProbe(CLI::App& sub, ExitCode& exitCode) {
    auto o = std::make_shared<ProbeOptions>();
    sub.add_option("--spi", o->spi, "SPI device node, e.g. /dev/spidev0.0 (path)");
    sub.add_option("--speed", o->speed_hz, "SPI clock [Hz], default 1000000 (PX4's 1 MHz)")
        ->check(CLI::Range(1000U, 100'000'000U));
    sub.add_option("--mode", o->mode, "SPI mode [-], 0 or 3 (CPOL=CPHA), default 0")
        ->check(CLI::IsMember({0, 3}));
    sub.add_option("--drdy", o->drdy,
                   "data-ready GPIO as CHIP:LINE, e.g. gpiochip0:17 (line offset or name)");
    sub.add_option("--bias", o->bias,
                   "DRDY input bias [-]: as-is, disable, pull-down, pull-up; default as-is")
        ->check(CLI::IsMember({"as-is", "disable", "pull-down", "pull-up"}));
    sub.add_option("--gate", o->gate,
                   "optional sensor power-gate output as CHIP:LINE (active high)");
    sub.add_option("--cc", o->cc, "cycle count [-] on all axes, 50..400, default 200 (75 LSB/uT)")
        ->check(CLI::Range(50, 400));
    sub.add_option("--tmrc", o->tmrc,
                   "continuous-mode rate code [-], 0x92 (~600 Hz) .. 0x9F (~0.075 Hz), default "
                   "0x95 (~75 Hz)")
        ->check(CLI::Range(0x92, 0x9F));
    sub.add_flag("--poll", o->poll, "single-measurement POLL mode instead of continuous (CMM)");
    sub.add_option("--samples", o->samples, "samples to read [-], 1..100000, default 10")
        ->check(CLI::Range(1, 100000));
    sub.add_flag("--no-bist", o->noBist, "skip the built-in self-test");
    sub.add_flag("--emulator", o->emulator, "run against the register-level emulator (testing)")
        ->group("");
    sub.add_option(
           "--emulator-fault", o->emulatorFault,
           "emulator fault: none, wrong-revid, dead-bus, drdy-stuck-low, bist-fail (testing)")
        ->group("");
    sub.footer(
        "Exit status: 0 when REVID, BIST and every sample succeed; 1 when the device is missing or "
        "faulty (the message names it); 2 on a usage error. Times t_s are from the DRDY edge "
        "timestamps (CLOCK_MONOTONIC), relative to the first sample.");
    sub.callback([o, &exitCode] { exitCode = runProbe(*o); });
}

const bool registered = magcal::cli::registerCommand(
    {"probe", "First contact with an RM3100: REVID, self-test and N samples with their rate",
     &setupProbe});

}  // namespace
