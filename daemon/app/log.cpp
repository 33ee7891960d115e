// SPDX-License-Identifier: Apache-2.0
#include "app/log.hpp"

#include <cstdio>
#include <string>

namespace magcal::daemon {

Result<LogLevel> parseLogLevel(std::string_view name) {
    if (name == "debug") {
        return LogLevel::DEBUG;
    }
    if (name == "info") {
        return LogLevel::INFO;
    }
    if (name == "notice") {
        return LogLevel::NOTICE;
    }
    if (name == "warning") {
        return LogLevel::WARNING;
    }
    if (name == "error") {
        return LogLevel::ERROR;
    }
    return fail(ErrorCode::INVALID_ARGUMENT, "log level \"" + std::string(name) +
                                                 "\" is not one of: debug, info, notice, "
                                                 "warning, error");
}

void Logger::log(LogLevel level, std::string_view text) noexcept {
    if (!enabled(level)) {
        return;
    }
    char line[1024];
    const int prefix = std::snprintf(line, sizeof line, "<%d>", static_cast<int>(level));
    std::size_t n = prefix > 0 ? static_cast<std::size_t>(prefix) : 0;
    static constexpr char HEX[] = "0123456789abcdef";
    for (char c : text) {
        const auto u = static_cast<unsigned char>(c);
        const bool control = u < 0x20 || u == 0x7f;
        const bool breaks = c == '\n' || c == '\r';
        if (n + (control && !breaks ? 5 : 2) >= sizeof line) {
            break;  // truncate over-long messages rather than allocate
        }
        if (breaks) {
            line[n++] = ' ';  // one message stays one record
        } else if (control) {
            // Text from outside (an issuer, a file name) must not drive the operator's
            // terminal: ESC, BEL, backspace ... are shown as \xNN.
            line[n++] = '\\';
            line[n++] = 'x';
            line[n++] = HEX[u >> 4];
            line[n++] = HEX[u & 0xf];
        } else {
            line[n++] = c;
        }
    }
    line[n++] = '\n';
    std::fwrite(line, 1, n, m_out);
    std::fflush(m_out);
}

}  // namespace magcal::daemon
