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
    for (int i = 0; i < 9; ++i) {
        out.magnetic_field_covariance[i] = in.covariance_S_nT2[i] * TESLA_PER_NT * TESLA_PER_NT;
    }
}

}  // namespace magcal::dds
