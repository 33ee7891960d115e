// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file records.hpp
/// @brief What the daemon's components hand to the DDS adapter (dds_adapter.hpp) and take from
/// it, in the daemon's own types: no IDL here. The adapter is the only place that maps them to
/// and from the wire types (dds_convert.hpp). Plain, fixed-size, trivially copyable where they
/// cross the hot path.

#include <array>
#include <cstdint>
#include <string>

#include "calib/screening.hpp"
#include "calib/types.hpp"
#include "policy/policy.hpp"

namespace magcal::daemon {

/// One adcs/sun_vector sample.
struct SunVectorInput {
    double t_unix_s{0.0};           ///< [s] UTC
    std::array<double, 3> sun_B{};  ///< [-] Sun direction, body frame (not yet normalised)
    bool valid{false};              ///< the publisher's validity (false in eclipse)
};

/// One processed sample, as magcal/calibrated, magcal/raw and rt/magcal/magnetic_field carry it.
struct PublishedSample {
    std::uint64_t seq{0};                     ///< [-] 1, 2, ... per processed sample
    double t_unix_s{0.0};                     ///< [s] UTC sample time
    std::array<double, 3> calibrated_S_nT{};  ///< [nT] with the set in use
    std::array<double, 3> raw_S_nT{};         ///< [nT] the driver's field
    double refMagnitude_nT{0.0};              ///< [nT] |B_ref|, 0 without a position
    double refSigma_nT{0.0};                  ///< [nT]
    double residual_nT{0.0};                  ///< [nT] |B_C| − |B_ref|
    std::uint64_t paramVersion{0};            ///< the version of the set in use
    bool compareB{false};                     ///< phase B of an A/B comparison
    std::uint8_t outFlags{0};                 ///< SampleOutput::flags (out_flag)
    bool saturated{false};                    ///< the driver's saturation flag
    calib::RejectReason reason{calib::RejectReason::ACCEPTED};
    /// [nT²] row-major covariance of calibrated_S_nT: J Σθ Jᵀ (the active set's parameter
    /// covariance through the model at this sample) + M σ_s² Mᵀ; valid when covarianceKnown.
    std::array<double, 9> covariance_S_nT2{};
    bool covarianceKnown{false};  ///< false: no σ for the set in use (published as all zero)
};

/// The policy's part of magcal/status (PolicyRunner::status()).
struct PolicyStatus {
    policy::Mode mode{policy::Mode::AUTO};
    std::uint64_t activeVersion{0};
    std::uint64_t candidateVersion{0};  ///< 0 when there is no candidate
    bool candidatePending{false};       ///< a candidate waits for activation
    bool hkStale{false};                ///< the latest sample's housekeeping was not fresh (+hk)
    policy::CompareState compareState{policy::CompareState::IDLE};
    std::uint32_t compareOrbitsDone{0};
    std::uint32_t compareOrbitsTotal{0};
    std::uint64_t lastCommandId{0};
    double validationRms_nT{0.0};       ///< [nT] NaN when unknown
    double conditionNumber{0.0};        ///< [-] NaN when unknown
    std::uint64_t changeDetections{0};  ///< calibration changes detected since the start
    double lastChange_unix_s{0.0};      ///< [s] time of the last detection (0 = none)
};

/// magcal/status as the controller assembles it (Controller::publishStatus).
struct StatusReport {
    double uptime_s{0.0};
    bool degraded{false};  ///< storage failing or sensor faults
    double sampleRate_Hz{0.0};
    std::uint64_t samples{0};
    std::uint64_t accepted{0};
    std::array<std::uint64_t, calib::REJECT_REASON_COUNT> rejects{};
    std::uint64_t deviceFaults{0};
    std::uint64_t busErrors{0};
    /// DDS writes that failed (every topic): samples and messages the daemon produced but did
    /// not deliver. Carried in Status.samples_lost (the @final Status has no field of its own).
    std::uint64_t writeFailures{0};
    double residualRms_nT{0.0};
    bool simulated{false};
    bool orbitStale{false};
    bool storeFault{false};
    bool sensorFault{false};
    bool shm{false};
    PolicyStatus policy;
    std::string summary;
};

}  // namespace magcal::daemon
