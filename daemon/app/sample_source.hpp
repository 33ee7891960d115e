// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file sample_source.hpp
/// @brief Where the run loop's samples come from: the DRDY-driven RM3100 (rm3100_source.hpp,
/// `rm3100` and `rm3100-emulated`) or the paced simulation (paced_sim_source.hpp,
/// `emulator`). A source waits for its next sample itself — a DRDY edge, or the pacing instant
/// of a simulated one — but never past the caller's deadline, and returns early when the wake
/// fd (the signalfd) becomes readable, so the run loop keeps its control slots.

#include <cstdint>
#include <string>

#include "app/sample_loop.hpp"
#include "rm3100/rm3100.hpp"

namespace magcal::daemon {

enum class SourceStatus : std::uint8_t {
    SAMPLE,        ///< `in` holds a sample (t_unix_s, field_S_nT, saturated)
    SENSOR_FAULT,  ///< the driver's read failed (counted by the driver; lastError())
    IDLE,          ///< the deadline came first: nothing read
    WAKE,          ///< the wake fd is readable (a signal): nothing read
    END,           ///< the source has no more samples (end of a simulated scenario)
    SIM_FAULT,     ///< the simulator failed (logged by the source): the run ends with an error
};

class SampleSource {
public:
    virtual ~SampleSource() = default;

    /// The run starts at `start_mono_s` [s, CLOCK_MONOTONIC] (pacing origin, spin set-up).
    virtual void begin(double start_mono_s) noexcept = 0;

    /// Wait for and read the next sample. Real-time: no allocation; returns by
    /// `deadline_mono_s` [s, CLOCK_MONOTONIC] (plus at most one bounded driver read).
    /// @param[in] wakeFd a fd that ends the wait when readable (-1: none)
    virtual SourceStatus next(SampleInput& in, double deadline_mono_s, int wakeFd) noexcept = 0;

    /// The driver that reads the (real or emulated) chip.
    virtual const rm3100::Rm3100& device() const noexcept = 0;
    /// The last failed read (after SENSOR_FAULT).
    virtual rm3100::DeviceError lastError() const noexcept = 0;
};

}  // namespace magcal::daemon
