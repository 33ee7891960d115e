// SPDX-License-Identifier: Apache-2.0
#include "rm3100/rm3100.hpp"

#include <cerrno>
#include <cstdio>
#include <optional>
#include <utility>

#include "core/units.hpp"

namespace magcal::rm3100 {

namespace {

constexpr std::uint8_t msb(std::uint16_t v) noexcept {
    return static_cast<std::uint8_t>(v >> 8);
}
constexpr std::uint8_t lsb(std::uint16_t v) noexcept {
    return static_cast<std::uint8_t>(v & 0xFFU);
}

std::string hex(std::uint8_t v) {
    char buf[8];
    std::snprintf(buf, sizeof buf, "0x%02x", static_cast<unsigned>(v));
    return buf;
}

}  // namespace

Result<void> validate(const Rm3100Config& cfg) {
    if (cfg.cycleCount < CC_MIN || cfg.cycleCount > CC_MAX) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    "rm3100 cycleCount " + std::to_string(cfg.cycleCount) + " outside 50..400");
    }
    if (cfg.tmrc < TMRC_MIN || cfg.tmrc > TMRC_MAX) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    "rm3100 tmrc " + hex(cfg.tmrc) + " outside 0x92..0x9f");
    }
    if (cfg.maxConsecutiveFailures < 1) {
        return fail(ErrorCode::INVALID_ARGUMENT, "rm3100 maxConsecutiveFailures must be >= 1");
    }
    if (cfg.drdyTimeout.count() < 0 || cfg.bistTimeout.count() <= 0 ||
        cfg.powerCycleOff.count() < 0) {
        return fail(ErrorCode::INVALID_ARGUMENT, "rm3100 timeouts must be positive");
    }
    return {};
}

std::string_view toString(DeviceErrc code) noexcept {
    switch (code) {
        case DeviceErrc::BUS:
            return "BUS";
        case DeviceErrc::WRONG_REVID:
            return "WRONG_REVID";
        case DeviceErrc::BIST_FAILED:
            return "BIST_FAILED";
        case DeviceErrc::BIST_TIMEOUT:
            return "BIST_TIMEOUT";
        case DeviceErrc::CONFIG_READBACK:
            return "CONFIG_READBACK";
        case DeviceErrc::DRDY_TIMEOUT:
            return "DRDY_TIMEOUT";
        case DeviceErrc::NOT_INITIALISED:
            return "NOT_INITIALISED";
    }
    return "UNKNOWN";
}

std::string describe(const DeviceError& e) {
    if (e.code == DeviceErrc::BUS) {
        return "RM3100: " + bus::describe(e.bus);
    }
    std::string s = "RM3100 on ";
    s.append(e.bus.deviceName());
    s.append(": ");
    s.append(toString(e.code));
    switch (e.code) {
        case DeviceErrc::WRONG_REVID:
            s += ": REVID read " + hex(e.got) + ", expected " + hex(e.expected) +
                 " (wrong part, no power, or a dead bus reads 0x00/0xff)";
            break;
        case DeviceErrc::BIST_FAILED:
            s += ": BIST read " + hex(e.got) + ", expected STE|ZOK|YOK|XOK set (" +
                 hex(e.expected) + ")";
            break;
        case DeviceErrc::BIST_TIMEOUT:
            s += ": no data-ready after the self-test request";
            break;
        case DeviceErrc::CONFIG_READBACK:
            s += ": register " + hex(e.reg) + " read back " + hex(e.got) + ", wrote " +
                 hex(e.expected);
            break;
        case DeviceErrc::DRDY_TIMEOUT:
            s += ": no DRDY edge and STATUS.DRDY clear within the timeout";
            break;
        case DeviceErrc::NOT_INITIALISED:
            s += ": device faulted and re-initialisation failed";
            break;
        case DeviceErrc::BUS:
            break;
    }
    return s;
}

Error toError(const DeviceError& e) {
    switch (e.code) {
        case DeviceErrc::BUS:
            return bus::toError(e.bus, "RM3100:");
        case DeviceErrc::BIST_TIMEOUT:
        case DeviceErrc::DRDY_TIMEOUT:
            return Error{ErrorCode::TIMEOUT, describe(e)};
        default:
            return Error{ErrorCode::DEVICE_FAULT, describe(e)};
    }
}

Rm3100::Rm3100(bus::SpiBus& spi, bus::DataReadyLine& drdy, const Rm3100Config& cfg,
               bus::PowerGate* gate) noexcept
    : m_spi(spi), m_drdy(drdy), m_gate(gate), m_cfg(cfg), m_gain(gainLsbPerUt(cfg.cycleCount)) {
    const std::int64_t conv = 3 * axisConversion_ns(cfg.cycleCount);
    const std::int64_t tmrc = tmrcPeriod_ns(cfg.tmrc);
    m_period_ns = cfg.mode == Mode::CONTINUOUS ? (tmrc > conv ? tmrc : conv) : conv;
    // 1.5 periods covers the part's +-7 % (1 sigma) TMRC spread with margin; 1 ms covers the
    // kernel's edge-to-wakeup latency.
    m_timeout_ns = cfg.drdyTimeout.count() > 0 ? cfg.drdyTimeout.count()
                                               : m_period_ns + m_period_ns / 2 + 1'000'000;
    const std::uint16_t cc = cfg.cycleCount;
    // HSHAKE: compare only the DRC bits; NACK flags are status, bit 3 is fixed.
    m_checked = {{{Reg::CCX_MSB, msb(cc), 0xFF},
                  {Reg::CCX_LSB, lsb(cc), 0xFF},
                  {Reg::CCY_MSB, msb(cc), 0xFF},
                  {Reg::CCY_LSB, lsb(cc), 0xFF},
                  {Reg::CCZ_MSB, msb(cc), 0xFF},
                  {Reg::CCZ_LSB, lsb(cc), 0xFF},
                  {Reg::TMRC, cfg.tmrc, 0xFF},
                  {Reg::HSHAKE, hshake::DEFAULT, hshake::DRC0 | hshake::DRC1},
                  {Reg::BIST, 0x00, bist::STE}}};
}

DeviceError Rm3100::busError(const bus::BusError& e) noexcept {
    ++m_health.busErrors;
    DeviceError d;
    d.code = DeviceErrc::BUS;
    d.bus = e;
    return d;
}

DeviceError Rm3100::deviceError(DeviceErrc code, std::uint8_t reg, std::uint8_t got,
                                std::uint8_t expected) const noexcept {
    DeviceError d;
    d.code = code;
    d.reg = reg;
    d.got = got;
    d.expected = expected;
    d.bus = bus::BusError::make(bus::BusErrc::TRANSFER_FAILED, 0, m_spi.name());
    return d;
}

DeviceResult<void> Rm3100::readRegisters(Reg first, std::span<std::uint8_t> out) noexcept {
    if (out.empty() || out.size() > MAX_BURST) {
        return tl::unexpected(
            busError(bus::BusError::make(bus::BusErrc::INVALID_ARGUMENT, EINVAL, m_spi.name())));
    }
    std::array<std::byte, MAX_BURST + 1> tx{};
    std::array<std::byte, MAX_BURST + 1> rx{};
    tx[0] = static_cast<std::byte>(addr(first) | READ_BIT);
    const std::size_t n = out.size() + 1;
    if (auto r = m_spi.transfer(std::span<const std::byte>(tx.data(), n),
                                std::span<std::byte>(rx.data(), n));
        !r) {
        return tl::unexpected(busError(r.error()));
    }
    for (std::size_t i = 0; i < out.size(); ++i) {
        out[i] = static_cast<std::uint8_t>(rx[i + 1]);
    }
    return {};
}

DeviceResult<void> Rm3100::writeRegisters(Reg first, std::span<const std::uint8_t> data) noexcept {
    if (data.empty() || data.size() > MAX_BURST) {
        return tl::unexpected(
            busError(bus::BusError::make(bus::BusErrc::INVALID_ARGUMENT, EINVAL, m_spi.name())));
    }
    std::array<std::byte, MAX_BURST + 1> tx{};
    std::array<std::byte, MAX_BURST + 1> rx{};
    tx[0] = static_cast<std::byte>(addr(first) & ADDR_MASK);
    for (std::size_t i = 0; i < data.size(); ++i) {
        tx[i + 1] = static_cast<std::byte>(data[i]);
    }
    const std::size_t n = data.size() + 1;
    if (auto r = m_spi.transfer(std::span<const std::byte>(tx.data(), n),
                                std::span<std::byte>(rx.data(), n));
        !r) {
        return tl::unexpected(busError(r.error()));
    }
    return {};
}

DeviceResult<std::uint8_t> Rm3100::probe() noexcept {
    std::array<std::uint8_t, 1> v{};
    if (auto r = readRegisters(Reg::REVID, v); !r) {
        return tl::unexpected(r.error());
    }
    m_health.lastRevid = v[0];
    if (v[0] != REVID_EXPECTED) {
        return tl::unexpected(
            deviceError(DeviceErrc::WRONG_REVID, addr(Reg::REVID), v[0], REVID_EXPECTED));
    }
    return v[0];
}

void Rm3100::drainEdges() noexcept {
    // The kernel keeps up to 16 events per line; a stale edge would give a wrong sample time.
    for (int i = 0; i < 32; ++i) {
        auto e = m_drdy.waitEdge(std::chrono::nanoseconds(0));
        if (!e || !e->has_value()) {
            return;
        }
    }
}

DeviceResult<std::uint8_t> Rm3100::selfTest() noexcept {
    ++m_health.bistRuns;
    auto bistFail = [this](const DeviceError& e) {
        ++m_health.bistFailures;
        return tl::unexpected(e);
    };
    const std::array<std::uint8_t, 1> stop{0x00};
    const std::array<std::uint8_t, 1> noClear{hshake::NO_CLEAR};
    const std::array<std::uint8_t, 1> run{bist::RUN};
    const std::array<std::uint8_t, 1> pollXyz{poll::XYZ};
    for (auto [reg, val] :
         {std::pair{Reg::CMM, stop.data()}, std::pair{Reg::HSHAKE, noClear.data()},
          std::pair{Reg::BIST, run.data()}}) {
        if (auto r = writeRegisters(reg, std::span<const std::uint8_t>(val, 1)); !r) {
            return bistFail(r.error());
        }
    }
    drainEdges();
    if (auto r = writeRegisters(Reg::POLL, pollXyz); !r) {
        return bistFail(r.error());
    }
    auto edge = m_drdy.waitEdge(m_cfg.bistTimeout);
    if (!edge) {
        return bistFail(busError(edge.error()));
    }
    if (!edge->has_value()) {
        std::array<std::uint8_t, 1> status{};
        if (auto r = readRegisters(Reg::STATUS, status); !r) {
            return bistFail(r.error());
        }
        if ((status[0] & STATUS_DRDY) == 0) {
            return bistFail(
                deviceError(DeviceErrc::BIST_TIMEOUT, addr(Reg::STATUS), status[0], STATUS_DRDY));
        }
    }
    std::array<std::uint8_t, 1> result{};
    if (auto r = readRegisters(Reg::BIST, result); !r) {
        return bistFail(r.error());
    }
    m_health.lastBist = result[0];
    const std::array<std::uint8_t, 1> clear{0x00};
    if (auto r = writeRegisters(Reg::BIST, clear); !r) {
        return bistFail(r.error());
    }
    constexpr std::uint8_t want = bist::STE | bist::OK_MASK;
    if ((result[0] & want) != want) {
        return bistFail(deviceError(DeviceErrc::BIST_FAILED, addr(Reg::BIST), result[0], want));
    }
    return result[0];
}

DeviceResult<void> Rm3100::configure() noexcept {
    const std::uint16_t cc = m_cfg.cycleCount;
    // CMM off first: writing TMRC while CMM runs ends continuous mode anyway (manual).
    const std::array<std::uint8_t, 1> stop{0x00};
    const std::array<std::uint8_t, 6> ccs{msb(cc), lsb(cc), msb(cc), lsb(cc), msb(cc), lsb(cc)};
    const std::array<std::uint8_t, 1> tmrc{m_cfg.tmrc};
    const std::array<std::uint8_t, 1> hs{hshake::DEFAULT};
    const std::array<std::uint8_t, 1> bistOff{0x00};
    for (auto [reg, data] : {std::pair{Reg::CMM, std::span<const std::uint8_t>(stop)},
                             std::pair{Reg::CCX_MSB, std::span<const std::uint8_t>(ccs)},
                             std::pair{Reg::TMRC, std::span<const std::uint8_t>(tmrc)},
                             std::pair{Reg::HSHAKE, std::span<const std::uint8_t>(hs)},
                             std::pair{Reg::BIST, std::span<const std::uint8_t>(bistOff)}}) {
        if (auto r = writeRegisters(reg, data); !r) {
            return tl::unexpected(r.error());
        }
    }
    for (const auto& c : m_checked) {
        std::array<std::uint8_t, 1> v{};
        if (auto r = readRegisters(c.reg, v); !r) {
            return tl::unexpected(r.error());
        }
        if ((v[0] & c.mask) != (c.value & c.mask)) {
            return tl::unexpected(
                deviceError(DeviceErrc::CONFIG_READBACK, addr(c.reg), v[0], c.value));
        }
    }
    // A result read clears a DRDY left high (e.g. by the self-test, which ran with no clearing).
    std::array<std::uint8_t, 9> dummy{};
    if (auto r = readRegisters(Reg::MX, dummy); !r) {
        return tl::unexpected(r.error());
    }
    drainEdges();
    if (m_cfg.mode == Mode::CONTINUOUS) {
        const std::array<std::uint8_t, 1> start{cmm::CONTINUOUS_XYZ_DRDY};
        if (auto r = writeRegisters(Reg::CMM, start); !r) {
            return tl::unexpected(r.error());
        }
    }
    m_nextCheck = 0;
    m_haveLastSample = false;
    m_statusFallback = false;
    return {};
}

DeviceResult<void> Rm3100::init() noexcept {
    m_state = DeviceState::FAULTED;
    auto initFail = [this](const DeviceError& e) {
        ++m_health.reinitFailures;
        return tl::unexpected(e);
    };
    if (m_gate != nullptr) {
        if (auto r = m_gate->setPowered(true); !r) {
            return initFail(busError(r.error()));
        }
    }
    if (auto r = probe(); !r) {
        return initFail(r.error());
    }
    if (m_cfg.selfTestAtInit) {
        if (auto r = selfTest(); !r) {
            return initFail(r.error());
        }
    }
    if (auto r = configure(); !r) {
        return initFail(r.error());
    }
    if (m_everRunning) {
        ++m_health.reinits;
    }
    m_everRunning = true;
    m_state = DeviceState::RUNNING;
    m_health.consecutiveFailures = 0;
    return {};
}

DeviceResult<void> Rm3100::recover() noexcept {
    // Back off one timeout so a dead device is retried at a bounded rate, not in a spin.
    (void)m_drdy.waitEdge(std::chrono::nanoseconds(m_timeout_ns));
    if (m_gate != nullptr && m_everRunning) {
        if (auto r = m_gate->setPowered(false); !r) {
            ++m_health.busErrors;
        }
        (void)m_drdy.waitEdge(m_cfg.powerCycleOff);
    }
    return init();
}

tl::unexpected<DeviceError> Rm3100::failRead(const DeviceError& e) noexcept {
    ++m_health.readFailures;
    ++m_health.consecutiveFailures;
    if (m_health.consecutiveFailures >= m_cfg.maxConsecutiveFailures) {
        m_state = DeviceState::FAULTED;
    }
    return tl::unexpected(e);
}

DeviceResult<void> Rm3100::checkNextRegister(bool& upset) noexcept {
    const CheckedRegister& c = m_checked[m_nextCheck];
    m_nextCheck = (m_nextCheck + 1) % N_CHECKED;
    std::array<std::uint8_t, 1> v{};
    if (auto r = readRegisters(c.reg, v); !r) {
        return tl::unexpected(r.error());
    }
    if ((v[0] & c.mask) == (c.value & c.mask)) {
        return {};
    }
    upset = true;
    ++m_health.registerUpsets;
    ++m_health.reconfigures;
    return configure();
}

DeviceResult<void> Rm3100::stampFromEdge(Sample& s, std::int64_t edge_ns) noexcept {
    s.sampleTime_ns = edge_ns;
    // Queued edges from a stalled reader: keep the newest (bounded by the kernel's 16).
    for (int i = 0; i < 16; ++i) {
        auto more = m_drdy.waitEdge(std::chrono::nanoseconds(0));
        if (!more) {
            return tl::unexpected(busError(more.error()));
        }
        if (!more->has_value()) {
            break;
        }
        s.sampleTime_ns = (*more)->t_ns;
    }
    if (m_cfg.mode == Mode::CONTINUOUS) {
        // DRDY stays high while unread, so later conversions raise no edge: if the edge is
        // older than a period, the data we read is newer than it.
        const std::int64_t age = m_drdy.now_ns() - s.sampleTime_ns;
        if (age >= m_period_ns) {
            s.sampleTime_ns += (age / m_period_ns) * m_period_ns;
            s.flags |= sample_flag::TIME_ESTIMATED;
        }
    }
    m_statusFallback = false;
    return {};
}

DeviceResult<bool> Rm3100::statusReady() noexcept {
    std::array<std::uint8_t, 1> status{};
    if (auto r = readRegisters(Reg::STATUS, status); !r) {
        return tl::unexpected(r.error());
    }
    return (status[0] & STATUS_DRDY) != 0;
}

DeviceResult<void> Rm3100::waitForData(Sample& s) noexcept {
    const std::int64_t start = m_drdy.now_ns();
    const std::int64_t deadline = start + m_timeout_ns;
    if (!m_statusFallback) {
        auto edge = m_drdy.waitEdge(std::chrono::nanoseconds(m_timeout_ns));
        if (!edge) {
            return tl::unexpected(busError(edge.error()));
        }
        if (edge->has_value()) {
            return stampFromEdge(s, (*edge)->t_ns);
        }
        ++m_health.drdyTimeouts;
        auto ready = statusReady();
        if (!ready) {
            return tl::unexpected(ready.error());
        }
        if (!*ready) {
            return tl::unexpected(
                deviceError(DeviceErrc::DRDY_TIMEOUT, addr(Reg::STATUS), 0, STATUS_DRDY));
        }
        // The line is silent but the part converts: poll STATUS from now on, at the sample
        // rate, and go back to edges as soon as one arrives.
        m_statusFallback = true;
    } else {
        // Fallback: sleep (on the line, so a returning edge wakes us) until the sample is due,
        // then poll STATUS every period/8 up to the timeout: at most ~14 polls per sample.
        // Polling from one step before the due time makes the stamp converge to within one
        // step (period/8) after the conversion, and keeps it there.
        const std::int64_t step = m_period_ns / 8 > 0 ? m_period_ns / 8 : 1;
        std::int64_t due = (m_cfg.mode == Mode::CONTINUOUS && m_haveLastSample)
                               ? m_lastSampleTime_ns + m_period_ns - step
                               : start + m_period_ns;
        for (;;) {
            const std::int64_t now = m_drdy.now_ns();
            std::int64_t wait = (due < deadline ? due : deadline) - now;
            wait = wait > 0 ? wait : 0;
            auto edge = m_drdy.waitEdge(std::chrono::nanoseconds(wait));
            if (!edge) {
                return tl::unexpected(busError(edge.error()));
            }
            if (edge->has_value()) {
                return stampFromEdge(s, (*edge)->t_ns);
            }
            auto ready = statusReady();
            if (!ready) {
                return tl::unexpected(ready.error());
            }
            if (*ready) {
                break;
            }
            if (m_drdy.now_ns() >= deadline) {
                ++m_health.drdyTimeouts;
                m_statusFallback = false;
                return tl::unexpected(
                    deviceError(DeviceErrc::DRDY_TIMEOUT, addr(Reg::STATUS), 0, STATUS_DRDY));
            }
            due = m_drdy.now_ns() + step;
        }
    }
    ++m_health.statusPollSamples;
    s.flags |= sample_flag::FROM_STATUS_POLL;
    s.sampleTime_ns = m_drdy.now_ns();
    return {};
}

DeviceResult<Sample> Rm3100::read() noexcept {
    if (m_state != DeviceState::RUNNING) {
        const bool wasFaulted = m_state == DeviceState::FAULTED;
        auto r = wasFaulted ? recover() : init();
        if (!r) {
            ++m_health.readFailures;
            DeviceError e = r.error();
            if (wasFaulted && e.code != DeviceErrc::BUS) {
                e.code = e.code == DeviceErrc::WRONG_REVID ? e.code : DeviceErrc::NOT_INITIALISED;
            }
            return tl::unexpected(e);
        }
    }
    return readOnce();
}

DeviceResult<Sample> Rm3100::readOnce() noexcept {
    Sample s;
    if (m_cfg.mode == Mode::POLL) {
        const std::array<std::uint8_t, 1> pollXyz{poll::XYZ};
        if (auto r = writeRegisters(Reg::POLL, pollXyz); !r) {
            return failRead(r.error());
        }
    }
    if (auto w = waitForData(s); !w) {
        return failRead(w.error());
    }
    std::array<std::uint8_t, 9> raw{};
    if (auto r = readRegisters(Reg::MX, raw); !r) {
        return failRead(r.error());
    }
    for (std::size_t axis = 0; axis < 3; ++axis) {
        const std::int32_t c = decodeS24(raw[3 * axis], raw[3 * axis + 1], raw[3 * axis + 2]);
        s.counts[axis] = c;
        s.field_S_nT[axis] = static_cast<double>(c) / m_gain * units::NT_PER_UT;
        if (c == COUNTS_MAX || c == COUNTS_MIN) {
            s.flags |= sample_flag::SATURATED;
        }
    }
    bool upset = false;
    if (auto r = checkNextRegister(upset); !r) {
        return failRead(r.error());
    }
    if (upset) {
        s.flags |= sample_flag::REGISTER_UPSET;
    }
    if (m_cfg.mode == Mode::CONTINUOUS && m_haveLastSample) {
        const std::int64_t gap = s.sampleTime_ns - m_lastSampleTime_ns;
        if (gap > m_period_ns + m_period_ns / 2) {
            const std::int64_t periods = (gap + m_period_ns / 2) / m_period_ns;
            m_health.missedSamples += static_cast<std::uint64_t>(periods > 1 ? periods - 1 : 0);
            s.flags |= sample_flag::GAP;
        }
    }
    m_lastSampleTime_ns = s.sampleTime_ns;
    m_haveLastSample = !upset;  // a reconfigure restarts the sequence
    if ((s.flags & sample_flag::SATURATED) != 0) {
        ++m_health.saturatedSamples;
    }
    ++m_health.samples;
    m_health.consecutiveFailures = 0;
    s.seq = ++m_seq;
    return s;
}

}  // namespace magcal::rm3100
