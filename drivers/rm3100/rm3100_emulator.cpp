// SPDX-License-Identifier: Apache-2.0
#include "rm3100/rm3100_emulator.hpp"

#include <poll.h>
#include <sys/eventfd.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <utility>

#include "core/units.hpp"

namespace magcal::rm3100 {

namespace {

constexpr std::int64_t NEVER = std::numeric_limits<std::int64_t>::max();
constexpr std::int64_t NS_PER_S = 1'000'000'000;

std::int64_t monotonicNow_ns() noexcept {
    timespec ts{};
    ::clock_gettime(CLOCK_MONOTONIC, &ts);
    return static_cast<std::int64_t>(ts.tv_sec) * NS_PER_S + ts.tv_nsec;
}

bool isResultReg(std::uint8_t a) noexcept {
    return a >= addr(Reg::MX) && a <= addr(Reg::MZ) + 2;
}

/// Registers a write is accepted by (manual register map); others raise NACK0.
bool isWritable(std::uint8_t a) noexcept {
    return a == addr(Reg::POLL) || a == addr(Reg::CMM) ||
           (a >= addr(Reg::CCX_MSB) && a <= addr(Reg::CCZ_LSB)) || a == addr(Reg::TMRC) ||
           (a >= addr(Reg::ALLX) && a <= addr(Reg::ADLZ)) || a == addr(Reg::BIST) ||
           a == addr(Reg::HSHAKE);
}

/// "No relevance" bytes: deterministic and never 0x00 (platform-notes §7, item 1).
std::uint8_t filler(std::uint8_t a) noexcept {
    return static_cast<std::uint8_t>((a * 37U + 11U) | 0x01U);
}

}  // namespace

Result<std::unique_ptr<Rm3100Emulator>> Rm3100Emulator::create(const EmulatorConfig& cfg,
                                                               FieldFunction field) {
    if (!(cfg.speed > 0.0) || !std::isfinite(cfg.speed)) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    "emulator speed " + std::to_string(cfg.speed) + " must be a finite number > 0");
    }
    if (!(cfg.noise_nT >= 0.0) || cfg.bistDuration_ns <= 0) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    "emulator noise_nT must be >= 0 and bistDuration_ns > 0");
    }
    const int fd = ::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK | EFD_SEMAPHORE);
    if (fd < 0) {
        const int err = errno;
        return fail(ErrorCode::IO_ERROR, std::string("emulator eventfd: ") + std::strerror(err));
    }
    return std::unique_ptr<Rm3100Emulator>(new Rm3100Emulator(cfg, std::move(field), fd));
}

Rm3100Emulator::Rm3100Emulator(const EmulatorConfig& cfg, FieldFunction field, int eventFd) noexcept
    : m_cfg(cfg), m_field(std::move(field)), m_eventFd(eventFd), m_rng(cfg.seed) {
    m_realStart_ns = monotonicNow_ns();
    reset();
}

Rm3100Emulator::~Rm3100Emulator() {
    if (m_eventFd >= 0) {
        ::close(m_eventFd);
    }
}

void Rm3100Emulator::reset() noexcept {
    m_reg.fill(0);
    for (int axis = 0; axis < 3; ++axis) {
        m_reg[static_cast<std::size_t>(addr(Reg::CCX_MSB) + 2 * axis)] =
            static_cast<std::uint8_t>(CC_RESET >> 8);
        m_reg[static_cast<std::size_t>(addr(Reg::CCX_LSB) + 2 * axis)] =
            static_cast<std::uint8_t>(CC_RESET & 0xFF);
    }
    m_reg[addr(Reg::TMRC)] = TMRC_RESET;
    m_reg[addr(Reg::HSHAKE)] = hshake::DEFAULT;
    m_drdy = false;
    m_cmmActive = false;
    m_conv = Conv::NONE;
    m_convAxes = 0;
    m_convEnd_ns = NEVER;
    // Drain the eventfd and the queue: edges from before the reset are gone.
    std::uint64_t v = 0;
    while (m_edgeCount > 0 && ::read(m_eventFd, &v, sizeof v) == static_cast<ssize_t>(sizeof v)) {
        --m_edgeCount;
    }
    m_edgeCount = 0;
    m_edgeHead = 0;
}

std::int64_t Rm3100Emulator::now_ns() const noexcept {
    if (m_cfg.timeMode == TimeMode::REAL_TIME) {
        const double dt = static_cast<double>(monotonicNow_ns() - m_realStart_ns) * m_cfg.speed;
        const auto t = static_cast<std::int64_t>(dt);
        return t > m_now_ns ? t : m_now_ns;
    }
    return m_now_ns;
}

std::int64_t Rm3100Emulator::nextConversionEnd_ns() const noexcept {
    return m_conv != Conv::NONE ? m_convEnd_ns : NEVER;
}

void Rm3100Emulator::syncRealTime() noexcept {
    if (m_cfg.timeMode == TimeMode::REAL_TIME) {
        advanceInternal(now_ns());
    }
}

void Rm3100Emulator::advance(std::int64_t dt_ns) noexcept {
    if (dt_ns > 0) {
        advanceInternal(m_now_ns + dt_ns);
    }
}

void Rm3100Emulator::advanceTo(std::int64_t t_ns) noexcept {
    advanceInternal(t_ns);
}

void Rm3100Emulator::advanceInternal(std::int64_t t_ns) noexcept {
    if (t_ns <= m_now_ns) {
        return;
    }
    while (m_conv != Conv::NONE && m_convEnd_ns <= t_ns) {
        complete(m_convEnd_ns);
        // A reader that stalls for many periods: skip whole periods arithmetically, so the
        // cost stays bounded. Every skipped conversion finds DRDY high: an overrun.
        if (m_conv == Conv::CMM && m_drdy) {
            const std::int64_t p = cmmPeriod_ns(false);
            if (t_ns - m_convEnd_ns > 4 * p) {
                const std::int64_t k = (t_ns - m_convEnd_ns) / p - 1;
                m_convEnd_ns += k * p;
                m_stats.conversions += static_cast<std::uint64_t>(k);
                m_stats.overruns += static_cast<std::uint64_t>(k);
            }
        }
    }
    m_now_ns = t_ns;
}

std::uint16_t Rm3100Emulator::cc(int axis) const noexcept {
    const auto i = static_cast<std::size_t>(addr(Reg::CCX_MSB) + 2 * axis);
    return static_cast<std::uint16_t>((m_reg[i] << 8) | m_reg[i + 1]);
}

double Rm3100Emulator::axisGain(int axis) const noexcept {
    // The chip accepts any CC; the gain model is only fitted for 50..400, so clamp to it.
    std::uint16_t c = cc(axis);
    c = c < CC_MIN ? CC_MIN : (c > CC_MAX ? CC_MAX : c);
    return gainLsbPerUt(c);
}

std::int64_t Rm3100Emulator::axesConversion_ns(std::uint8_t axisBits) const noexcept {
    std::int64_t t = 0;
    for (int axis = 0; axis < 3; ++axis) {
        if ((axisBits & (0x10U << axis)) != 0) {
            std::uint16_t c = cc(axis);
            c = c == 0 ? 1 : c;
            t += axisConversion_ns(c);
        }
    }
    return t;
}

std::int64_t Rm3100Emulator::cmmPeriod_ns(bool withJitter) noexcept {
    double p = static_cast<double>(tmrcPeriod_ns(m_reg[addr(Reg::TMRC)])) * m_faults.clockScale;
    if (withJitter && m_faults.periodJitter > 0.0) {
        double j = m_faults.periodJitter * m_gauss(m_rng);
        j = j < -0.5 ? -0.5 : (j > 0.5 ? 0.5 : j);
        p *= 1.0 + j;
    }
    const auto tmrc = static_cast<std::int64_t>(p);
    const std::int64_t conv = axesConversion_ns(m_reg[addr(Reg::CMM)] & cmm::XYZ);
    return tmrc > conv ? tmrc : conv;  // capped by the CC-limited maximum rate
}

void Rm3100Emulator::setDrdy(std::int64_t t_ns) noexcept {
    if (m_drdy) {
        return;
    }
    m_drdy = true;
    if (m_faults.drdy != EmulatorFaults::Drdy::NONE) {
        return;  // the pin is stuck: STATUS.DRDY works, the line does not move
    }
    if (m_edgeCount == EDGE_QUEUE) {
        ++m_stats.edgesDropped;
        return;
    }
    m_edges[(m_edgeHead + m_edgeCount) % EDGE_QUEUE] = t_ns;
    ++m_edgeCount;
    ++m_stats.edges;
    const std::uint64_t one = 1;
    (void)::write(m_eventFd, &one, sizeof one);
}

void Rm3100Emulator::latch(std::uint8_t axes, std::int64_t t_ns) noexcept {
    Field3 b{0.0, 0.0, 0.0};
    if (m_field) {
        b = m_field(static_cast<double>(t_ns) / static_cast<double>(NS_PER_S));
    }
    for (int axis = 0; axis < 3; ++axis) {
        if ((axes & (0x10U << axis)) == 0) {
            continue;
        }
        double nT = b[static_cast<std::size_t>(axis)];
        if (m_cfg.noise_nT > 0.0) {
            nT += m_cfg.noise_nT * m_gauss(m_rng);
        }
        const double counts = std::round(nT / units::NT_PER_UT * axisGain(axis));
        std::int32_t c = 0;
        if (!(counts < static_cast<double>(COUNTS_MAX))) {  // also catches NaN
            c = COUNTS_MAX;
            ++m_stats.saturations;
        } else if (counts < static_cast<double>(COUNTS_MIN)) {
            c = COUNTS_MIN;
            ++m_stats.saturations;
        } else {
            c = static_cast<std::int32_t>(counts);
        }
        const auto u = static_cast<std::uint32_t>(c);
        const auto base = static_cast<std::size_t>(addr(Reg::MX) + 3 * axis);
        m_reg[base] = static_cast<std::uint8_t>((u >> 16) & 0xFFU);
        m_reg[base + 1] = static_cast<std::uint8_t>((u >> 8) & 0xFFU);
        m_reg[base + 2] = static_cast<std::uint8_t>(u & 0xFFU);
    }
}

void Rm3100Emulator::complete(std::int64_t t_ns) noexcept {
    m_now_ns = t_ns > m_now_ns ? t_ns : m_now_ns;
    switch (m_conv) {
        case Conv::POLL:
            latch(m_convAxes, t_ns);
            ++m_stats.conversions;
            m_conv = Conv::NONE;
            m_convEnd_ns = NEVER;
            if (m_drdy) {
                ++m_stats.overruns;
            }
            setDrdy(t_ns);
            break;
        case Conv::BIST: {
            std::uint8_t ok = 0;
            if ((m_faults.bistFailMask & 0x01U) == 0)
                ok |= bist::XOK;
            if ((m_faults.bistFailMask & 0x02U) == 0)
                ok |= bist::YOK;
            if ((m_faults.bistFailMask & 0x04U) == 0)
                ok |= bist::ZOK;
            m_reg[addr(Reg::BIST)] =
                static_cast<std::uint8_t>((m_reg[addr(Reg::BIST)] & ~bist::OK_MASK) | ok);
            m_conv = Conv::NONE;
            m_convEnd_ns = NEVER;
            setDrdy(t_ns);
            break;
        }
        case Conv::CMM: {
            const std::uint8_t c = m_reg[addr(Reg::CMM)];
            latch(c & cmm::XYZ, t_ns);
            ++m_stats.conversions;
            if (m_drdy) {
                ++m_stats.overruns;
            }
            // DRDM 00 ties DRDY to the alarm, which we never raise; 01 and 10 both end a full
            // sequence here because the axes are latched together (per-axis timing [I]).
            if ((c & cmm::DRDM_MASK) != cmm::DRDM_ALARM) {
                setDrdy(t_ns);
            }
            m_convEnd_ns = t_ns + cmmPeriod_ns(true);
            break;
        }
        case Conv::NONE:
            break;
    }
}

void Rm3100Emulator::nack(std::uint8_t bit) noexcept {
    m_reg[addr(Reg::HSHAKE)] |= bit;
    ++m_stats.nacks;
}

void Rm3100Emulator::startPoll(std::uint8_t axes) noexcept {
    if (m_cmmActive) {
        nack(hshake::NACK1);
        return;
    }
    m_drdy = false;  // a new measurement clears DRDY [I]
    if ((m_reg[addr(Reg::BIST)] & bist::STE) != 0) {
        ++m_stats.bistRuns;
        m_reg[addr(Reg::BIST)] &= static_cast<std::uint8_t>(~bist::OK_MASK);
        m_conv = Conv::BIST;
        m_convEnd_ns = m_now_ns + m_cfg.bistDuration_ns;
        return;
    }
    if (axes == 0) {
        return;
    }
    m_conv = Conv::POLL;
    m_convAxes = axes;
    m_convEnd_ns = m_now_ns + axesConversion_ns(axes);
}

void Rm3100Emulator::startCmm() noexcept {
    const std::uint8_t c = m_reg[addr(Reg::CMM)];
    if ((c & cmm::START) == 0 || (c & cmm::XYZ) == 0) {
        stopCmm();
        return;
    }
    if (m_conv == Conv::POLL || m_conv == Conv::BIST) {
        nack(hshake::NACK1);
        m_reg[addr(Reg::CMM)] &= static_cast<std::uint8_t>(~cmm::START);
        return;
    }
    m_drdy = false;
    m_cmmActive = true;
    m_conv = Conv::CMM;
    m_convEnd_ns = m_now_ns + cmmPeriod_ns(true);
}

void Rm3100Emulator::stopCmm() noexcept {
    m_reg[addr(Reg::CMM)] &= static_cast<std::uint8_t>(~cmm::START);
    m_cmmActive = false;
    if (m_conv == Conv::CMM) {
        m_conv = Conv::NONE;
        m_convEnd_ns = NEVER;
    }
}

std::uint8_t Rm3100Emulator::readReg(std::uint8_t a, bool& touchedResults) noexcept {
    if (a == addr(Reg::CMM)) {
        const std::uint8_t v = m_reg[a];
        stopCmm();  // reading CMM ends continuous mode (manual)
        return v;
    }
    if (isResultReg(a)) {
        touchedResults = true;
        if (m_conv == Conv::POLL) {
            nack(hshake::NACK2);
        }
        return m_reg[a];
    }
    if (a == addr(Reg::STATUS)) {
        // Bits 0-6 are indeterminate on the part: make them vary so a driver must mask them.
        return static_cast<std::uint8_t>((m_drdy ? STATUS_DRDY : 0U) |
                                         (m_stats.conversions & 0x7FU));
    }
    if (a == addr(Reg::BIST)) {
        const std::uint8_t v = m_reg[a];
        return (v & bist::STE) != 0 ? v : static_cast<std::uint8_t>(v & ~bist::OK_MASK);
    }
    if (a == addr(Reg::REVID)) {
        return m_faults.revid;
    }
    if (a == addr(Reg::HSHAKE)) {
        return static_cast<std::uint8_t>(m_reg[a] | hshake::FIXED);
    }
    if (isWritable(a)) {
        return m_reg[a];
    }
    return filler(a);
}

void Rm3100Emulator::writeReg(std::uint8_t a, std::uint8_t v) noexcept {
    if ((m_reg[addr(Reg::HSHAKE)] & hshake::DRC0) != 0) {
        m_drdy = false;
    }
    if (!isWritable(a)) {
        nack(hshake::NACK0);
        return;
    }
    if (a == addr(Reg::HSHAKE)) {
        // DRC bits are writable; bit 3 reads 1; a write clears the NACK flags [I].
        m_reg[a] = static_cast<std::uint8_t>((v & (hshake::DRC0 | hshake::DRC1)) | hshake::FIXED);
        return;
    }
    if (a == addr(Reg::BIST)) {
        m_reg[a] = static_cast<std::uint8_t>((v & static_cast<std::uint8_t>(~bist::OK_MASK)) |
                                             (m_reg[a] & bist::OK_MASK));
        return;
    }
    m_reg[a] = v;
    if (a == addr(Reg::POLL)) {
        startPoll(v & poll::XYZ);
    } else if (a == addr(Reg::CMM)) {
        startCmm();
    } else if (a == addr(Reg::TMRC) && m_cmmActive) {
        stopCmm();  // writing TMRC ends continuous mode (manual, as quoted in platform-notes §7)
    }
}

bus::BusResult<void> Rm3100Emulator::transfer(std::span<const std::byte> tx,
                                              std::span<std::byte> rx) noexcept {
    if (tx.size() != rx.size() || tx.empty()) {
        return tl::unexpected(bus::BusError::make(bus::BusErrc::INVALID_ARGUMENT, EINVAL, name()));
    }
    syncRealTime();
    ++m_stats.transfers;
    if (m_cfg.timeMode == TimeMode::SIMULATED && m_cfg.spiClock_hz > 0) {
        advanceInternal(m_now_ns +
                        static_cast<std::int64_t>(tx.size()) * 8 * NS_PER_S / m_cfg.spiClock_hz);
    }
    const bool chipSees = m_powered && m_faults.bus == EmulatorFaults::Bus::OK;
    if (chipSees) {
        const auto cmd = static_cast<std::uint8_t>(tx[0]);
        const bool isRead = (cmd & READ_BIT) != 0;
        std::uint8_t a = cmd & ADDR_MASK;
        bool touchedResults = false;
        rx[0] = std::byte{0x00};
        for (std::size_t i = 1; i < tx.size(); ++i) {
            if (isRead) {
                rx[i] = static_cast<std::byte>(readReg(a, touchedResults));
            } else {
                writeReg(a, static_cast<std::uint8_t>(tx[i]));
                rx[i] = std::byte{0x00};
            }
            a = static_cast<std::uint8_t>((a + 1U) & ADDR_MASK);
        }
        if (touchedResults && (m_reg[addr(Reg::HSHAKE)] & hshake::DRC1) != 0) {
            m_drdy = false;
        }
    } else {
        const std::byte dead = (m_powered && m_faults.bus == EmulatorFaults::Bus::DEAD_ONES)
                                   ? std::byte{0xFF}
                                   : std::byte{0x00};
        for (auto& b : rx) {
            b = dead;
        }
    }
    if (m_faults.misoBitFlipProbability > 0.0) {
        for (auto& b : rx) {
            for (int bit = 0; bit < 8; ++bit) {
                if (m_uniform(m_rng) < m_faults.misoBitFlipProbability) {
                    b ^= static_cast<std::byte>(1U << bit);
                    ++m_stats.bitFlips;
                }
            }
        }
    }
    return {};
}

bus::BusResult<std::optional<bus::EdgeEvent>> Rm3100Emulator::waitEdge(
    std::chrono::nanoseconds timeout) noexcept {
    syncRealTime();
    const std::int64_t deadline = m_now_ns + (timeout.count() > 0 ? timeout.count() : 0);
    for (;;) {
        if (m_edgeCount > 0) {
            std::uint64_t v = 0;
            (void)::read(m_eventFd, &v, sizeof v);  // EFD_SEMAPHORE: one edge per read
            const std::int64_t t = m_edges[m_edgeHead];
            m_edgeHead = (m_edgeHead + 1) % EDGE_QUEUE;
            --m_edgeCount;
            return std::optional<bus::EdgeEvent>(bus::EdgeEvent{t});
        }
        if (m_now_ns >= deadline) {
            return std::optional<bus::EdgeEvent>{};
        }
        const std::int64_t wake =
            (m_conv != Conv::NONE && m_convEnd_ns < deadline) ? m_convEnd_ns : deadline;
        if (m_cfg.timeMode == TimeMode::SIMULATED) {
            advanceInternal(wake);
            continue;
        }
        const double realWait_ns = static_cast<double>(wake - m_now_ns) / m_cfg.speed;
        const auto w = static_cast<std::int64_t>(realWait_ns) + 1;
        timespec ts{};
        ts.tv_sec = static_cast<time_t>(w / NS_PER_S);
        ts.tv_nsec = static_cast<long>(w % NS_PER_S);
        pollfd p{m_eventFd, POLLIN, 0};
        if (::ppoll(&p, 1, &ts, nullptr) < 0 && errno != EINTR) {
            return tl::unexpected(
                bus::BusError::make(bus::BusErrc::TRANSFER_FAILED, errno, name()));
        }
        advanceInternal(wake > now_ns() ? now_ns() : wake);
        if (now_ns() >= wake) {
            advanceInternal(wake);
        }
    }
}

bus::BusResult<void> Rm3100Emulator::setPowered(bool on) noexcept {
    syncRealTime();
    if (on && !m_powered) {
        m_powered = true;
        reset();
    } else if (!on) {
        m_powered = false;
        m_conv = Conv::NONE;
        m_convEnd_ns = NEVER;
        m_cmmActive = false;
        m_drdy = false;
    }
    return {};
}

void Rm3100Emulator::upsetRegister(std::uint8_t address, std::uint8_t xorMask) noexcept {
    const std::uint8_t a = address & ADDR_MASK;
    m_reg[a] ^= xorMask;
    if (a == addr(Reg::CMM) && m_cmmActive && (m_reg[a] & cmm::START) == 0) {
        stopCmm();
    }
}

std::uint8_t Rm3100Emulator::peekRegister(std::uint8_t address) const noexcept {
    return m_reg[address & ADDR_MASK];
}

}  // namespace magcal::rm3100
