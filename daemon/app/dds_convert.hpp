// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file dds_convert.hpp
/// @brief Every mapping between the daemon's types and the IDL (idl/magcal.idl): the only file
/// besides dds_adapter.cpp that sees `idl/magcal.h`. Enumerators shared with the policy
/// (Mode, CommandKind, AckReason, Origin, RevertTarget, RejectReason) have the IDL's numbering
/// (daemon/policy/README.md "Enums = IDL") and are cast; the receiving side rejects unknown
/// values. Allocation-free except `fromIdl(magcal_Command)` (the issuer string).

#include <cstdint>
#include <span>

#include "app/orbit_buffer.hpp"
#include "app/records.hpp"
#include "calib/types.hpp"
#include "idl/magcal.h"
#include "policy/policy.hpp"

namespace magcal::daemon {

/// [s] → [ns], rounded to the nearest (every *_unix_ns field).
std::int64_t toNs(double t_s) noexcept;

/// calib::ModelKind → idl ModelKind.
magcal_ModelKind toIdl(calib::ModelKind k) noexcept;

/// idl ParamSet -> CalibrationParams (matrix row-major, offset, hk terms in order; terms with
/// HK_CHANNEL_NONE are skipped).
calib::CalibrationParams fromIdl(const magcal_ParamSet& s);
/// CalibrationParams -> idl ParamSet. Term k's channel is hkChannels[k] (idl HkChannel
/// numbering, calibration.hk_channels) when given, else AUX_k (identity unknown).
void toIdl(const calib::CalibrationParams& p, magcal_ModelKind model, magcal_ParamSet& out,
           std::span<const std::uint32_t> hkChannels = {});

/// idl Command -> policy Command (the sets through fromIdl(ParamSet)).
policy::Command fromIdl(const magcal_Command& c);
/// policy CommandResult -> idl CommandAck (message truncated to ACK_MESSAGE_CAPACITY - 1).
void toIdl(const policy::CommandResult& r, std::uint32_t sensorId, std::int64_t time_unix_ns,
           magcal_CommandAck& out);
/// policy CompareResult -> idl CompareResult (per leg: figures over the leg's own samples).
void toIdl(const policy::CompareResult& r, std::uint32_t sensorId, magcal_ModelKind model,
           std::int64_t time_unix_ns, magcal_CompareResult& out);
/// A versioned set -> idl CalibrationParams for magcal/params (sigma unknown: NaN, not valid;
/// validation.rms_nT = the held-out RMS that justified it).
void toIdl(const policy::VersionedSet& v, std::uint32_t sensorId, magcal_ModelKind model,
           magcal_ParamOrigin origin, magcal_CalibrationParams& out,
           std::span<const std::uint32_t> hkChannels = {});

/// magcal/calibrated quality_flags of one sample: the policy's (QUALITY_COMPARE_B) and the
/// loop's flags (SampleOutput::flags: REJECTED, NO_REFERENCE, HK_STALE = +hk terms applied on
/// held housekeeping) and the driver's saturation.
std::uint32_t calibratedQualityFlags(std::uint32_t policyQuality, std::uint8_t outFlags,
                                     bool saturated) noexcept;
/// A processed sample -> magcal/calibrated (residual NaN without a reference).
void toIdl(const PublishedSample& p, std::uint32_t sensorId, magcal_MagCalibrated& out) noexcept;

/// adcs/orbit -> OrbitState; false (out unchanged) for a sample flagged not valid.
bool fromIdl(const magcal_OrbitState& o, OrbitState& out) noexcept;
magcal_OrbitFrame toIdl(OrbitFrame f) noexcept;
/// adcs/housekeeping -> HousekeepingSample.
HousekeepingSample fromIdl(const magcal_Housekeeping& h) noexcept;
/// adcs/sun_vector -> SunVectorInput.
SunVectorInput fromIdl(const magcal_SunVector& s) noexcept;

/// Compare states: WAITING_FOR_NODE has no IDL value and reads as RUNNING_A with 0 orbits done.
magcal_CompareState toIdl(policy::CompareState s) noexcept;
/// The policy's status fields of magcal/status (mode, versions, CANDIDATE_PENDING and HK_STALE
/// flags OR-ed into `s.flags`, compare state, last command, validation RMS, condition number).
void toIdl(const PolicyStatus& p, magcal_Status& s) noexcept;
/// The whole magcal/status (the policy's part through toIdl(PolicyStatus)); write failures
/// go to samples_lost.
void toIdl(const StatusReport& r, std::uint32_t sensorId, std::int64_t time_unix_ns,
           magcal_Status& s) noexcept;

}  // namespace magcal::daemon
