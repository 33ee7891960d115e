#pragma once
/// @file topics.hpp
/// @brief The magcal topics (design.md table): names, types and QoS profiles, with the
/// shared-memory eligibility rules of platform-notes §0.1–0.2 built in.
///
/// | topic | writer/reader QoS | SHM |
/// |---|---|---|
/// | magcal/raw, magcal/calibrated | best effort, volatile, keep last 1 (readers: keep last 256),
/// automatic liveliness 500 ms, no deadline | yes, loans | | magcal/params, magcal/compare_result |
/// reliable (100 ms max blocking), transient local, keep last 1 per key, deadline 1 h | no
/// (deadline) | | magcal/status | reliable, transient local, keep last 1, deadline 1 h | no
/// (deadline) | | magcal/command, magcal/command_ack | reliable, volatile, keep all | no (keep all)
/// | | adcs/orbit | reliable, volatile, keep last 4 | yes | | adcs/housekeeping, adcs/sun_vector |
/// best effort, volatile, keep last 1 (readers: 4) | yes | | rt/magcal/magnetic_field | best
/// effort, volatile, keep last 5 (ROS SensorDataQoS) | serialized |
///
/// Transient-local over iceoryx loses late-joiner data in this build (cyclonedds#1584), and the
/// deadline or KEEP_ALL is what keeps params/status/commands off shared memory (verified in
/// platform-notes §0.2). The 1 h deadline is never a real health check: staleness of params and
/// status is seen from their stamps.

#include <dds/dds.h>

#include <cstdint>
#include <string_view>

#include "dds/entity.hpp"
#include "idl/magcal.h"
#include "idl/ros2/magnetic_field.h"

namespace magcal::dds {

/// Every topic magcal knows.
enum class TopicKind : std::uint8_t {
    RAW,
    CALIBRATED,
    PARAMS,
    STATUS,
    COMMAND,
    COMMAND_ACK,
    ORBIT,
    HOUSEKEEPING,
    SUN_VECTOR,
    ROS_MAGNETIC_FIELD,
    COMPARE_RESULT,
};

/// Everything needed to create a reader or writer of one topic.
struct TopicSpec {
    TopicKind kind;
    const char* name;  ///< DDS topic name, e.g. "magcal/calibrated"
    const dds_topic_descriptor_t* descriptor;
    bool shmEligible;  ///< may go over iceoryx (QoS permits it)
};

/// The spec of a topic kind.
const TopicSpec& topicSpec(TopicKind kind) noexcept;

/// Spec by DDS topic name ("magcal/status"); nullptr when unknown.
const TopicSpec* findTopic(std::string_view name) noexcept;

/// All topic specs, in TopicKind order.
const TopicSpec* allTopics(std::size_t& count) noexcept;

/// QoS of a writer of this topic (the profile above).
Qos writerQos(TopicKind kind);
/// QoS of a reader of this topic (compatible with writerQos, same SHM eligibility).
Qos readerQos(TopicKind kind);

/// Create (or find, when this participant already has it) the topic of a reader or writer.
/// @param[in] participant the participant's handle
/// @param[in] spec the topic's spec (type descriptor)
/// @param[in] name the DDS topic name; nullptr for spec.name (a ROS 2 name differs from it)
/// @return the topic, or an error naming dds_create_topic and the topic name
Result<Entity> createTopic(dds_entity_t participant, const TopicSpec& spec, const char* name);

/// Maps a generated C type to its topic. Specialised for every topic type below.
template <typename T>
struct TopicOf;

#define MAGCAL_DDS_TOPIC_OF(TYPE, KIND)                                     \
    template <>                                                             \
    struct TopicOf<TYPE> {                                                  \
        static constexpr TopicKind KIND_VALUE = KIND;                       \
        static const TopicSpec& spec() noexcept { return topicSpec(KIND); } \
    };
MAGCAL_DDS_TOPIC_OF(magcal_MagRaw, TopicKind::RAW)
MAGCAL_DDS_TOPIC_OF(magcal_MagCalibrated, TopicKind::CALIBRATED)
MAGCAL_DDS_TOPIC_OF(magcal_CalibrationParams, TopicKind::PARAMS)
MAGCAL_DDS_TOPIC_OF(magcal_Status, TopicKind::STATUS)
MAGCAL_DDS_TOPIC_OF(magcal_Command, TopicKind::COMMAND)
MAGCAL_DDS_TOPIC_OF(magcal_CommandAck, TopicKind::COMMAND_ACK)
MAGCAL_DDS_TOPIC_OF(magcal_OrbitState, TopicKind::ORBIT)
MAGCAL_DDS_TOPIC_OF(magcal_Housekeeping, TopicKind::HOUSEKEEPING)
MAGCAL_DDS_TOPIC_OF(magcal_SunVector, TopicKind::SUN_VECTOR)
MAGCAL_DDS_TOPIC_OF(sensor_msgs_msg_dds__MagneticField_, TopicKind::ROS_MAGNETIC_FIELD)
MAGCAL_DDS_TOPIC_OF(magcal_CompareResult, TopicKind::COMPARE_RESULT)
#undef MAGCAL_DDS_TOPIC_OF

}  // namespace magcal::dds
