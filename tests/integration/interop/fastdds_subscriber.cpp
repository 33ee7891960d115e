/// @file fastdds_subscriber.cpp
/// @brief A Fast DDS 2.9 subscriber built from types that fastddsgen generated from
/// idl/magcal.idl: the "other DDS implementation" of interfaces.md. It knows nothing of Cyclone.
///
/// Usage: interop_fastdds_sub DOMAIN SAMPLES OUTFILE
/// 1. best-effort reader on magcal/calibrated until SAMPLES samples arrived;
/// 2. then (a late joiner, seconds after the publisher wrote them) a reliable transient-local
///    reader on magcal/params until one sample per sensor id 1 and 2 arrived.
/// Every sample is written to OUTFILE as one interop_format.hpp line. Exit 0 when both parts
/// completed, 2 on timeout (15 s for part 1, 5 s for part 2), 1 on set-up errors.
///
/// API used (Fast DDS 2.9 DDS-PIM layer): DomainParticipantFactory, TypeSupport,
/// DataReader::wait_for_unread_message / take_next_sample, UDPv4TransportDescriptor
/// (fast-dds.docs.eprosima.com, "DDS Layer" and "Transport Layer" chapters).

#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <fastrtps/utils/IPLocator.h>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/subscriber/qos/DataReaderQos.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <set>
#include <string>

#include "interop_format.hpp"
#include "magcal.h"
#include "magcalPubSubTypes.h"

namespace fdds = eprosima::fastdds::dds;
using eprosima::fastrtps::Duration_t;
using eprosima::fastrtps::rtps::IPLocator;
using eprosima::fastrtps::rtps::Locator_t;
using magcal::interop::Line;

namespace {

std::string format(const magcal::MagCalibrated& s) {
    Line l("C");
    l.u(s.sensor_id()).u(s.seq()).i(s.sample_time_unix_ns());
    l.ds(s.field_S_nT(), 3).ds(s.covariance_S_nT2(), 9);
    l.d(s.ref_magnitude_nT()).d(s.ref_sigma_nT()).d(s.residual_nT());
    l.u(s.param_version()).u(s.quality_flags()).u(static_cast<std::uint64_t>(s.reject_reason()));
    return l.str();
}

void formatFit(Line& l, const magcal::FitStats& f) {
    l.u(f.n()).d(f.mean_abs_nT()).d(f.rms_nT()).d(f.max_abs_nT());
}

std::string format(const magcal::CalibrationParams& p) {
    Line l("P");
    l.u(p.sensor_id()).u(p.version()).u(p.parent_version());
    l.i(p.created_time_unix_ns()).i(p.activated_time_unix_ns());
    l.u(static_cast<std::uint64_t>(p.origin())).u(static_cast<std::uint64_t>(p.estimator()));
    const auto& set = p.param_set();
    l.u(static_cast<std::uint64_t>(set.model())).ds(set.matrix(), 9).ds(set.offset_S_nT(), 3);
    for (auto c : set.hk_channel()) {
        l.u(static_cast<std::uint64_t>(c));
    }
    l.ds(set.hk_coeff_S_nT_per_unit(), 12);
    l.ds(p.sigma().matrix(), 9).ds(p.sigma().offset_S_nT(), 3);
    l.ds(p.sigma().hk_coeff_S_nT_per_unit(), 12);
    l.u(p.sigma_valid() ? 1 : 0).d(p.condition_number()).ds(p.weakest_direction(), 24);
    formatFit(l, p.train());
    formatFit(l, p.validation());
    l.i(p.train_start_unix_ns()).i(p.train_end_unix_ns()).u(p.epochs());
    return l.str();
}

}  // namespace

int main(int argc, char** argv) {
    if (argc != 4) {
        std::fprintf(stderr, "usage: %s DOMAIN SAMPLES OUTFILE\n", argv[0]);
        return 1;
    }
    const auto domain = static_cast<fdds::DomainId_t>(std::strtoul(argv[1], nullptr, 10));
    const long wanted = std::strtol(argv[2], nullptr, 10);
    std::FILE* out = std::fopen(argv[3], "w");
    if (out == nullptr) {
        std::perror(argv[3]);
        return 1;
    }

    // Loopback only, unicast discovery to 127.0.0.1 (the Cyclone side has no multicast on lo);
    // no Fast DDS shared-memory transport (nothing to share with Cyclone).
    fdds::DomainParticipantQos pqos;
    pqos.name("magcal_interop_fastdds");
    pqos.transport().use_builtin_transports = false;
    auto udp = std::make_shared<eprosima::fastdds::rtps::UDPv4TransportDescriptor>();
    udp->interfaceWhiteList.emplace_back("127.0.0.1");
    pqos.transport().user_transports.push_back(udp);
    Locator_t peer;
    peer.kind = LOCATOR_KIND_UDPv4;
    IPLocator::setIPv4(peer, 127, 0, 0, 1);
    pqos.wire_protocol().builtin.initialPeersList.push_back(peer);

    auto* factory = fdds::DomainParticipantFactory::get_instance();
    fdds::DomainParticipant* pp = factory->create_participant(domain, pqos);
    if (pp == nullptr) {
        std::fprintf(stderr, "fastdds: create_participant(%u) failed\n", domain);
        return 1;
    }
    fdds::TypeSupport calType(new magcal::MagCalibratedPubSubType());
    fdds::TypeSupport parType(new magcal::CalibrationParamsPubSubType());
    calType.register_type(pp);
    parType.register_type(pp);
    std::fprintf(stderr, "fastdds: type names %s, %s\n", calType.get_type_name().c_str(),
                 parType.get_type_name().c_str());
    fdds::Topic* calTopic =
        pp->create_topic("magcal/calibrated", calType.get_type_name(), fdds::TOPIC_QOS_DEFAULT);
    fdds::Topic* parTopic =
        pp->create_topic("magcal/params", parType.get_type_name(), fdds::TOPIC_QOS_DEFAULT);
    fdds::Subscriber* sub = pp->create_subscriber(fdds::SUBSCRIBER_QOS_DEFAULT);
    if (calTopic == nullptr || parTopic == nullptr || sub == nullptr) {
        std::fprintf(stderr, "fastdds: topic/subscriber creation failed\n");
        return 1;
    }

    // design.md: magcal/calibrated is best effort, volatile; readers keep 64 (topics.cpp).
    fdds::DataReaderQos cq = fdds::DATAREADER_QOS_DEFAULT;
    cq.reliability().kind = fdds::BEST_EFFORT_RELIABILITY_QOS;
    cq.durability().kind = fdds::VOLATILE_DURABILITY_QOS;
    cq.history().kind = fdds::KEEP_LAST_HISTORY_QOS;
    cq.history().depth = 64;
    fdds::DataReader* cal = sub->create_datareader(calTopic, cq);
    if (cal == nullptr) {
        std::fprintf(stderr, "fastdds: calibrated reader creation failed\n");
        return 1;
    }
    using Clock = std::chrono::steady_clock;
    const auto t0 = Clock::now();
    long got = 0;
    magcal::MagCalibrated cs;
    fdds::SampleInfo info;
    while (got < wanted && Clock::now() - t0 < std::chrono::seconds(15)) {
        cal->wait_for_unread_message(Duration_t(0, 100000000));
        while (got < wanted && cal->take_next_sample(&cs, &info) == ReturnCode_t::RETCODE_OK) {
            if (info.valid_data) {
                std::fprintf(out, "%s\n", format(cs).c_str());
                ++got;
            }
        }
    }
    const double calibratedS = std::chrono::duration<double>(Clock::now() - t0).count();
    std::fprintf(stderr, "fastdds: %ld of %ld calibrated samples in %.2f s\n", got, wanted,
                 calibratedS);

    // Late joiner: created only now, long after the publisher wrote its parameter sets.
    fdds::DataReaderQos rq = fdds::DATAREADER_QOS_DEFAULT;
    rq.reliability().kind = fdds::RELIABLE_RELIABILITY_QOS;
    rq.durability().kind = fdds::TRANSIENT_LOCAL_DURABILITY_QOS;
    rq.history().kind = fdds::KEEP_LAST_HISTORY_QOS;
    rq.history().depth = 1;
    fdds::DataReader* par = sub->create_datareader(parTopic, rq);
    if (par == nullptr) {
        std::fprintf(stderr, "fastdds: params reader creation failed\n");
        return 1;
    }
    std::set<std::uint32_t> sensors;
    const auto t1 = Clock::now();
    magcal::CalibrationParams ps;
    while (sensors.size() < 2 && Clock::now() - t1 < std::chrono::seconds(5)) {
        par->wait_for_unread_message(Duration_t(0, 100000000));
        while (par->take_next_sample(&ps, &info) == ReturnCode_t::RETCODE_OK) {
            if (info.valid_data) {
                std::fprintf(out, "%s\n", format(ps).c_str());
                sensors.insert(ps.sensor_id());
            }
        }
    }
    std::fprintf(stderr, "fastdds: params of %zu sensors after %.2f s\n", sensors.size(),
                 std::chrono::duration<double>(Clock::now() - t1).count());
    std::fclose(out);
    pp->delete_contained_entities();
    factory->delete_participant(pp);
    return (got == wanted && sensors.size() == 2) ? 0 : 2;
}
