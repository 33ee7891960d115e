// SPDX-License-Identifier: Apache-2.0
#include "app/log.hpp"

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
    for (char c : text) {
        if (n + 2 >= sizeof line) {
            break;  // truncate over-long messages rather than allocate
        }
        line[n++] = (c == '\n' || c == '\r') ? ' ' : c;
    }
    line[n++] = '\n';
    std::fwrite(line, 1, n, m_out);
    std::fflush(m_out);
}

}  // namespace magcal::daemon
