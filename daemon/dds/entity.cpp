/// @file entity.cpp
#include "dds/entity.hpp"

#include <string>

namespace magcal::dds {

std::string_view describe(dds_return_t rc) noexcept {
    const char* text = dds_strretcode(rc);
    return text != nullptr ? std::string_view(text) : std::string_view("unknown return code");
}

Error toError(dds_return_t rc, std::string_view what) {
    ErrorCode code = ErrorCode::IO_ERROR;
    switch (rc) {
        case DDS_RETCODE_TIMEOUT:
            code = ErrorCode::TIMEOUT;
            break;
        case DDS_RETCODE_BAD_PARAMETER:
        case DDS_RETCODE_INCONSISTENT_POLICY:
            code = ErrorCode::INVALID_ARGUMENT;
            break;
        case DDS_RETCODE_UNSUPPORTED:
        case DDS_RETCODE_NOT_ALLOWED_BY_SECURITY:
            code = ErrorCode::UNSUPPORTED;
            break;
        case DDS_RETCODE_ERROR:
        case DDS_RETCODE_PRECONDITION_NOT_MET:
        case DDS_RETCODE_OUT_OF_RESOURCES:
        default:
            code = ErrorCode::IO_ERROR;
            break;
    }
    std::string message(what);
    message += " failed: ";
    message += describe(rc);
    message += " (" + std::to_string(rc) + ")";
    return Error{code, std::move(message)};
}

}  // namespace magcal::dds
