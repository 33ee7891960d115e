// SPDX-License-Identifier: Apache-2.0
#include "bus/linux_gpiod.hpp"

#include <gpiod.h>
#include <time.h>

#include <cerrno>
#include <charconv>
#include <utility>

namespace magcal::bus {

namespace {

constexpr std::int64_t NS_PER_S = 1'000'000'000;

int biasFlags(LineBias bias) noexcept {
    switch (bias) {
        case LineBias::DISABLE:
            return GPIOD_LINE_REQUEST_FLAG_BIAS_DISABLE;
        case LineBias::PULL_DOWN:
            return GPIOD_LINE_REQUEST_FLAG_BIAS_PULL_DOWN;
        case LineBias::PULL_UP:
            return GPIOD_LINE_REQUEST_FLAG_BIAS_PULL_UP;
        case LineBias::AS_IS:
            break;
    }
    return 0;
}

/// Open the chip (path, name, number or label: gpiod_chip_open_lookup) and find the line by
/// offset or by name. On failure the chip is closed and errno is returned.
struct ChipLine {
    gpiod_chip* chip{nullptr};
    gpiod_line* line{nullptr};
    int err{0};
    bool chipMissing{false};
};

ChipLine openChipLine(const LineSpec& spec) noexcept {
    ChipLine r;
    errno = 0;
    r.chip = ::gpiod_chip_open_lookup(spec.chip.c_str());
    if (r.chip == nullptr) {
        r.err = errno != 0 ? errno : ENOENT;
        r.chipMissing = true;
        return r;
    }
    unsigned offset = 0;
    const char* first = spec.line.data();
    const char* last = first + spec.line.size();
    const auto [ptr, ec] = std::from_chars(first, last, offset);
    errno = 0;
    if (ec == std::errc() && ptr == last) {
        r.line = ::gpiod_chip_get_line(r.chip, offset);
    } else {
        r.line = ::gpiod_chip_find_line(r.chip, spec.line.c_str());
    }
    if (r.line == nullptr) {
        r.err = errno != 0 ? errno : ENOENT;
        ::gpiod_chip_close(r.chip);
        r.chip = nullptr;
    }
    return r;
}

std::string specName(const LineSpec& spec) {
    return spec.chip + ":" + spec.line;
}

}  // namespace

BusResult<LineSpec> parseLineSpec(std::string_view text) {
    const auto colon = text.rfind(':');
    if (colon == std::string_view::npos || colon == 0 || colon + 1 >= text.size()) {
        return tl::unexpected(BusError::make(BusErrc::INVALID_ARGUMENT, EINVAL, text));
    }
    return LineSpec{std::string(text.substr(0, colon)), std::string(text.substr(colon + 1))};
}

GpiodDataReadyLine::GpiodDataReadyLine(gpiod_chip* chip, gpiod_line* line,
                                       std::string name) noexcept
    : m_chip(chip), m_line(line), m_name(std::move(name)) {}

GpiodDataReadyLine::~GpiodDataReadyLine() {
    if (m_line != nullptr) {
        ::gpiod_line_release(m_line);
    }
    if (m_chip != nullptr) {
        ::gpiod_chip_close(m_chip);
    }
}

BusResult<std::unique_ptr<GpiodDataReadyLine>> GpiodDataReadyLine::open(const LineSpec& spec,
                                                                        LineBias bias,
                                                                        const char* consumer) {
    std::string name = specName(spec);
    ChipLine cl = openChipLine(spec);
    if (cl.chip == nullptr) {
        return tl::unexpected(BusError::make(classifyOpenErrno(cl.err), cl.err, name));
    }
    errno = 0;
    if (::gpiod_line_request_rising_edge_events_flags(cl.line, consumer, biasFlags(bias)) < 0) {
        const int err = errno;
        ::gpiod_chip_close(cl.chip);
        const BusErrc code = err == EBUSY ? BusErrc::BUSY : BusErrc::CONFIG_FAILED;
        return tl::unexpected(BusError::make(code, err, name));
    }
    return std::unique_ptr<GpiodDataReadyLine>(
        new GpiodDataReadyLine(cl.chip, cl.line, std::move(name)));
}

BusResult<std::optional<EdgeEvent>> GpiodDataReadyLine::waitEdge(
    std::chrono::nanoseconds timeout) noexcept {
    const std::int64_t ns = timeout.count() < 0 ? 0 : timeout.count();
    timespec to{};
    to.tv_sec = static_cast<time_t>(ns / NS_PER_S);
    to.tv_nsec = static_cast<long>(ns % NS_PER_S);
    const int r = ::gpiod_line_event_wait(m_line, &to);  // 1 event, 0 timeout, -1 error
    if (r < 0) {
        return tl::unexpected(BusError::make(BusErrc::TRANSFER_FAILED, errno, m_name));
    }
    if (r == 0) {
        return std::optional<EdgeEvent>{};
    }
    gpiod_line_event ev{};
    if (::gpiod_line_event_read(m_line, &ev) < 0) {
        return tl::unexpected(BusError::make(BusErrc::TRANSFER_FAILED, errno, m_name));
    }
    return std::optional<EdgeEvent>(
        EdgeEvent{static_cast<std::int64_t>(ev.ts.tv_sec) * NS_PER_S + ev.ts.tv_nsec});
}

int GpiodDataReadyLine::fd() const noexcept {
    return ::gpiod_line_event_get_fd(m_line);
}

std::int64_t GpiodDataReadyLine::now_ns() const noexcept {
    timespec ts{};
    ::clock_gettime(CLOCK_MONOTONIC, &ts);
    return static_cast<std::int64_t>(ts.tv_sec) * NS_PER_S + ts.tv_nsec;
}

GpiodPowerGate::GpiodPowerGate(gpiod_chip* chip, gpiod_line* line, std::string name) noexcept
    : m_chip(chip), m_line(line), m_name(std::move(name)) {}

GpiodPowerGate::~GpiodPowerGate() {
    if (m_line != nullptr) {
        ::gpiod_line_release(m_line);
    }
    if (m_chip != nullptr) {
        ::gpiod_chip_close(m_chip);
    }
}

BusResult<std::unique_ptr<GpiodPowerGate>> GpiodPowerGate::open(const LineSpec& spec,
                                                                bool activeLow, bool initialOn,
                                                                const char* consumer) {
    std::string name = specName(spec);
    ChipLine cl = openChipLine(spec);
    if (cl.chip == nullptr) {
        return tl::unexpected(BusError::make(classifyOpenErrno(cl.err), cl.err, name));
    }
    const int flags = activeLow ? GPIOD_LINE_REQUEST_FLAG_ACTIVE_LOW : 0;
    errno = 0;
    // With ACTIVE_LOW the library inverts: logical 1 == powered in both cases.
    if (::gpiod_line_request_output_flags(cl.line, consumer, flags, initialOn ? 1 : 0) < 0) {
        const int err = errno;
        ::gpiod_chip_close(cl.chip);
        const BusErrc code = err == EBUSY ? BusErrc::BUSY : BusErrc::CONFIG_FAILED;
        return tl::unexpected(BusError::make(code, err, name));
    }
    return std::unique_ptr<GpiodPowerGate>(new GpiodPowerGate(cl.chip, cl.line, std::move(name)));
}

BusResult<void> GpiodPowerGate::setPowered(bool on) noexcept {
    if (::gpiod_line_set_value(m_line, on ? 1 : 0) < 0) {
        return tl::unexpected(BusError::make(BusErrc::TRANSFER_FAILED, errno, m_name));
    }
    return {};
}

}  // namespace magcal::bus
