#pragma once
/// @file dds_cli.hpp
/// @brief Shared parts of the DDS sub-commands (echo, params, command): common options, the
/// participant, JSON and text rendering of every topic type, SET strings → ParamSet.

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <atomic>
#include <cstdint>
#include <string>
#include <string_view>

#include "core/result.hpp"
#include "dds/participant.hpp"
#include "idl/magcal.h"
#include "idl/ros2/magnetic_field.h"

namespace magcal::cli::dds {

/// Options every DDS sub-command takes.
struct DdsCommonOptions {
    std::uint32_t domain{0};
    std::string config;  ///< Cyclone config (file URI or XML); empty = $CYCLONEDDS_URI
};

/// Add --domain and --dds-config.
void addCommonOptions(CLI::App& sub, DdsCommonOptions& opts);

/// A participant for a short-lived tool: network only (ShmMode::OFF), so a tool never maps the
/// iceoryx segment nor waits for RouDi; magcald's SHM writers also serve network readers.
Result<magcal::dds::Participant> makeParticipant(const DdsCommonOptions& opts);

/// Set by SIGINT/SIGTERM while a tool waits; loops poll it between bounded waits.
std::atomic<bool>& stopRequested();
/// Install SIGINT/SIGTERM handlers that set stopRequested().
void installStopHandlers();

nlohmann::json toJson(const magcal_MagRaw& s);
nlohmann::json toJson(const magcal_MagCalibrated& s);
nlohmann::json toJson(const magcal_CalibrationParams& s);
nlohmann::json toJson(const magcal_Status& s);
nlohmann::json toJson(const magcal_Command& s);
nlohmann::json toJson(const magcal_CommandAck& s);
nlohmann::json toJson(const magcal_OrbitState& s);
nlohmann::json toJson(const magcal_Housekeeping& s);
nlohmann::json toJson(const magcal_SunVector& s);
nlohmann::json toJson(const sensor_msgs_msg_dds__MagneticField_& s);
nlohmann::json toJson(const magcal_ParamSet& s);
nlohmann::json toJson(const magcal_CompareLeg& s);
nlohmann::json toJson(const magcal_CompareResult& s);

/// One human line per sample (echo without --json).
std::string toText(const magcal_MagRaw& s);
std::string toText(const magcal_MagCalibrated& s);
std::string toText(const magcal_CalibrationParams& s);
std::string toText(const magcal_Status& s);
std::string toText(const magcal_Command& s);
std::string toText(const magcal_CommandAck& s);
std::string toText(const magcal_OrbitState& s);
std::string toText(const magcal_Housekeeping& s);
std::string toText(const magcal_SunVector& s);
std::string toText(const sensor_msgs_msg_dds__MagneticField_& s);
std::string toText(const magcal_CompareResult& s);

/// Parse a SET string (interfaces.md: `g=GX,GY,GZ;b=BX,BY,BZ` or `M=M11,...,M33;o=OX,OY,OZ`)
/// with lib/calib's parser, into an IDL ParamSet. The model is inferred: identity M = bias,
/// diagonal M = diag, otherwise sym. Errors name the bad part of the string.
Result<magcal_ParamSet> parseParamSet(std::string_view text);

}  // namespace magcal::cli::dds
