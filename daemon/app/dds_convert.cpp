// SPDX-License-Identifier: Apache-2.0
#include "app/dds_convert.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "app/sample_loop.hpp"
#include "calib/params.hpp"
#include "dds/ros2.hpp"

namespace magcal::daemon {

namespace {

template <std::size_t N>
void copyText(char (&dst)[N], const std::string& src) noexcept {
    const std::size_t n = std::min(src.size(), N - 1);
    std::memcpy(dst, src.data(), n);
    dst[n] = '\0';
}

void toIdl(const calib::ResidualStats& r, magcal_FitStats& out) noexcept {
    out.n = static_cast<std::uint32_t>(r.n);
    out.mean_abs_nT = r.n > 0 ? r.mean_abs_nT : std::nan("");
    out.rms_nT = r.n > 0 ? r.rms_nT : std::nan("");
    out.max_abs_nT = r.n > 0 ? r.max_nT : std::nan("");
}

/// The ParamSet slots (matrix[0..8], offset 9..11, hk 12..) of one parameter name: "M11" → 0,
/// "M12" → 1 and 3 (symmetric M), "o_y" → 10, "c1_z" → 12 + 3·1 + 2. Empty for another name.
std::vector<int> paramSlots(const std::string& name) {
    const auto axis = [](char c) { return c == 'x' ? 0 : c == 'y' ? 1 : c == 'z' ? 2 : -1; };
    if (name.size() == 3 && name[0] == 'M' && name[1] >= '1' && name[1] <= '3' && name[2] >= '1' &&
        name[2] <= '3') {
        const int r = name[1] - '1';
        const int c = name[2] - '1';
        return r == c ? std::vector<int>{3 * r + c} : std::vector<int>{3 * r + c, 3 * c + r};
    }
    if (name.size() == 3 && name[0] == 'o' && name[1] == '_' && axis(name[2]) >= 0) {
        return {9 + axis(name[2])};
    }
    if (name.size() >= 4 && name[0] == 'c' && name[name.size() - 2] == '_' &&
        axis(name.back()) >= 0) {
        const int k = std::atoi(name.substr(1, name.size() - 3).c_str());
        return {12 + 3 * k + axis(name.back())};
    }
    return {};
}

/// RMS from the population mean and standard deviation: E[x²] = mean² + std².
double rmsDeg(const calib::AngleStats& a) noexcept {
    return std::sqrt(a.mean_deg * a.mean_deg + a.std_deg * a.std_deg);
}

}  // namespace

std::int64_t toNs(double t_s) noexcept {
    return static_cast<std::int64_t>(std::llround(t_s * 1e9));
}

magcal_ModelKind toIdl(calib::ModelKind k) noexcept {
    switch (k) {
        case calib::ModelKind::BIAS:
            return magcal_MODEL_BIAS;
        case calib::ModelKind::SYM:
            return magcal_MODEL_SYM;
        case calib::ModelKind::DIAG:
        default:
            return magcal_MODEL_DIAG;
    }
}

calib::CalibrationParams fromIdl(const magcal_ParamSet& s) {
    calib::CalibrationParams p;
    for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) {
            p.matrix(r, c) = s.matrix[3 * r + c];
        }
        p.offset_nT(r) = s.offset_S_nT[r];
    }
    int k = 0;
    for (int t = 0;
         t < static_cast<int>(magcal_HK_MAX_TERMS) && k < static_cast<int>(calib::MAX_HK); ++t) {
        if (s.hk_channel[t] == magcal_HK_CHANNEL_NONE) {
            continue;
        }
        for (int i = 0; i < 3; ++i) {
            p.hk_nT_per_unit(i, k) = s.hk_coeff_S_nT_per_unit[3 * t + i];
        }
        ++k;
    }
    p.hkCount = static_cast<std::uint8_t>(k);
    return p;
}

void toIdl(const calib::CalibrationParams& p, magcal_ModelKind model, magcal_ParamSet& out,
           std::span<const std::uint32_t> hkChannels) {
    out = magcal_ParamSet{};
    out.model = model;
    for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) {
            out.matrix[3 * r + c] = p.matrix(r, c);
        }
        out.offset_S_nT[r] = p.offset_nT(r);
    }
    // Without the configured channel list the terms keep their order, labelled AUX.
    for (int k = 0; k < p.hkCount && k < static_cast<int>(magcal_HK_MAX_TERMS); ++k) {
        const auto ku = static_cast<std::size_t>(k);
        out.hk_channel[k] = ku < hkChannels.size() && hkChannels[ku] != 0
                                ? static_cast<magcal_HkChannel>(hkChannels[ku])
                                : static_cast<magcal_HkChannel>(magcal_HK_CHANNEL_AUX_0 + k);
        for (int i = 0; i < 3; ++i) {
            out.hk_coeff_S_nT_per_unit[3 * k + i] = p.hk_nT_per_unit(i, k);
        }
    }
}

policy::Command fromIdl(const magcal_Command& c) {
    policy::Command pc;
    pc.commandId = c.command_id;
    pc.sensorId = c.sensor_id;
    pc.kind = static_cast<policy::CommandKind>(c.kind);
    pc.mode = static_cast<policy::Mode>(c.mode);
    pc.revertTarget = static_cast<policy::RevertTarget>(c.revert_target);
    pc.targetVersion = c.target_version;
    pc.setA = fromIdl(c.set_a);
    pc.setB = fromIdl(c.set_b);
    pc.compareOrbits = c.compare_orbits;
    pc.issuer.assign(c.issuer, strnlen(c.issuer, sizeof c.issuer));
    const auto declare = [](const magcal_ParamSet& s, policy::SetDeclaration& d) {
        d.declared = true;
        d.model = static_cast<std::uint32_t>(s.model);
        for (std::size_t t = 0; t < d.hkChannels.size() && t < magcal_HK_MAX_TERMS; ++t) {
            d.hkChannels[t] = static_cast<std::uint32_t>(s.hk_channel[t]);
        }
    };
    declare(c.set_a, pc.declA);
    declare(c.set_b, pc.declB);
    return pc;
}

void toIdl(const policy::CommandResult& r, std::uint32_t sensorId, std::int64_t time_unix_ns,
           magcal_CommandAck& out) {
    out = magcal_CommandAck{};
    out.command_id = r.commandId;
    out.sensor_id = sensorId;
    out.kind = static_cast<magcal_CommandKind>(r.kind);
    out.accepted = r.accepted;
    out.reason = static_cast<magcal_AckReason>(r.reason);
    out.param_version = r.paramVersion;
    out.time_unix_ns = time_unix_ns;
    copyText(out.message, r.message);
}

void toIdl(const policy::CompareResult& r, std::uint32_t sensorId, magcal_ModelKind model,
           std::int64_t time_unix_ns, magcal_CompareResult& out) {
    out = magcal_CompareResult{};
    out.sensor_id = sensorId;
    out.command_id = r.commandId;
    out.completed = !r.aborted && r.state == policy::CompareState::DONE;
    const auto leg = [&](const calib::CalibrationParams& set, const policy::CompareFigures& f,
                         double start_s, double end_s, std::uint32_t orbits, magcal_CompareLeg& l) {
        toIdl(set, model, l.param_set);
        l.param_version = 0;  // the sets under test are not stored versions
        l.start_time_unix_ns = static_cast<std::int64_t>(std::llround(start_s * 1e9));
        l.end_time_unix_ns = static_cast<std::int64_t>(std::llround(end_s * 1e9));
        l.orbits = orbits;
        toIdl(f.magnitude, l.magnitude_error);
        l.sun_samples = static_cast<std::uint32_t>(f.sunMag.n);
        l.sun_mag_angle_error_mean_deg = f.sunMag.n > 0 ? f.sunMag.mean_deg : std::nan("");
        l.sun_mag_angle_error_rms_deg = f.sunMag.n > 0 ? rmsDeg(f.sunMag) : std::nan("");
    };
    const std::uint32_t orbitsB = r.state == policy::CompareState::DONE && !r.aborted
                                      ? r.orbitsPerSet
                                      : (r.startB_unix_s > 0 ? r.orbitsDone : 0U);
    const std::uint32_t orbitsA =
        r.startB_unix_s > 0 ? r.orbitsPerSet : (r.startA_unix_s > 0 ? r.orbitsDone : 0U);
    leg(r.setA, r.a, r.startA_unix_s, r.startB_unix_s > 0 ? r.startB_unix_s : r.end_unix_s, orbitsA,
        out.a);
    leg(r.setB, r.b, r.startB_unix_s, r.end_unix_s, orbitsB, out.b);
    out.angle_samples = static_cast<std::uint32_t>(r.angularChange.n);
    out.angle_change_mean_deg = r.angularChange.n > 0 ? r.angularChange.mean_deg : std::nan("");
    out.angle_change_rms_deg = r.angularChange.n > 0 ? rmsDeg(r.angularChange) : std::nan("");
    out.angle_change_max_deg = r.angularChange.n > 0 ? r.angularChange.max_deg : std::nan("");
    out.time_unix_ns = time_unix_ns;
    char msg[magcal_ACK_MESSAGE_CAPACITY];
    if (out.completed) {
        std::snprintf(msg, sizeof msg,
                      "winner %c: A %.1f nT, B %.1f nT mean |error| (same samples)", r.winner,
                      r.a.magnitudeAll.mean_abs_nT, r.b.magnitudeAll.mean_abs_nT);
    } else {
        std::snprintf(msg, sizeof msg, "aborted: no valid adcs/orbit input (%u orbits done)",
                      r.orbitsDone);
    }
    std::memcpy(out.message, msg, sizeof msg);
}

void toIdl(const policy::VersionedSet& v, std::uint32_t sensorId, magcal_ModelKind model,
           magcal_ParamOrigin origin, magcal_CalibrationParams& m,
           std::span<const std::uint32_t> hkChannels) {
    m = magcal_CalibrationParams{};
    m.sensor_id = sensorId;
    m.version = v.version;
    m.parent_version = v.parentVersion;
    m.created_time_unix_ns = static_cast<std::int64_t>(std::llround(v.created_unix_s * 1e9));
    m.activated_time_unix_ns = static_cast<std::int64_t>(std::llround(v.activated_unix_s * 1e9));
    m.origin = origin;
    m.estimator = static_cast<magcal_EstimatorKind>(v.quality.estimator);
    toIdl(v.params, model, m.param_set, hkChannels);
    for (double& s : m.sigma.matrix) {
        s = std::nan("");
    }
    for (double& s : m.sigma.offset_S_nT) {
        s = std::nan("");
    }
    for (double& s : m.sigma.hk_coeff_S_nT_per_unit) {
        s = std::nan("");
    }
    m.sigma_valid = false;
    m.condition_number = std::nan("");
    m.train.mean_abs_nT = m.train.rms_nT = m.train.max_abs_nT = std::nan("");
    m.validation.mean_abs_nT = m.validation.max_abs_nT = std::nan("");
    m.validation.rms_nT = v.validationRms_nT;
    const policy::SetQuality& q = v.quality;
    m.validation.n = q.heldOutSamples;  // the policy sums squares only: RMS, no mean or max
    if (q.estimator != policy::Estimator::NONE) {
        m.epochs = q.epochs > 0 ? q.epochs
                                : static_cast<std::uint32_t>(std::min<std::uint64_t>(
                                      q.steps, std::numeric_limits<std::uint32_t>::max()));
    }
    if (!q.known) {
        return;
    }
    // σ into the ParamSet layout (sym: M12's σ on both M12 and M21); an undetermined
    // parameter keeps NaN: its σ is not a number.
    const std::vector<std::string> names = calib::paramNames(q.spec);
    bool allFinite = true;
    for (std::size_t i = 0; i < names.size() && static_cast<Eigen::Index>(i) < q.sigma.size();
         ++i) {
        const bool undetermined = i < 64 && ((q.undetermined >> i) & 1U) != 0;
        const double s = undetermined ? std::nan("") : q.sigma(static_cast<Eigen::Index>(i));
        allFinite = allFinite && (undetermined || std::isfinite(s));
        const double w = i < static_cast<std::size_t>(q.weakestDirection.size())
                             ? q.weakestDirection(static_cast<Eigen::Index>(i))
                             : 0.0;
        for (const int slot : paramSlots(names[i])) {
            if (slot < 9) {
                m.sigma.matrix[slot] = s;
            } else if (slot < 12) {
                m.sigma.offset_S_nT[slot - 9] = s;
            } else if (slot - 12 < static_cast<int>(magcal_HK_MAX_TERMS * 3)) {
                m.sigma.hk_coeff_S_nT_per_unit[slot - 12] = s;
            }
            if (slot < static_cast<int>(magcal_PARAM_SLOTS)) {
                m.weakest_direction[slot] = w;
            }
        }
    }
    m.sigma_valid = allFinite && !names.empty();  // NaN entries: not estimated or undetermined
    m.condition_number = q.conditionNumber;
    toIdl(q.train, m.train);
    if (q.val.n > 0) {  // a report with its own validation split
        toIdl(q.val, m.validation);
    }
    m.train_start_unix_ns = toNs(q.trainStart_unix_s);
    m.train_end_unix_ns = toNs(q.trainEnd_unix_s);
}

std::uint32_t calibratedQualityFlags(std::uint32_t policyQuality, std::uint8_t outFlags,
                                     bool saturated) noexcept {
    return policyQuality | (outFlags & out_flag::REJECTED ? magcal_QUALITY_REJECTED : 0) |
           (outFlags & out_flag::POSITION_INVALID ? magcal_QUALITY_NO_REFERENCE : 0) |
           (outFlags & out_flag::HK_STALE ? magcal_QUALITY_HK_STALE : 0) |
           (outFlags & out_flag::UNCALIBRATED ? magcal_QUALITY_UNCALIBRATED : 0) |
           (saturated ? magcal_QUALITY_SATURATED : 0);
}

void toIdl(const PublishedSample& p, std::uint32_t sensorId, magcal_MagCalibrated& cal) noexcept {
    cal.sensor_id = sensorId;
    cal.seq = p.seq;
    cal.sample_time_unix_ns = toNs(p.t_unix_s);
    for (int i = 0; i < 3; ++i) {
        cal.field_S_nT[i] = p.calibrated_S_nT[static_cast<std::size_t>(i)];
    }
    cal.ref_magnitude_nT = p.refMagnitude_nT;
    cal.ref_sigma_nT = p.refSigma_nT;
    cal.residual_nT = p.refMagnitude_nT > 0 ? p.residual_nT : std::nan("");
    cal.param_version = p.paramVersion;
    cal.quality_flags =
        calibratedQualityFlags(p.compareB ? magcal_QUALITY_COMPARE_B : 0U, p.outFlags, p.saturated);
    for (std::size_t i = 0; i < 9; ++i) {  // all zero = unknown (no σ for the set in use)
        cal.covariance_S_nT2[i] = p.covarianceKnown ? p.covariance_S_nT2[i] : 0.0;
    }
    cal.reject_reason = static_cast<magcal_RejectReason>(p.reason);
}

bool fromIdl(const magcal_OrbitState& o, OrbitState& s) noexcept {
    if (!o.valid) {
        return false;
    }
    s.t_unix_s = static_cast<double>(o.epoch_unix_ns) * 1e-9;
    s.frame = o.frame == magcal_FRAME_ITRS   ? OrbitFrame::ITRS
              : o.frame == magcal_FRAME_TEME ? OrbitFrame::TEME
                                             : OrbitFrame::GCRS;
    for (int i = 0; i < 3; ++i) {
        s.pos_m[static_cast<std::size_t>(i)] = o.pos_m[i];
        s.vel_m_s[static_cast<std::size_t>(i)] = o.vel_m_s[i];
    }
    return true;
}

magcal_OrbitFrame toIdl(OrbitFrame f) noexcept {
    return f == OrbitFrame::ITRS   ? magcal_FRAME_ITRS
           : f == OrbitFrame::TEME ? magcal_FRAME_TEME
                                   : magcal_FRAME_GCRS;
}

HousekeepingSample fromIdl(const magcal_Housekeeping& h) noexcept {
    HousekeepingSample hs;
    hs.t_unix_s = static_cast<double>(h.time_unix_ns) * 1e-9;
    hs.payloadCurrent_A = h.payload_current_A;
    hs.arrayCurrent_A = h.array_current_A;
    hs.sensorTemperature_C = h.sensor_temperature_C;
    hs.boardTemperature_C = h.board_temperature_C;
    for (std::size_t i = 0; i < 3; ++i) {
        hs.mtqDipole_B_Am2[i] = h.mtq_dipole_B_Am2[i];
    }
    for (std::size_t i = 0; i < hs.aux.size(); ++i) {
        hs.aux[i] = h.aux[i];
    }
    hs.payloadOn = h.payload_on;
    hs.eclipse = h.eclipse;
    hs.validMask = h.valid_mask;
    return hs;
}

SunVectorInput fromIdl(const magcal_SunVector& s) noexcept {
    SunVectorInput v;
    v.t_unix_s = static_cast<double>(s.time_unix_ns) * 1e-9;
    v.sun_B = {s.sun_B[0], s.sun_B[1], s.sun_B[2]};
    v.valid = s.valid;
    return v;
}

magcal_CompareState toIdl(policy::CompareState s) noexcept {
    switch (s) {
        case policy::CompareState::IDLE:
            return magcal_COMPARE_IDLE;
        case policy::CompareState::WAITING_FOR_NODE:  // no IDL value: running A, 0 done
        case policy::CompareState::RUNNING_A:
            return magcal_COMPARE_RUNNING_A;
        case policy::CompareState::RUNNING_B:
            return magcal_COMPARE_RUNNING_B;
        case policy::CompareState::DONE:
        default:
            return magcal_COMPARE_DONE;
    }
}

void toIdl(const StatusReport& r, std::uint32_t sensorId, std::int64_t time_unix_ns,
           magcal_Status& s) noexcept {
    s.sensor_id = sensorId;
    s.idl_version = magcal_IDL_CONTRACT_VERSION;
    s.time_unix_ns = time_unix_ns;
    s.uptime_s = r.uptime_s;
    s.health = r.degraded ? magcal_HEALTH_DEGRADED : magcal_HEALTH_OK;
    s.sample_rate_Hz = r.sampleRate_Hz;
    s.publish_rate_Hz = r.sampleRate_Hz;
    s.samples_total = r.samples;
    s.samples_accepted = r.accepted;
    for (std::size_t i = 1; i < calib::REJECT_REASON_COUNT && i < magcal_REJECT_REASON_SLOTS; ++i) {
        s.reject_count[i] = r.rejects[i];
    }
    s.device_faults = r.deviceFaults;
    s.bus_errors = r.busErrors;
    s.samples_lost = r.writeFailures;
    s.residual_rms_nT = r.residualRms_nT;
    s.step_norm = std::nan("");
    s.flags = (r.simulated ? magcal_STATUS_SIMULATED : 0U) |
              (r.orbitStale ? magcal_STATUS_ORBIT_STALE : 0U) |
              (r.storeFault ? magcal_STATUS_STATE_STORE_FAULT : 0U) |
              (r.sensorFault ? magcal_STATUS_SENSOR_FAULT : 0U) |
              (r.shm ? magcal_STATUS_SHM_ACTIVE : 0U);
    toIdl(r.policy, s);
    copyText(s.summary, r.summary);
}

void toIdl(const PolicyStatus& p, magcal_Status& s) noexcept {
    s.mode = static_cast<magcal_Mode>(p.mode);
    s.active_param_version = p.activeVersion;
    s.candidate_param_version = p.candidateVersion;
    if (p.candidatePending) {
        s.flags |= magcal_STATUS_CANDIDATE_PENDING;
    }
    if (p.hkStale) {
        s.flags |= magcal_STATUS_HK_STALE;
    }
    s.compare_state = toIdl(p.compareState);
    s.compare_orbits_done = p.compareOrbitsDone;
    s.compare_orbits_total = p.compareOrbitsTotal;
    s.last_command_id = p.lastCommandId;
    s.validation_rms_nT = p.validationRms_nT;
    s.condition_number = p.conditionNumber;
    s.change_detections = p.changeDetections;
    s.last_change_unix_ns = p.lastChange_unix_s > 0.0 && std::isfinite(p.lastChange_unix_s)
                                ? static_cast<std::int64_t>(std::llround(p.lastChange_unix_s * 1e9))
                                : 0;
}

}  // namespace magcal::daemon
