#pragma once
/// @file exit_codes.hpp
/// @brief magcald's process exit codes: the contract with systemd (magcald.service has
/// `RestartPreventExitStatus=2 69 78`) and with operators reading `systemctl status`.
///
/// A failure that a restart cannot cure (a bad command line, a bad configuration, absent or
/// silent hardware) exits with a code the unit does not restart on, so a flight computer without
/// its sensor shows the unit `failed` with one line naming the device, instead of a restart loop.
/// Everything else (a runtime fault, a DDS start-up failure that may be a network not up yet)
/// exits 1 and systemd retries it within the unit's StartLimit. The values 69 and 78 are
/// sysexits.h's EX_UNAVAILABLE and EX_CONFIG.

#include "core/result.hpp"

namespace magcal::daemon::exit_code {

inline constexpr int OK = 0;
inline constexpr int RUNTIME = 1;                ///< a runtime failure: systemd may retry it
inline constexpr int USAGE = 2;                  ///< a bad command line
inline constexpr int SIMULATOR_FAULT = 3;        ///< the simulator ended the run on a fault
inline constexpr int HARDWARE_UNAVAILABLE = 69;  ///< the sensor is absent or does not answer
inline constexpr int CONFIG = 78;                ///< the configuration or an installed file is bad

/// The exit code of a start-up stage that failed with `code`: an error that names a bad or
/// missing file or value (the model, the leap table, a key) is CONFIG; an I/O failure, a timeout
/// or a bug is RUNTIME, which systemd retries.
constexpr int forStartupError(ErrorCode code) noexcept {
    switch (code) {
        case ErrorCode::INVALID_ARGUMENT:
        case ErrorCode::OUT_OF_RANGE:
        case ErrorCode::NOT_FOUND:
        case ErrorCode::CORRUPT:
        case ErrorCode::UNSUPPORTED:
            return CONFIG;
        case ErrorCode::IO_ERROR:
        case ErrorCode::TIMEOUT:
        case ErrorCode::DEVICE_FAULT:
        case ErrorCode::NOT_CONVERGED:
        case ErrorCode::DEGENERATE:
        case ErrorCode::INTERNAL:
            return RUNTIME;
    }
    return RUNTIME;
}

/// The exit code when the sensor cannot be opened or probed: a validation failure of the
/// sensor keys is CONFIG, anything else (no node, no chip, a failed ioctl, a wrong REVID, a
/// failed self-test) means the hardware is not there or not answering.
constexpr int forSensorError(ErrorCode code) noexcept {
    return code == ErrorCode::INVALID_ARGUMENT ? CONFIG : HARDWARE_UNAVAILABLE;
}

}  // namespace magcal::daemon::exit_code
