// SPDX-License-Identifier: Apache-2.0
#include "app/health.hpp"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>

#include <systemd/sd-daemon.h>

namespace magcal::daemon {
namespace {
constexpr std::size_t STATUS_MAX = 200;
}  // namespace

Notifier::Notifier() {
    const char* sock = std::getenv("NOTIFY_SOCKET");
    m_enabled = sock != nullptr && sock[0] != '\0';
    std::uint64_t usec = 0;
    if (sd_watchdog_enabled(0, &usec) > 0) {
        m_watchdogUsec = usec;
    }
}

std::string Notifier::sanitise(std::string_view status) {
    std::string s(status.substr(0, STATUS_MAX));
    for (char& c : s) {
        if (c == '\n' || c == '\r') {
            c = ' ';
        }
    }
    return s;
}

Result<void> Notifier::send(const char* message) noexcept {
    if (!m_enabled) {
        return {};
    }
    const int r = sd_notify(0, message);
    if (r < 0) {
        return fail(ErrorCode::IO_ERROR, std::string("sd_notify failed: ") + std::strerror(-r));
    }
    if (r > 0) {
        ++m_sent;
    }
    return {};
}

Result<void> Notifier::ready(std::string_view status) {
    return send(("READY=1\nSTATUS=" + sanitise(status)).c_str());
}

Result<void> Notifier::status(std::string_view status) {
    return send(("STATUS=" + sanitise(status)).c_str());
}

Result<void> Notifier::watchdog() noexcept {
    return send("WATCHDOG=1");
}

Result<void> Notifier::reloading() {
    return send("RELOADING=1");
}

Result<void> Notifier::stopping(std::string_view status) {
    return send(("STOPPING=1\nSTATUS=" + sanitise(status)).c_str());
}

Result<void> Notifier::failure(int errnoValue, std::string_view status) {
    return send(("ERRNO=" + std::to_string(errnoValue) + "\nSTATUS=" + sanitise(status)).c_str());
}

WatchdogPolicy::WatchdogPolicy(std::uint64_t watchdogUsec, double maxSampleGap_s) noexcept
    : m_petInterval_s(static_cast<double>(watchdogUsec) * 1e-6 / 2.0),
      m_maxSampleGap_s(maxSampleGap_s),
      m_lastPet_s(std::numeric_limits<double>::quiet_NaN()),
      m_lastSample_s(std::numeric_limits<double>::quiet_NaN()) {}

bool WatchdogPolicy::onSample(double now_s) noexcept {
    m_lastSample_s = now_s;
    if (m_petInterval_s <= 0.0) {
        return false;
    }
    // First pet, due pet, or a clock that went backwards (resynchronise rather than go silent).
    if (std::isnan(m_lastPet_s) || now_s - m_lastPet_s >= m_petInterval_s || now_s < m_lastPet_s) {
        m_lastPet_s = now_s;
        ++m_pets;
        return true;
    }
    return false;
}

bool WatchdogPolicy::flowing(double now_s) const noexcept {
    return !std::isnan(m_lastSample_s) && now_s - m_lastSample_s <= m_maxSampleGap_s;
}

}  // namespace magcal::daemon
