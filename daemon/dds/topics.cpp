/// @file topics.cpp
/// @brief Topic table and QoS profiles (see topics.hpp for the table and the reasons).

#include "dds/topics.hpp"

#include <array>
#include <string>

namespace magcal::dds {

namespace {

// Names are part of interfaces.md ("DDS topics"); descriptors come from idlc.
const std::array<TopicSpec, 11> TOPICS{{
    {TopicKind::RAW, "magcal/raw", &magcal_MagRaw_desc, true},
    {TopicKind::CALIBRATED, "magcal/calibrated", &magcal_MagCalibrated_desc, true},
    {TopicKind::PARAMS, "magcal/params", &magcal_CalibrationParams_desc, false},
    {TopicKind::STATUS, "magcal/status", &magcal_Status_desc, false},
    {TopicKind::COMMAND, "magcal/command", &magcal_Command_desc, false},
    {TopicKind::COMMAND_ACK, "magcal/command_ack", &magcal_CommandAck_desc, false},
    {TopicKind::ORBIT, "adcs/orbit", &magcal_OrbitState_desc, true},
    {TopicKind::HOUSEKEEPING, "adcs/housekeeping", &magcal_Housekeeping_desc, true},
    {TopicKind::SUN_VECTOR, "adcs/sun_vector", &magcal_SunVector_desc, true},
    {TopicKind::ROS_MAGNETIC_FIELD, "rt/magcal/magnetic_field",
     &sensor_msgs_msg_dds__MagneticField__desc, true},
    {TopicKind::COMPARE_RESULT, "magcal/compare_result", &magcal_CompareResult_desc, false},
}};

/// Sample-stream liveliness: a finite AUTOMATIC lease keeps SHM (platform-notes §0.1) and lets
/// subscribers see a hung publisher within half a second.
constexpr dds_duration_t STREAM_LEASE = DDS_MSECS(500);
/// Reader queue of the sample streams: iceoryx 2.0.3's maximum subscriber queue
/// (MAX_SUBSCRIBER_QUEUE_CAPACITY = 256, iceoryx_posh_types.hpp), i.e. 256 ms at 1 kHz.
/// systemd/roudi.toml sizes its mempools for this depth.
constexpr int32_t STREAM_READER_DEPTH = 256;
/// Deadline whose only purpose is to make a topic SHM-ineligible (platform-notes §0.2).
constexpr dds_duration_t SHM_OFF_DEADLINE = DDS_SECS(3600);
constexpr dds_duration_t RELIABLE_MAX_BLOCKING = DDS_MSECS(100);
/// magcald's magcal/command queue (it takes up to 256 per 20 ms control slot).
constexpr int32_t COMMAND_READER_MAX_SAMPLES = 1024;

Qos makeQos(TopicKind kind, bool reader) {
    Qos qos;
    dds_qos_t* q = qos.get();
    dds_qset_durability(q, DDS_DURABILITY_VOLATILE);
    switch (kind) {
        case TopicKind::RAW:
        case TopicKind::CALIBRATED:
            dds_qset_reliability(q, DDS_RELIABILITY_BEST_EFFORT, 0);
            // Writer keeps the newest only (design.md). Readers queue STREAM_READER_DEPTH: a
            // publisher that is descheduled catches up in a burst (absolute-time pacing, or
            // DRDY samples queued by the driver), and a burst longer than the reader's queue is
            // lost: over SHM the iceoryx subscriber queue is exactly history.depth, over UDP the
            // reader cache is. 64 lost up to 190 of 10 000 at 1 kHz on a loaded 2-core machine
            // (bursts of 36..101, every take 64 full); see daemon/dds/README.md.
            dds_qset_history(q, DDS_HISTORY_KEEP_LAST, reader ? STREAM_READER_DEPTH : 1);
            dds_qset_liveliness(q, DDS_LIVELINESS_AUTOMATIC, STREAM_LEASE);
            break;
        case TopicKind::PARAMS:
        case TopicKind::STATUS:
        case TopicKind::COMPARE_RESULT:
            dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, RELIABLE_MAX_BLOCKING);
            dds_qset_durability(q, DDS_DURABILITY_TRANSIENT_LOCAL);
            dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 1);
            dds_qset_durability_service(q, 0, DDS_HISTORY_KEEP_LAST, 1, DDS_LENGTH_UNLIMITED,
                                        DDS_LENGTH_UNLIMITED, DDS_LENGTH_UNLIMITED);
            dds_qset_deadline(q, SHM_OFF_DEADLINE);
            break;
        case TopicKind::COMMAND:
        case TopicKind::COMMAND_ACK:
            dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, RELIABLE_MAX_BLOCKING);
            dds_qset_history(q, DDS_HISTORY_KEEP_ALL, 0);
            if (reader && kind == TopicKind::COMMAND) {
                // A command flood must not grow magcald: a full reader makes the reliable
                // writer wait (and time out), the commands already queued stay.
                dds_qset_resource_limits(q, COMMAND_READER_MAX_SAMPLES, DDS_LENGTH_UNLIMITED,
                                         DDS_LENGTH_UNLIMITED);
            }
            break;
        case TopicKind::ORBIT:
            dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, RELIABLE_MAX_BLOCKING);
            dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 4);
            break;
        case TopicKind::HOUSEKEEPING:
        case TopicKind::SUN_VECTOR:
            dds_qset_reliability(q, DDS_RELIABILITY_BEST_EFFORT, 0);
            dds_qset_history(q, DDS_HISTORY_KEEP_LAST, reader ? 4 : 1);
            break;
        case TopicKind::ROS_MAGNETIC_FIELD:
            // rclcpp::SensorDataQoS(): best effort, volatile, keep last 5.
            dds_qset_reliability(q, DDS_RELIABILITY_BEST_EFFORT, 0);
            dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 5);
            break;
    }
    return qos;
}

}  // namespace

const TopicSpec& topicSpec(TopicKind kind) noexcept {
    return TOPICS[static_cast<std::size_t>(kind)];
}

const TopicSpec* findTopic(std::string_view name) noexcept {
    for (const auto& t : TOPICS) {
        if (name == t.name) {
            return &t;
        }
    }
    return nullptr;
}

const TopicSpec* allTopics(std::size_t& count) noexcept {
    count = TOPICS.size();
    return TOPICS.data();
}

Qos writerQos(TopicKind kind) {
    return makeQos(kind, false);
}
Qos readerQos(TopicKind kind) {
    return makeQos(kind, true);
}

Result<Entity> createTopic(dds_entity_t participant, const TopicSpec& spec, const char* name) {
    const char* topicName = name != nullptr ? name : spec.name;
    Entity topic(dds_create_topic(participant, spec.descriptor, topicName, nullptr, nullptr));
    if (!topic) {
        return tl::unexpected(
            toError(topic.get(), std::string("dds_create_topic(") + topicName + ")"));
    }
    return topic;
}

}  // namespace magcal::dds
