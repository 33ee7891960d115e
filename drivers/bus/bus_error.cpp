// SPDX-License-Identifier: Apache-2.0
#include "bus/bus_error.hpp"

#include <cerrno>
#include <cstring>

namespace magcal::bus {

BusErrc classifyOpenErrno(int err) noexcept {
    switch (err) {
        case ENOENT:
        case ENODEV:
        case ENXIO:
            return BusErrc::NOT_FOUND;
        case EACCES:
        case EPERM:
            return BusErrc::PERMISSION_DENIED;
        case EBUSY:
            return BusErrc::BUSY;
        case EINVAL:
            return BusErrc::INVALID_ARGUMENT;
        default:
            return BusErrc::OPEN_FAILED;
    }
}

std::string describe(const BusError& e, std::string_view what) {
    std::string s;
    if (!what.empty()) {
        s.append(what);
        s.append(" ");
    }
    s.append(e.deviceName().empty() ? std::string_view("<unnamed device>") : e.deviceName());
    s.append(": ");
    s.append(toString(e.code));
    if (e.sysErrno != 0) {
        s.append(": ");
        s.append(std::strerror(e.sysErrno));
        s.append(" (errno ");
        s.append(std::to_string(e.sysErrno));
        s.append(")");
    }
    return s;
}

Error toError(const BusError& e, std::string_view what) {
    ErrorCode code = ErrorCode::IO_ERROR;
    switch (e.code) {
        case BusErrc::NOT_FOUND:
            code = ErrorCode::NOT_FOUND;
            break;
        case BusErrc::TIMEOUT:
            code = ErrorCode::TIMEOUT;
            break;
        case BusErrc::INVALID_ARGUMENT:
            code = ErrorCode::INVALID_ARGUMENT;
            break;
        default:
            break;
    }
    return Error{code, describe(e, what)};
}

}  // namespace magcal::bus
