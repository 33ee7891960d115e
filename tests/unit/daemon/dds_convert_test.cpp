// SPDX-License-Identifier: Apache-2.0
// The DDS adapter's conversions (daemon/app/dds_convert.*): the daemon's records to the IDL and
// back, for the fields the adapter alone fills: magcal/status (write failures, flags, the
// policy's part), magcal/calibrated, and the ADCS inputs.
#include "app/dds_convert.hpp"

#include <cmath>
#include <cstring>

#include <gtest/gtest.h>

#include "app/sample_loop.hpp"

namespace magcal::daemon {
namespace {

TEST(DdsConvert, StatusCarriesWriteFailuresFlagsAndThePolicysPart) {
    StatusReport r;
    r.uptime_s = 12.5;
    r.degraded = true;
    r.sampleRate_Hz = 99.0;
    r.samples = 1000;
    r.accepted = 900;
    r.rejects[static_cast<std::size_t>(calib::RejectReason::REFERENCE_MISMATCH)] = 7;
    r.deviceFaults = 2;
    r.busErrors = 3;
    r.writeFailures = 5;
    r.residualRms_nT = 31.5;
    r.simulated = true;
    r.orbitStale = true;
    r.shm = false;
    r.policy.mode = policy::Mode::MANUAL;
    r.policy.activeVersion = 4;
    r.policy.candidateVersion = 6;
    r.policy.candidatePending = true;
    r.policy.hkStale = true;
    r.policy.compareState = policy::CompareState::WAITING_FOR_NODE;
    r.policy.compareOrbitsTotal = 4;
    r.policy.lastCommandId = 77;
    r.policy.validationRms_nT = 28.0;
    r.policy.conditionNumber = std::nan("");
    r.summary = "99 samples/s";
    magcal_Status s{};
    toIdl(r, 9, 123, s);
    EXPECT_EQ(s.sensor_id, 9U);
    EXPECT_EQ(s.time_unix_ns, 123);
    EXPECT_EQ(s.idl_version, static_cast<std::uint32_t>(magcal_IDL_CONTRACT_VERSION));
    EXPECT_EQ(s.health, magcal_HEALTH_DEGRADED);
    EXPECT_EQ(s.samples_lost, 5U) << "failed DDS writes are reported here";
    EXPECT_EQ(s.samples_total, 1000U);
    EXPECT_EQ(s.samples_accepted, 900U);
    EXPECT_EQ(s.reject_count[static_cast<std::size_t>(calib::RejectReason::REFERENCE_MISMATCH)],
              7U);
    EXPECT_EQ(s.device_faults, 2U);
    EXPECT_EQ(s.bus_errors, 3U);
    EXPECT_DOUBLE_EQ(s.sample_rate_Hz, 99.0);
    EXPECT_DOUBLE_EQ(s.publish_rate_Hz, 99.0);
    EXPECT_TRUE(std::isnan(s.step_norm));
    EXPECT_TRUE(s.flags & magcal_STATUS_SIMULATED);
    EXPECT_TRUE(s.flags & magcal_STATUS_ORBIT_STALE);
    EXPECT_FALSE(s.flags & magcal_STATUS_SHM_ACTIVE);
    EXPECT_FALSE(s.flags & magcal_STATUS_SENSOR_FAULT);
    EXPECT_TRUE(s.flags & magcal_STATUS_CANDIDATE_PENDING);
    EXPECT_TRUE(s.flags & magcal_STATUS_HK_STALE);
    EXPECT_EQ(s.mode, magcal_MODE_MANUAL);
    EXPECT_EQ(s.active_param_version, 4U);
    EXPECT_EQ(s.candidate_param_version, 6U);
    EXPECT_EQ(s.compare_state, magcal_COMPARE_RUNNING_A) << "waiting for the node reads as A";
    EXPECT_EQ(s.compare_orbits_total, 4U);
    EXPECT_EQ(s.last_command_id, 77U);
    EXPECT_DOUBLE_EQ(s.validation_rms_nT, 28.0);
    EXPECT_TRUE(std::isnan(s.condition_number));
    EXPECT_STREQ(s.summary, "99 samples/s");
    EXPECT_EQ(s.change_detections, 0U);
    EXPECT_EQ(s.last_change_unix_ns, 0) << "no detection: 0, not 1970";
}

TEST(DdsConvert, StatusCarriesTheChangeDetections) {
    StatusReport r;
    r.policy.changeDetections = 2;
    r.policy.lastChange_unix_s = 1500.25;  // exact in ns
    magcal_Status s{};
    toIdl(r, 1, 0, s);
    EXPECT_EQ(s.change_detections, 2U);
    EXPECT_EQ(s.last_change_unix_ns, 1'500'250'000'000);
}

TEST(DdsConvert, CalibratedSampleCarriesQualityFlagsAndNoResidualWithoutAReference) {
    PublishedSample p;
    p.seq = 42;
    p.t_unix_s = 1500.25;  // t·1e9 is exact in a double: no rounding to argue about
    p.calibrated_S_nT = {1.0, 2.0, 3.0};
    p.residual_nT = 12.0;
    p.paramVersion = 3;
    p.compareB = true;
    p.outFlags = out_flag::REJECTED | out_flag::POSITION_INVALID;
    p.saturated = true;
    p.reason = calib::RejectReason::POSITION_MISSING;
    magcal_MagCalibrated c{};
    toIdl(p, 5, c);
    EXPECT_EQ(c.sensor_id, 5U);
    EXPECT_EQ(c.seq, 42U);
    EXPECT_EQ(c.sample_time_unix_ns, 1'500'250'000'000LL);
    EXPECT_DOUBLE_EQ(c.field_S_nT[2], 3.0);
    EXPECT_TRUE(std::isnan(c.residual_nT)) << "no |B_ref|: no residual";
    EXPECT_EQ(c.param_version, 3U);
    EXPECT_EQ(c.quality_flags, magcal_QUALITY_COMPARE_B | magcal_QUALITY_REJECTED |
                                   magcal_QUALITY_NO_REFERENCE | magcal_QUALITY_SATURATED);
    EXPECT_EQ(static_cast<int>(c.reject_reason), static_cast<int>(p.reason));
    p.refMagnitude_nT = 40000.0;
    p.compareB = false;
    p.outFlags = 0;
    p.saturated = false;
    toIdl(p, 5, c);
    EXPECT_DOUBLE_EQ(c.residual_nT, 12.0);
    EXPECT_EQ(c.quality_flags, 0U);
}

TEST(DdsConvert, AdcsInputsAndFrames) {
    magcal_OrbitState o{};
    o.epoch_unix_ns = 1'800'000'000'500'000'000LL;
    o.frame = magcal_FRAME_TEME;
    o.pos_m[0] = 7e6;
    o.vel_m_s[2] = 7.5e3;
    OrbitState s;
    EXPECT_FALSE(fromIdl(o, s)) << "a sample flagged not valid is not used";
    o.valid = true;
    ASSERT_TRUE(fromIdl(o, s));
    EXPECT_DOUBLE_EQ(s.t_unix_s, 1.8e9 + 0.5);
    EXPECT_EQ(s.frame, OrbitFrame::TEME);
    EXPECT_DOUBLE_EQ(s.pos_m[0], 7e6);
    EXPECT_DOUBLE_EQ(s.vel_m_s[2], 7.5e3);
    for (OrbitFrame f : {OrbitFrame::GCRS, OrbitFrame::ITRS, OrbitFrame::TEME}) {
        o.frame = toIdl(f);
        ASSERT_TRUE(fromIdl(o, s));
        EXPECT_EQ(s.frame, f);
    }
    magcal_SunVector v{};
    v.time_unix_ns = 2'000'000'000;
    v.sun_B[1] = 1.0;
    v.valid = true;
    const SunVectorInput sv = fromIdl(v);
    EXPECT_DOUBLE_EQ(sv.t_unix_s, 2.0);
    EXPECT_DOUBLE_EQ(sv.sun_B[1], 1.0);
    EXPECT_TRUE(sv.valid);
    magcal_Housekeeping h{};
    h.time_unix_ns = 3'000'000'000;
    h.payload_current_A = 1.5;
    h.valid_mask = 0x3F;
    const HousekeepingSample hs = fromIdl(h);
    EXPECT_DOUBLE_EQ(hs.t_unix_s, 3.0);
    EXPECT_DOUBLE_EQ(hs.payloadCurrent_A, 1.5);
    EXPECT_EQ(hs.validMask, 0x3FU);
    EXPECT_EQ(toIdl(calib::ModelKind::BIAS), magcal_MODEL_BIAS);
    EXPECT_EQ(toIdl(calib::ModelKind::DIAG), magcal_MODEL_DIAG);
    EXPECT_EQ(toIdl(calib::ModelKind::SYM), magcal_MODEL_SYM);
}

}  // namespace
}  // namespace magcal::daemon
