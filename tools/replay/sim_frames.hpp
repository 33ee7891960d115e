// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file sim_frames.hpp
/// @brief The telemetry CSV position frame of a scenario's output frame, for the writers of
/// simulated telemetry (`magcal simulate` and the test fixtures). Here, not in lib/, because
/// lib/sim and lib/telemetry do not depend on each other.

#include "sim/scenario.hpp"
#include "telemetry/telemetry_csv.hpp"

namespace magcal::replay {

/// @param[in] frame the scenario's `[output] frame`
/// @return the CSV position frame the simulator writes positions in
inline telemetry::PositionFrame csvFrameOf(sim::OutputFrame frame) noexcept {
    switch (frame) {
        case sim::OutputFrame::ECEF:
            return telemetry::PositionFrame::ITRS;
        case sim::OutputFrame::TEME:
            return telemetry::PositionFrame::TEME;
        case sim::OutputFrame::GEODETIC:
            return telemetry::PositionFrame::GEODETIC;
        case sim::OutputFrame::ECI:
        default:
            return telemetry::PositionFrame::GCRS;
    }
}

}  // namespace magcal::replay
