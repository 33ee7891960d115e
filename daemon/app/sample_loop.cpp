// SPDX-License-Identifier: Apache-2.0
#include "app/sample_loop.hpp"

#include <algorithm>
#include <cmath>

#include "core/time.hpp"

namespace magcal::daemon {

namespace {

geo::PositionFrame toPositionFrame(OrbitFrame f) noexcept {
    switch (f) {
        case OrbitFrame::ITRS:
            return geo::PositionFrame::ITRS;
        case OrbitFrame::TEME:
            return geo::PositionFrame::TEME;
        case OrbitFrame::GCRS:
        default:
            return geo::PositionFrame::GCRS;
    }
}

void store(const Eigen::Vector3d& v, std::array<double, 3>& out) noexcept {
    out = {v.x(), v.y(), v.z()};
}

}  // namespace

SampleLoop::SampleLoop(const field::ModelSet& models, geo::FrameTransformer frames,
                       const OrbitBuffer& orbit, const SampleLoopConfig& cfg,
                       const calib::CalibrationParams& learnedStart)
    : m_models(models),
      m_frames(frames),
      m_orbit(orbit),
      m_cfg(cfg),
      m_screen(cfg.screening),
      m_sgd(cfg.model, cfg.sgd, learnedStart),
      m_rls(cfg.model, cfg.shadowRls),
      m_ekf(cfg.model, cfg.shadowEkf, learnedStart),
      m_learned(learnedStart) {}

bool SampleLoop::restoreSgd(const calib::SgdStreamState& s) noexcept {
    if (!m_sgd.restore(s)) {
        return false;
    }
    m_learned = m_sgd.params();
    return true;
}

void SampleLoop::resetLearning(const calib::CalibrationParams& start) noexcept {
    m_sgd.reset(start);
    m_learned = start;
    m_rls = ShadowRls(m_cfg.model, m_cfg.shadowRls);
    m_ekf.reset(start);
    m_learnPending = false;  // a sample evaluated before the reset is not learned into it
}

void SampleLoop::relearnAfterChange() noexcept {
    // The robust outlier scale was learned from the old calibration's residuals: kept, it
    // would reject the samples that show the change most (a large ŷ along a stepped offset),
    // and the estimators would re-learn from the least informative ones. It warms up again.
    m_screen = calib::Screening(m_cfg.screening);
    // SGD is left as it is: restarted, sgd-pre's bias-corrected Fisher estimate takes large
    // first steps from a partly learned set and diverged (magcald e2e, tumbling-leo).
    m_rls.reset();
    m_ekf.relearn();
}

SampleOutput SampleLoop::process(const SampleInput& in,
                                 const calib::CalibrationParams& active) noexcept {
    SampleOutput out = evaluate(in, active);
    calibrate(in, active, out);
    learn(out);
    return out;
}

void SampleLoop::calibrate(const SampleInput& in, const calib::CalibrationParams& set,
                           SampleOutput& out) noexcept {
    calib::Observation obs;
    obs.field_S_nT = in.field_S_nT;
    obs.hk = in.hk;
    obs.hkCount = std::min<std::uint8_t>(in.hkCount, static_cast<std::uint8_t>(calib::MAX_HK));
    store(calib::apply(set, obs), out.calibrated_S_nT);
}

SampleOutput SampleLoop::evaluate(const SampleInput& in,
                                  const calib::CalibrationParams& active) noexcept {
    SampleOutput out;
    m_learnPending = false;
    ++m_counters.samples;
    calib::ScreenInput si;
    si.obs.field_S_nT = in.field_S_nT;
    si.obs.sensorSigma_nT = m_cfg.sensorSigma_nT;
    si.obs.t_unix_s = in.t_unix_s;
    si.obs.hk = in.hk;
    si.obs.hkCount = std::min<std::uint8_t>(in.hkCount, static_cast<std::uint8_t>(calib::MAX_HK));
    si.saturated = in.saturated;
    si.payloadCurrent_A = in.payloadCurrent_A;
    // The learned set's vector, its hk terms on this sample's regressors (calib::apply uses
    // min(set, sample) hk terms); the published one is the policy's (PolicyRunner::onSample).
    // A non-finite raw field gives a non-finite output, which the screen rejects.
    store(calib::apply(m_learned, si.obs), out.learned_S_nT);

    if (std::isfinite(in.t_unix_s) && in.t_unix_s < m_lastT) {
        ++m_counters.timeBackwards;
        out.flags |= out_flag::TIME_BACKWARDS;
    }
    if (std::isfinite(in.t_unix_s)) {
        m_lastT = std::max(m_lastT, in.t_unix_s);
    }

    const OrbitState& st = out.orbitState;
    out.orbit = m_orbit.at(in.t_unix_s, out.orbitState);
    if (!usable(out.orbit)) {
        // STALE is "position stale"; every other failure is "position missing".
        si.positionValid = out.orbit == OrbitStatus::STALE;
        si.positionAge_s = m_cfg.screening.maxPositionAge_s + 1.0;
        out.flags |= out_flag::POSITION_INVALID;
        si.obs.refMagnitude_nT = 1.0;  // placeholder: the screen rejects before using it
    } else {
        const Eigen::Vector3d pos(st.pos_m[0], st.pos_m[1], st.pos_m[2]);
        // Straight to ITRS and into the field sum in geocentric axes (one pass over main +
        // t·SV, field/one_pass_sum.hpp): no ITRS → geodetic → Cartesian round trip, no H, D,
        // I or rates, which the loop does not use. Same status and checks as at().
        auto itrs = m_frames.toItrs(toPositionFrame(st.frame), in.t_unix_s, pos);
        auto year = time::decimalYear(in.t_unix_s);
        field::FieldMagnitude fs;
        field::FieldStatus fst = field::FieldStatus::NON_FINITE_INPUT;
        if (itrs && year) {
            field::ExtrapolationPolicy pol;
            pol.allowTime = m_cfg.allowTimeExtrapolation;
            fst = m_models.magnitudeAtItrs(*year, *itrs, fs, pol);
        } else {
            ++m_counters.frameFailures;
            out.flags |= out_flag::POSITION_INVALID;
        }
        if (fst == field::FieldStatus::OK) {
            out.refMagnitude_nT = fs.F_nT;
            out.refField_itrs_nT = fs.field_itrs_nT;
            out.refSigma_nT =
                m_cfg.sigmaRefOverride_nT > 0 ? m_cfg.sigmaRefOverride_nT : fs.sigmaF_nT;
            si.obs.refMagnitude_nT = out.refMagnitude_nT;
            si.obs.refSigma_nT = out.refSigma_nT;
        } else {
            ++m_counters.fieldFailures;
            si.obs.refMagnitude_nT = 1.0;
            si.timeInModel = !(fst == field::FieldStatus::TIME_AFTER_MODEL ||
                               fst == field::FieldStatus::TIME_BEFORE_MODEL ||
                               fst == field::FieldStatus::NO_MODEL_FOR_TIME);
            si.altitudeInModel = !(fst == field::FieldStatus::HEIGHT_ABOVE_MODEL ||
                                   fst == field::FieldStatus::HEIGHT_BELOW_MODEL);
            if (si.timeInModel && si.altitudeInModel) {
                si.obs.refMagnitude_nT = std::nan("");  // frames/NaN: NON_FINITE
            }
        }
    }
    out.reason = m_screen.check(si, active);
    if (out.reason == calib::RejectReason::ACCEPTED && (out.flags & out_flag::TIME_BACKWARDS)) {
        // Learning assumes ordered samples; an old one is reported but not learned from.
        out.reason = calib::RejectReason::NON_FINITE;
    }
    ++m_counters.rejects[static_cast<std::size_t>(out.reason)];
    if (out.reason != calib::RejectReason::ACCEPTED) {
        out.flags |= out_flag::REJECTED;
        return out;
    }
    if (m_cfg.model.hkCount > 0 && !in.hkFresh) {
        // The hk terms would be learned against regressors that may no longer hold (a payload
        // switched off since the last housekeeping): output only.
        out.flags |= out_flag::HK_STALE;
        ++m_counters.hkStale;
        return out;
    }
    ++m_counters.accepted;
    if (!in.learn) {
        return out;  // held out for validation, or frozen: screened and calibrated only
    }
    m_toLearn = si.obs;
    m_learnPending = true;
    return out;
}

void SampleLoop::learn(SampleOutput& out) noexcept {
    if (!m_learnPending) {
        return;
    }
    m_learnPending = false;
    const std::uint64_t before = m_sgd.steps();
    (void)m_sgd.update(m_toLearn);
    m_rls.update(m_toLearn);
    m_ekf.update(m_toLearn);
    if (m_sgd.steps() != before) {
        m_learned = m_sgd.params();
        ++m_counters.sgdSteps;
        out.learnedChanged = true;
    }
}

}  // namespace magcal::daemon
