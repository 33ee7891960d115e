/// @file names.cpp
/// @brief Enumerator names (generated once from idl/magcal.idl by hand-run script; keep in
/// step with the IDL: the unit test checks every enumerator has a distinct name).

#include "dds/names.hpp"

namespace magcal::dds {

std::string_view toString(magcal_ModelKind v) noexcept {
    switch (v) {
        case magcal_MODEL_UNKNOWN:
            return "unknown";
        case magcal_MODEL_BIAS:
            return "bias";
        case magcal_MODEL_DIAG:
            return "diag";
        case magcal_MODEL_SYM:
            return "sym";
    }
    return "unknown";
}

std::string_view toString(magcal_EstimatorKind v) noexcept {
    switch (v) {
        case magcal_ESTIMATOR_NONE:
            return "none";
        case magcal_ESTIMATOR_SGD:
            return "sgd";
        case magcal_ESTIMATOR_SGD_PRECONDITIONED:
            return "sgd-pre";
        case magcal_ESTIMATOR_NLLS:
            return "nlls";
        case magcal_ESTIMATOR_TWOSTEP:
            return "twostep";
        case magcal_ESTIMATOR_RLS:
            return "rls";
        case magcal_ESTIMATOR_EKF:
            return "ekf";
    }
    return "unknown";
}

std::string_view toString(magcal_ParamOrigin v) noexcept {
    switch (v) {
        case magcal_ORIGIN_UNKNOWN:
            return "unknown";
        case magcal_ORIGIN_FACTORY:
            return "factory";
        case magcal_ORIGIN_GROUND:
            return "ground";
        case magcal_ORIGIN_LEARNED:
            return "learned";
        case magcal_ORIGIN_RESTORED:
            return "restored";
    }
    return "unknown";
}

std::string_view toString(magcal_HkChannel v) noexcept {
    switch (v) {
        case magcal_HK_CHANNEL_NONE:
            return "none";
        case magcal_HK_CHANNEL_PAYLOAD_CURRENT_A:
            return "payload-current-a";
        case magcal_HK_CHANNEL_ARRAY_CURRENT_A:
            return "array-current-a";
        case magcal_HK_CHANNEL_MTQ_X_AM2:
            return "mtq-x-am2";
        case magcal_HK_CHANNEL_MTQ_Y_AM2:
            return "mtq-y-am2";
        case magcal_HK_CHANNEL_MTQ_Z_AM2:
            return "mtq-z-am2";
        case magcal_HK_CHANNEL_TEMPERATURE_C:
            return "temperature-c";
        case magcal_HK_CHANNEL_AUX_0:
            return "aux-0";
        case magcal_HK_CHANNEL_AUX_1:
            return "aux-1";
        case magcal_HK_CHANNEL_AUX_2:
            return "aux-2";
        case magcal_HK_CHANNEL_AUX_3:
            return "aux-3";
    }
    return "unknown";
}

std::string_view toString(magcal_Mode v) noexcept {
    switch (v) {
        case magcal_MODE_AUTO:
            return "auto";
        case magcal_MODE_MANUAL:
            return "manual";
        case magcal_MODE_FROZEN:
            return "frozen";
    }
    return "unknown";
}

std::string_view toString(magcal_Health v) noexcept {
    switch (v) {
        case magcal_HEALTH_STARTING:
            return "starting";
        case magcal_HEALTH_OK:
            return "ok";
        case magcal_HEALTH_DEGRADED:
            return "degraded";
        case magcal_HEALTH_FAULT:
            return "fault";
    }
    return "unknown";
}

std::string_view toString(magcal_RejectReason v) noexcept {
    switch (v) {
        case magcal_REJECT_NONE:
            return "none";
        case magcal_REJECT_WMM_MAGNITUDE:
            return "wmm-magnitude";
        case magcal_REJECT_PAYLOAD_CURRENT:
            return "payload-current";
        case magcal_REJECT_POSITION_MISSING:
            return "position-missing";
        case magcal_REJECT_POSITION_STALE:
            return "position-stale";
        case magcal_REJECT_TIME_OUT_OF_MODEL:
            return "time-out-of-model";
        case magcal_REJECT_ALTITUDE_OUT_OF_MODEL:
            return "altitude-out-of-model";
        case magcal_REJECT_SATURATED:
            return "saturated";
        case magcal_REJECT_NON_FINITE:
            return "non-finite";
        case magcal_REJECT_OUTLIER:
            return "outlier";
        case magcal_REJECT_DEVICE_FAULT:
            return "device-fault";
    }
    return "unknown";
}

std::string_view toString(magcal_CommandKind v) noexcept {
    switch (v) {
        case magcal_COMMAND_SET_MODE:
            return "set-mode";
        case magcal_COMMAND_LOAD:
            return "load";
        case magcal_COMMAND_ACTIVATE:
            return "activate";
        case magcal_COMMAND_REVERT:
            return "revert";
        case magcal_COMMAND_RESET:
            return "reset";
        case magcal_COMMAND_COMPARE:
            return "compare";
        case magcal_COMMAND_SAVE:
            return "save";
    }
    return "unknown";
}

std::string_view toString(magcal_RevertTarget v) noexcept {
    switch (v) {
        case magcal_REVERT_PREVIOUS:
            return "previous";
        case magcal_REVERT_GROUND:
            return "ground";
        case magcal_REVERT_FACTORY:
            return "factory";
    }
    return "unknown";
}

std::string_view toString(magcal_AckReason v) noexcept {
    switch (v) {
        case magcal_ACK_OK:
            return "ok";
        case magcal_ACK_DUPLICATE:
            return "duplicate";
        case magcal_ACK_BAD_ARGUMENT:
            return "bad-argument";
        case magcal_ACK_OUT_OF_BOUNDS:
            return "out-of-bounds";
        case magcal_ACK_WRONG_MODE:
            return "wrong-mode";
        case magcal_ACK_NO_SUCH_SET:
            return "no-such-set";
        case magcal_ACK_BUSY:
            return "busy";
        case magcal_ACK_UNKNOWN_SENSOR:
            return "unknown-sensor";
        case magcal_ACK_UNSUPPORTED:
            return "unsupported";
        case magcal_ACK_INTERNAL:
            return "internal";
    }
    return "unknown";
}

std::string_view toString(magcal_OrbitFrame v) noexcept {
    switch (v) {
        case magcal_FRAME_GCRS:
            return "gcrs";
        case magcal_FRAME_ITRS:
            return "itrs";
        case magcal_FRAME_TEME:
            return "teme";
    }
    return "unknown";
}

std::string_view toString(magcal_OrbitSource v) noexcept {
    switch (v) {
        case magcal_ORBIT_SOURCE_UNKNOWN:
            return "unknown";
        case magcal_ORBIT_SOURCE_GNSS:
            return "gnss";
        case magcal_ORBIT_SOURCE_SGP4:
            return "sgp4";
        case magcal_ORBIT_SOURCE_PROPAGATOR:
            return "propagator";
        case magcal_ORBIT_SOURCE_SIMULATOR:
            return "simulator";
        case magcal_ORBIT_SOURCE_GROUND:
            return "ground";
    }
    return "unknown";
}

std::string_view toString(magcal_CompareState v) noexcept {
    switch (v) {
        case magcal_COMPARE_IDLE:
            return "idle";
        case magcal_COMPARE_RUNNING_A:
            return "running-a";
        case magcal_COMPARE_RUNNING_B:
            return "running-b";
        case magcal_COMPARE_DONE:
            return "done";
    }
    return "unknown";
}

std::optional<magcal_Mode> modeFromString(std::string_view s) noexcept {
    if (s == "auto") {
        return magcal_MODE_AUTO;
    }
    if (s == "manual") {
        return magcal_MODE_MANUAL;
    }
    if (s == "frozen") {
        return magcal_MODE_FROZEN;
    }
    return std::nullopt;
}

std::optional<magcal_CommandKind> commandKindFromString(std::string_view s) noexcept {
    if (s == "set-mode") {
        return magcal_COMMAND_SET_MODE;
    }
    if (s == "load") {
        return magcal_COMMAND_LOAD;
    }
    if (s == "activate") {
        return magcal_COMMAND_ACTIVATE;
    }
    if (s == "revert") {
        return magcal_COMMAND_REVERT;
    }
    if (s == "reset") {
        return magcal_COMMAND_RESET;
    }
    if (s == "compare") {
        return magcal_COMMAND_COMPARE;
    }
    if (s == "save") {
        return magcal_COMMAND_SAVE;
    }
    return std::nullopt;
}

std::optional<magcal_RevertTarget> revertTargetFromString(std::string_view s) noexcept {
    if (s == "previous") {
        return magcal_REVERT_PREVIOUS;
    }
    if (s == "ground") {
        return magcal_REVERT_GROUND;
    }
    if (s == "factory") {
        return magcal_REVERT_FACTORY;
    }
    return std::nullopt;
}

}  // namespace magcal::dds
