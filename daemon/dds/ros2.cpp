/// @file ros2.cpp
#include "dds/ros2.hpp"

namespace magcal::dds {

void toRosMagneticField(const magcal_MagCalibrated& in, const char* frameId,
                        sensor_msgs_msg_dds__MagneticField_& out) noexcept {
    constexpr double TESLA_PER_NT = 1e-9;
    constexpr long long NS_PER_S = 1000000000LL;
    long long sec = in.sample_time_unix_ns / NS_PER_S;
    long long nsec = in.sample_time_unix_ns % NS_PER_S;
    if (nsec < 0) {  // builtin_interfaces/Time: nanosec is always in [0, 1e9)
        nsec += NS_PER_S;
        --sec;
    }
    out.header.stamp.sec = static_cast<int32_t>(sec);
    out.header.stamp.nanosec = static_cast<uint32_t>(nsec);
    out.header.frame_id = const_cast<char*>(frameId);  // the C type has char*; never written
    out.magnetic_field.x = in.field_S_nT[0] * TESLA_PER_NT;
    out.magnetic_field.y = in.field_S_nT[1] * TESLA_PER_NT;
    out.magnetic_field.z = in.field_S_nT[2] * TESLA_PER_NT;
    bool known = false;
    for (int i = 0; i < 9; ++i) {
        out.magnetic_field_covariance[i] = in.covariance_S_nT2[i] * TESLA_PER_NT * TESLA_PER_NT;
        known = known || in.covariance_S_nT2[i] != 0.0;
    }
    // REP 145: covariance[0] = -1 says "unknown". A rejected or uncalibrated sample, or one
    // without a covariance (all zero on magcal/calibrated), must not read as exact.
    if (!known ||
        (in.quality_flags & (magcal_QUALITY_REJECTED | magcal_QUALITY_UNCALIBRATED)) != 0) {
        for (double& c : out.magnetic_field_covariance) {
            c = 0.0;
        }
        out.magnetic_field_covariance[0] = -1.0;
    }
}

}  // namespace magcal::dds
