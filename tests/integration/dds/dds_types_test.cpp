/// @file dds_types_test.cpp
/// @brief Every topic type is published and taken intact on loopback; the wire contract
/// (fixed-size, @final, XCDR1, type names) holds for every type, so another DDS implementation
/// can subscribe from the IDL alone (interfaces.md "DDS topics").

#include <dds/ddsi/ddsi_serdata.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <regex>
#include <set>
#include <sstream>
#include <string>

#include "dds/names.hpp"
#include "dds/reader.hpp"
#include "dds/ros2.hpp"
#include "dds/topics.hpp"
#include "dds/writer.hpp"
#include "dds_test_util.hpp"

namespace magcal::dds {
namespace {

using namespace std::chrono_literals;

/// Publish `sample` on T's topic and take it back into a zeroed buffer; byte-compare (the
/// source is zeroed before filling, so padding compares equal).
template <typename T>
void roundTrip(const Participant& pp, const T& sample) {
    auto writer = Writer<T>::create(pp);
    ASSERT_TRUE(writer) << writer.error().message;
    auto reader = Reader<T>::create(pp);
    ASSERT_TRUE(reader) << reader.error().message;
    ASSERT_TRUE(writer->waitForReaders(1, 3000ms)) << TopicOf<T>::spec().name;
    ASSERT_TRUE(reader->waitForWriters(1, 3000ms)) << TopicOf<T>::spec().name;
    ASSERT_TRUE(writer->write(sample).ok());
    auto got = reader->waitForData(3000ms);
    ASSERT_TRUE(got && *got) << "no sample on " << TopicOf<T>::spec().name;
    T out;
    std::memset(&out, 0, sizeof out);
    void* buf[1] = {&out};
    dds_sample_info_t info;
    ASSERT_EQ(dds_take(reader->handle(), buf, &info, 1, 1), 1);
    ASSERT_TRUE(info.valid_data);
    EXPECT_EQ(std::memcmp(&out, &sample, sizeof(T)), 0) << TopicOf<T>::spec().name;
}

template <typename T>
T zeroed() {
    T s;
    std::memset(&s, 0, sizeof s);
    return s;
}

void fillSet(magcal_ParamSet& s, double k) {
    s.model = magcal_MODEL_SYM;
    for (int i = 0; i < 9; ++i) {
        s.matrix[i] = (i % 4 == 0 ? 1.0 : 0.01) * k;
    }
    for (int i = 0; i < 3; ++i) {
        s.offset_S_nT[i] = -100.5 * (i + 1) * k;
    }
    s.hk_channel[0] = magcal_HK_CHANNEL_PAYLOAD_CURRENT_A;
    s.hk_channel[1] = magcal_HK_CHANNEL_AUX_3;
    for (int i = 0; i < 12; ++i) {
        s.hk_coeff_S_nT_per_unit[i] = 0.25 * i * k;
    }
}

class DdsTypes : public ::testing::Test {
protected:
    void SetUp() override {
        auto p = Participant::create(test::loopbackOptions(test::DOMAIN_BASE + 1));
        ASSERT_TRUE(p) << p.error().message;
        m_pp.emplace(std::move(*p));
    }
    std::optional<Participant> m_pp;
};

TEST_F(DdsTypes, MagRawRoundTrips) {
    auto s = zeroed<magcal_MagRaw>();
    s.sensor_id = 7;
    s.seq = 1234567890123ULL;
    s.sample_time_unix_ns = 1797206400123456789LL;
    s.publish_time_unix_ns = s.sample_time_unix_ns + 1000;
    s.counts_S[0] = -8388608;
    s.counts_S[1] = 8388607;
    s.counts_S[2] = -1;
    s.field_S_nT[0] = 21000.5;
    s.field_S_nT[1] = -3.25;
    s.field_S_nT[2] = std::nan("");  // NaN survives the wire bit-exactly
    s.gain_lsb_per_uT = 75.0;
    s.cycle_count = 200;
    s.flags = magcal_QUALITY_SATURATED;
    roundTrip(*m_pp, s);
}

TEST_F(DdsTypes, MagCalibratedRoundTrips) {
    auto s = zeroed<magcal_MagCalibrated>();
    s.sensor_id = 1;
    s.seq = 42;
    s.sample_time_unix_ns = -5;  // before 1970 is representable
    for (int i = 0; i < 3; ++i) {
        s.field_S_nT[i] = 1000.0 * (i + 1);
    }
    for (int i = 0; i < 9; ++i) {
        s.covariance_S_nT2[i] = i % 4 == 0 ? 225.0 : 1.5;
    }
    s.ref_magnitude_nT = 45000.0;
    s.ref_sigma_nT = 150.0;
    s.residual_nT = -12.5;
    s.param_version = 9;
    s.quality_flags = magcal_QUALITY_REJECTED | magcal_QUALITY_COMPARE_B;
    s.reject_reason = magcal_REJECT_DEVICE_FAULT;
    roundTrip(*m_pp, s);
}

TEST_F(DdsTypes, CalibrationParamsRoundTrips) {
    auto s = zeroed<magcal_CalibrationParams>();
    s.sensor_id = 3;
    s.version = 17;
    s.parent_version = 16;
    s.created_time_unix_ns = 1;
    s.activated_time_unix_ns = 2;
    s.origin = magcal_ORIGIN_RESTORED;
    s.estimator = magcal_ESTIMATOR_EKF;
    fillSet(s.param_set, 1.0);
    for (int i = 0; i < 9; ++i) {
        s.sigma.matrix[i] = 1e-4 * i;
    }
    s.sigma.offset_S_nT[2] = 3.5;
    s.sigma_valid = true;
    s.condition_number = 1e6;
    s.weakest_direction[magcal_PARAM_SLOTS - 1] = 1.0;
    s.train = {1000, 10.0, 12.0, 50.0};
    s.validation = {100, 11.0, 13.0, 40.0};
    s.train_start_unix_ns = 10;
    s.train_end_unix_ns = 20;
    s.epochs = 30;
    roundTrip(*m_pp, s);
}

TEST_F(DdsTypes, StatusRoundTrips) {
    auto s = zeroed<magcal_Status>();
    s.sensor_id = 1;
    s.idl_version = magcal_IDL_CONTRACT_VERSION;
    s.time_unix_ns = 99;
    s.uptime_s = 3600.5;
    s.health = magcal_HEALTH_DEGRADED;
    s.mode = magcal_MODE_FROZEN;
    s.sample_rate_Hz = 75.0;
    s.accept_rate_Hz = 70.0;
    s.publish_rate_Hz = 75.0;
    s.samples_total = 1000000;
    s.samples_accepted = 900000;
    for (unsigned i = 0; i < magcal_REJECT_REASON_SLOTS; ++i) {
        s.reject_count[i] = i * 11;
    }
    s.compare_state = magcal_COMPARE_RUNNING_B;
    s.compare_orbits_total = 3;
    s.flags = magcal_STATUS_SHM_ACTIVE | magcal_STATUS_SIMULATED;
    copyText(s.summary, "ok: 75 Hz, 3 rejects/min");
    roundTrip(*m_pp, s);
}

TEST_F(DdsTypes, CommandAndAckRoundTrip) {
    auto c = zeroed<magcal_Command>();
    c.command_id = 0xDEADBEEFCAFEULL;
    c.sensor_id = 1;
    c.kind = magcal_COMMAND_COMPARE;
    c.issued_time_unix_ns = 5;
    c.mode = magcal_MODE_MANUAL;
    c.revert_target = magcal_REVERT_FACTORY;
    c.target_version = 4;
    fillSet(c.set_a, 1.0);
    fillSet(c.set_b, 2.0);
    c.compare_orbits = 3;
    copyText(c.issuer, "operator@ground-station-with-a-long-name");  // truncated to 31 chars
    EXPECT_EQ(textOf(c.issuer).size(), magcal_ISSUER_CAPACITY - 1);
    roundTrip(*m_pp, c);

    auto a = zeroed<magcal_CommandAck>();
    a.command_id = c.command_id;
    a.sensor_id = 1;
    a.kind = magcal_COMMAND_COMPARE;
    a.accepted = false;
    a.reason = magcal_ACK_BUSY;
    a.param_version = 4;
    a.time_unix_ns = 6;
    copyText(a.message, "comparison already running (2 of 3 orbits)");
    roundTrip(*m_pp, a);
}

TEST_F(DdsTypes, CompareResultRoundTrips) {
    auto r = zeroed<magcal_CompareResult>();
    r.sensor_id = 2;
    r.command_id = 0xFEEDFACE12345ULL;
    r.completed = true;
    fillSet(r.a.param_set, 1.0);
    fillSet(r.b.param_set, 3.0);
    r.a.param_version = 11;
    r.b.param_version = 0;  // not stored
    r.a.start_time_unix_ns = 1797206400000000000LL;
    r.a.end_time_unix_ns = r.a.start_time_unix_ns + 5'400'000'000'000LL;
    r.b.start_time_unix_ns = r.a.end_time_unix_ns;
    r.b.end_time_unix_ns = r.b.start_time_unix_ns + 5'400'000'000'000LL;
    r.a.orbits = 1;
    r.b.orbits = 1;
    r.a.magnitude_error = {5400, 35.5, 44.25, 180.0};
    r.b.magnitude_error = {5300, 30.125, 40.0, 150.5};
    r.a.sun_samples = 3000;
    r.a.sun_mag_angle_error_mean_deg = 1.5;
    r.a.sun_mag_angle_error_rms_deg = 2.25;
    r.b.sun_samples = 0;
    r.b.sun_mag_angle_error_mean_deg = std::nan("");  // none: NaN, bit-exact on the wire
    r.b.sun_mag_angle_error_rms_deg = std::nan("");
    r.angle_samples = 10700;
    r.angle_change_mean_deg = 0.75;
    r.angle_change_rms_deg = 0.875;
    r.angle_change_max_deg = 4.5;
    r.time_unix_ns = r.b.end_time_unix_ns + 1;
    copyText(r.message, "compare done: B better by 4.25 nT rms");
    roundTrip(*m_pp, r);
    EXPECT_STREQ(TopicOf<magcal_CompareResult>::spec().name, "magcal/compare_result");
}

TEST_F(DdsTypes, InputsRoundTrip) {
    auto o = zeroed<magcal_OrbitState>();
    o.seq = 1;
    o.epoch_unix_ns = 1797206400000000000LL;
    o.frame = magcal_FRAME_TEME;
    o.pos_m[0] = 6778137.0;
    o.vel_m_s[1] = 7668.5;
    o.pos_sigma_m = 30.0;
    o.source = magcal_ORBIT_SOURCE_SGP4;
    o.valid = true;
    roundTrip(*m_pp, o);

    auto h = zeroed<magcal_Housekeeping>();
    h.seq = 2;
    h.payload_current_A = 1.25;
    h.payload_on = true;
    h.array_current_A = 2.5;
    h.mtq_dipole_B_Am2[2] = -0.2;
    h.sensor_temperature_C = -10.0;
    h.eclipse = true;
    h.aux[3] = 4.0;
    h.valid_mask = 0x3FF;
    roundTrip(*m_pp, h);

    auto sv = zeroed<magcal_SunVector>();
    sv.seq = 3;
    sv.sun_B[0] = 0.6;
    sv.sun_B[1] = 0.8;
    sv.sigma_rad = 0.01;
    sv.valid = true;
    roundTrip(*m_pp, sv);
}

TEST_F(DdsTypes, RosMagneticFieldRoundTripsInTesla) {
    auto c = zeroed<magcal_MagCalibrated>();
    c.sample_time_unix_ns = -1500000000LL;  // -1.5 s: sec = -2, nanosec = 0.5e9
    c.field_S_nT[0] = 20000.0;
    c.covariance_S_nT2[0] = 100.0;
    sensor_msgs_msg_dds__MagneticField_ m{};
    toRosMagneticField(c, "magnetometer", m);
    EXPECT_EQ(m.header.stamp.sec, -2);
    EXPECT_EQ(m.header.stamp.nanosec, 500000000U);
    EXPECT_DOUBLE_EQ(m.magnetic_field.x, 20000e-9);
    EXPECT_DOUBLE_EQ(m.magnetic_field_covariance[0], 100e-18);

    auto writer = Writer<sensor_msgs_msg_dds__MagneticField_>::create(*m_pp);
    ASSERT_TRUE(writer) << writer.error().message;
    auto reader = Reader<sensor_msgs_msg_dds__MagneticField_>::create(*m_pp);
    ASSERT_TRUE(reader) << reader.error().message;
    EXPECT_FALSE(writer->loanAvailable());  // has a string: never loaned
    ASSERT_TRUE(writer->waitForReaders(1, 3000ms));
    ASSERT_TRUE(writer->write(m).ok());
    ASSERT_TRUE(*reader->waitForData(3000ms));
    std::string frame;
    double x = 0;
    EXPECT_EQ(
        reader->take([&](const sensor_msgs_msg_dds__MagneticField_& s, const dds_sample_info_t&) {
            frame = s.header.frame_id;
            x = s.magnetic_field.x;
        }),
        1);
    EXPECT_EQ(frame, "magnetometer");
    EXPECT_DOUBLE_EQ(x, 20000e-9);
    char name[128];
    ASSERT_GE(dds_get_type_name(dds_get_topic(writer->handle()), name, sizeof name), 0);
    EXPECT_STREQ(name, "sensor_msgs::msg::dds_::MagneticField_");
    EXPECT_STREQ(writer->spec().name, "rt/magcal/magnetic_field");
}

// ---- Wire contract -----------------------------------------------------------------------

TEST(DdsWireContract, EveryMagcalTypeIsFixedSizeAndNamedInModuleMagcal) {
    std::size_t n = 0;
    const TopicSpec* topics = allTopics(n);
    ASSERT_EQ(n, 11U);
    for (std::size_t i = 0; i < n; ++i) {
        const auto& t = topics[i];
        if (t.kind == TopicKind::ROS_MAGNETIC_FIELD) {
            EXPECT_EQ(t.descriptor->m_flagset & DDS_TOPIC_FIXED_SIZE, 0U)
                << "ROS type has a string";
            continue;
        }
        EXPECT_NE(t.descriptor->m_flagset & DDS_TOPIC_FIXED_SIZE, 0U) << t.name;
        EXPECT_EQ(std::string(t.descriptor->m_typename).rfind("magcal::", 0), 0U) << t.name;
    }
    EXPECT_STREQ(magcal_MagCalibrated_desc.m_typename, "magcal::MagCalibrated");
    EXPECT_EQ(magcal_CalibrationParams_desc.m_nkeys, 1U);
    EXPECT_STREQ(magcal_CalibrationParams_desc.m_keys[0].m_name, "sensor_id");
    // SHM samples fit systemd/roudi.toml's 256-byte chunks with the iceoryx header (~40 B).
    EXPECT_LE(sizeof(magcal_MagRaw), 200U);
    EXPECT_LE(sizeof(magcal_MagCalibrated), 200U);
}

TEST(DdsWireContract, IdlDeclaresEveryStructFinalWithoutOptionalStringOrSequence) {
    std::ifstream in(std::string(MAGCAL_SOURCE_DIR) + "/idl/magcal.idl");
    ASSERT_TRUE(in) << "cannot open idl/magcal.idl";
    std::stringstream ss;
    ss << in.rdbuf();
    std::string text = ss.str();
    text = std::regex_replace(text, std::regex("//[^\n]*"), "");  // comments may say anything
    const std::regex structDecl(R"((@\w+\s+)?struct\s+(\w+))");
    int structs = 0;
    for (auto it = std::sregex_iterator(text.begin(), text.end(), structDecl);
         it != std::sregex_iterator(); ++it) {
        ++structs;
        EXPECT_EQ((*it)[1].str().rfind("@final", 0), 0U) << (*it)[2] << " is not @final";
    }
    EXPECT_EQ(structs, 14);  // 4 nested + 10 topic types
    EXPECT_EQ(text.find("@optional"), std::string::npos);
    EXPECT_EQ(text.find("@appendable"), std::string::npos);
    EXPECT_EQ(text.find("@mutable"), std::string::npos);
    EXPECT_FALSE(std::regex_search(text, std::regex(R"(\b(string|wstring|sequence|map)\b)")));
}

/// The bytes a writer puts on the wire start with the RTPS encapsulation identifier:
/// 0x0000/0x0001 = CDR_BE/CDR_LE (XCDR1), 0x0006/0x0007 = XCDR2. Fast DDS 2.9 reads only XCDR1.
template <typename T>
void expectXcdr1(const Participant& pp, const T& sample) {
    auto writer = Writer<T>::create(pp);
    ASSERT_TRUE(writer) << writer.error().message;
    auto reader = Reader<T>::create(pp);
    ASSERT_TRUE(reader) << reader.error().message;
    ASSERT_TRUE(writer->waitForReaders(1, 3000ms));
    ASSERT_TRUE(writer->write(sample).ok());
    ASSERT_TRUE(*reader->waitForData(3000ms));
    ddsi_serdata* sd[1] = {nullptr};
    dds_sample_info_t info;
    ASSERT_EQ(dds_takecdr(reader->handle(), sd, 1, &info, DDS_ANY_STATE), 1);
    const uint32_t size = ddsi_serdata_size(sd[0]);
    ASSERT_GE(size, 4U);
    unsigned char hdr[4] = {};
    ddsi_serdata_to_ser(sd[0], 0, 4, hdr);
    ddsi_serdata_unref(sd[0]);
    EXPECT_EQ(hdr[0], 0x00) << TopicOf<T>::spec().name;
    EXPECT_TRUE(hdr[1] == 0x00 || hdr[1] == 0x01)
        << TopicOf<T>::spec().name << ": encapsulation 0x" << std::hex << int(hdr[1]);
}

TEST_F(DdsTypes, EveryTypeIsWrittenAsXcdr1) {
    expectXcdr1(*m_pp, zeroed<magcal_MagRaw>());
    expectXcdr1(*m_pp, zeroed<magcal_MagCalibrated>());
    expectXcdr1(*m_pp, zeroed<magcal_CalibrationParams>());
    expectXcdr1(*m_pp, zeroed<magcal_Status>());
    expectXcdr1(*m_pp, zeroed<magcal_Command>());
    expectXcdr1(*m_pp, zeroed<magcal_CommandAck>());
    expectXcdr1(*m_pp, zeroed<magcal_OrbitState>());
    expectXcdr1(*m_pp, zeroed<magcal_Housekeeping>());
    expectXcdr1(*m_pp, zeroed<magcal_SunVector>());
    sensor_msgs_msg_dds__MagneticField_ m{};
    m.header.frame_id = const_cast<char*>("x");
    expectXcdr1(*m_pp, m);
}

TEST(DdsNames, EnumeratorNamesAreDistinctAndParse) {
    std::set<std::string_view> kinds;
    for (int k = magcal_COMMAND_SET_MODE; k <= magcal_COMMAND_SAVE; ++k) {
        const auto name = toString(static_cast<magcal_CommandKind>(k));
        EXPECT_NE(name, "unknown");
        EXPECT_TRUE(kinds.insert(name).second) << name;
        EXPECT_EQ(commandKindFromString(name), static_cast<magcal_CommandKind>(k));
    }
    EXPECT_EQ(toString(magcal_COMMAND_SET_MODE), "set-mode");
    EXPECT_EQ(modeFromString("frozen"), magcal_MODE_FROZEN);
    EXPECT_EQ(revertTargetFromString("ground"), magcal_REVERT_GROUND);
    EXPECT_FALSE(modeFromString("AUTO").has_value());
    EXPECT_EQ(toString(magcal_REJECT_WMM_MAGNITUDE), "wmm-magnitude");
    EXPECT_EQ(toString(static_cast<magcal_Mode>(99)), "unknown");
}

TEST(DdsQos, ParamsStatusAndCommandsAreShmIneligibleAndStreamsEligible) {
    EXPECT_TRUE(topicSpec(TopicKind::RAW).shmEligible);
    EXPECT_TRUE(topicSpec(TopicKind::CALIBRATED).shmEligible);
    for (auto k :
         {TopicKind::PARAMS, TopicKind::STATUS, TopicKind::COMMAND, TopicKind::COMMAND_ACK}) {
        EXPECT_FALSE(topicSpec(k).shmEligible) << topicSpec(k).name;
        // The mechanism: a finite deadline or KEEP_ALL (platform-notes §0.2).
        const Qos q = writerQos(k);
        dds_duration_t deadline = DDS_INFINITY;
        dds_history_kind_t hist{};
        int32_t depth = 0;
        ASSERT_TRUE(dds_qget_history(q.get(), &hist, &depth));
        const bool hasDeadline = dds_qget_deadline(q.get(), &deadline) && deadline != DDS_INFINITY;
        EXPECT_TRUE(hasDeadline || hist == DDS_HISTORY_KEEP_ALL) << topicSpec(k).name;
    }
    const Qos cal = writerQos(TopicKind::CALIBRATED);
    dds_duration_t deadline = DDS_INFINITY;
    EXPECT_TRUE(!dds_qget_deadline(cal.get(), &deadline) || deadline == DDS_INFINITY)
        << "a deadline would turn SHM off for magcal/calibrated";
    dds_durability_kind_t dur{};
    ASSERT_TRUE(dds_qget_durability(writerQos(TopicKind::PARAMS).get(), &dur));
    EXPECT_EQ(dur, DDS_DURABILITY_TRANSIENT_LOCAL);
    EXPECT_EQ(findTopic("magcal/command_ack"), &topicSpec(TopicKind::COMMAND_ACK));
    EXPECT_EQ(findTopic("magcal/nope"), nullptr);
}

TEST(DdsParticipant, RejectsDomainIdOutsideRtpsRange) {
    auto o = test::loopbackOptions(231);
    auto p = Participant::create(o);
    ASSERT_FALSE(p);
    EXPECT_EQ(p.error().code, ErrorCode::INVALID_ARGUMENT);
    EXPECT_NE(p.error().message.find("231"), std::string::npos);
}

TEST(DdsParticipant, BadConfigurationFailsNamingTheCall) {
    auto o = test::loopbackOptions(test::DOMAIN_BASE + 2);
    o.config =
        "<CycloneDDS><Domain id=\"any\"><SharedMemory><SubQueueCapacity>4"
        "</SubQueueCapacity></SharedMemory></Domain></CycloneDDS>";
    auto p = Participant::create(o);
    ASSERT_FALSE(p);
    EXPECT_NE(p.error().message.find("dds_create_domain"), std::string::npos) << p.error().message;
}

TEST(DdsParticipant, ProjectConfigFilesAreAcceptedByCyclone) {
    for (const char* file : {"cyclonedds.xml", "cyclonedds-shm.xml"}) {
        auto o = test::loopbackOptions(test::DOMAIN_BASE + 3);
        o.config = std::string("file://") + MAGCAL_SOURCE_DIR + "/systemd/" + file;
        o.shm = ShmMode::OFF;  // parse the file; do not depend on RouDi here
        auto p = Participant::create(o);
        EXPECT_TRUE(p) << file << ": " << (p ? "" : p.error().message);
    }
}

}  // namespace
}  // namespace magcal::dds
