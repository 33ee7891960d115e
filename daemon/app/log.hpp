// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file log.hpp
/// @brief magcald's log: one line per message on stderr with an sd-daemon(3) priority prefix
/// ("<6>..." for info), so journald keeps the level (interfaces.md "Daemon"). Not for the
/// per-sample path: formatting allocates; count there and log from the control loop.

#include <cstdio>
#include <string_view>

#include "core/result.hpp"

namespace magcal::daemon {

/// syslog priorities as used by sd-daemon prefixes.
enum class LogLevel : int { ERROR = 3, WARNING = 4, NOTICE = 5, INFO = 6, DEBUG = 7 };

/// "debug" | "info" | "notice" | "warning" | "error" (the [log] level choices).
Result<LogLevel> parseLogLevel(std::string_view name);

/// Writes prefixed lines to a stream (stderr by default). Single-threaded use.
class Logger {
public:
    explicit Logger(LogLevel level = LogLevel::INFO, std::FILE* out = stderr) noexcept
        : m_level(level), m_out(out) {}

    void setLevel(LogLevel level) noexcept { m_level = level; }
    LogLevel level() const noexcept { return m_level; }
    bool enabled(LogLevel level) const noexcept {
        return static_cast<int>(level) <= static_cast<int>(m_level);
    }

    /// One line "<N>text\n"; embedded newlines become spaces so a message stays one record, and
    /// every other control character (ESC, BEL, DEL ...) is written as `\xNN`.
    void log(LogLevel level, std::string_view text) noexcept;
    void error(std::string_view t) noexcept { log(LogLevel::ERROR, t); }
    void warning(std::string_view t) noexcept { log(LogLevel::WARNING, t); }
    void notice(std::string_view t) noexcept { log(LogLevel::NOTICE, t); }
    void info(std::string_view t) noexcept { log(LogLevel::INFO, t); }
    void debug(std::string_view t) noexcept { log(LogLevel::DEBUG, t); }

private:
    LogLevel m_level;
    std::FILE* m_out;
};

}  // namespace magcal::daemon
