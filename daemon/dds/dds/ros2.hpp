#pragma once
/// @file ros2.hpp
/// @brief The ROS 2-compatible output: magcal/calibrated → rt/magcal/magnetic_field
/// (sensor_msgs/msg/MagneticField, Tesla, covariance in T²).

#include "idl/magcal.h"
#include "idl/ros2/magnetic_field.h"

namespace magcal::dds {

/// Fill a ROS MagneticField from a calibrated sample. nT → T, nT² → T².
/// `frameId` must outlive the message (it is not copied): ROS has `string frame_id`.
/// Rejected or reference-less samples are converted all the same; filter before if needed.
/// The covariance is `covariance_S_nT2` in T²; a rejected (QUALITY_REJECTED) or uncalibrated
/// (QUALITY_UNCALIBRATED) sample, or one whose covariance is all zero (unknown), gets all zero
/// with covariance[0] = −1 (REP 145 "unknown").
void toRosMagneticField(const magcal_MagCalibrated& in, const char* frameId,
                        sensor_msgs_msg_dds__MagneticField_& out) noexcept;

}  // namespace magcal::dds
