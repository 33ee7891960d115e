#pragma once
/// @file sample_loop.hpp
/// @brief The per-sample hot path of magcald (design.md "Data flow of one sample"): orbit
/// buffer at the sample time → ITRS/geodetic → reference |B_ref| + σ_ref → screening with the
/// active set (reason counted) → streaming SGD (the paper's update) → the vector calibrated
/// with the learned set. The active set is not the loop's: the caller passes the policy's set
/// in use for screening (PolicyRunner calibrates the published vector with it). Allocation-free
/// after construction (tests/unit/daemon/sample_loop_test.cpp).

#include <array>
#include <cstdint>

#include "app/orbit_buffer.hpp"
#include "app/shadow_estimators.hpp"
#include "calib/params.hpp"
#include "calib/screening.hpp"
#include "calib/sgd.hpp"
#include "calib/types.hpp"
#include "field/model_catalogue.hpp"
#include "geo/transformer.hpp"

namespace magcal::daemon {

/// One sensor reading handed to the loop.
struct SampleInput {
    double t_unix_s{0.0};                ///< [s] UTC sample time (DRDY edge mapped to UTC)
    std::array<double, 3> field_S_nT{};  ///< [nT] raw, sensor frame
    bool saturated{false};               ///< the driver's saturation flag
    double payloadCurrent_A{0.0};        ///< [A] from adcs/housekeeping (0 when unknown)
    /// +hk models: the regressors of the hk terms, in SampleLoopConfig::hkChannels order, from
    /// the housekeeping held at t_unix_s (HousekeepingHolder::regressors). Fixed-size.
    std::array<double, calib::MAX_HK> hk{};
    std::uint8_t hkCount{0};
    /// false: the housekeeping was stale, missing or had an invalid channel. With a +hk model
    /// the sample is then calibrated (active set, held regressors) but neither learned from nor
    /// validated (out_flag::HK_STALE). Ignored without hk terms.
    bool hkFresh{true};
    /// false: screen and calibrate but do not update the estimators (the policy's held-out
    /// validation samples and frozen mode; PolicyRunner::learnNext).
    bool learn{true};
};

/// Output flags (mirrors the calibrated topic's flags).
namespace out_flag {
inline constexpr std::uint8_t REJECTED = 0x01;          ///< not used for learning (see reason)
inline constexpr std::uint8_t POSITION_INVALID = 0x02;  ///< no usable orbit: no |B_ref|
inline constexpr std::uint8_t TIME_BACKWARDS = 0x04;    ///< sample older than the previous one
/// +hk model and the housekeeping regressors not fresh (SampleInput::hkFresh): calibrated with
/// the held regressors, not learned from, not a validation sample. Not counted as accepted.
inline constexpr std::uint8_t HK_STALE = 0x08;
/// No set calibrates the output: the active set in use is the identity, whatever its origin (the
/// factory set of a cold start, an operator-loaded identity), so calibrated_S_nT is the raw
/// field (QUALITY_UNCALIBRATED). Set only by PolicyRunner::onSample, once per active version.
inline constexpr std::uint8_t UNCALIBRATED = 0x10;
}  // namespace out_flag

/// What the loop produced for one sample.
struct SampleOutput {
    /// [nT] with the set in use: set by PolicyRunner::onSample (the daemon), or by process()
    /// and calibrate() with the set they are given; evaluate() leaves it as it is.
    std::array<double, 3> calibrated_S_nT{};
    std::array<double, 3> learned_S_nT{};      ///< [nT] with the learned (SGD) set
    double refMagnitude_nT{0.0};               ///< [nT] |B_ref| (0 when no position)
    double refSigma_nT{0.0};                   ///< [nT] 1σ of |B_ref|
    std::array<double, 3> refField_itrs_nT{};  ///< [nT] B_ref in ITRS axes (sun–mag angle)
    calib::RejectReason reason{calib::RejectReason::ACCEPTED};
    OrbitStatus orbit{OrbitStatus::MISSING};
    OrbitState orbitState{};  ///< the position the reference used (valid when usable(orbit))
    std::uint8_t flags{0};
    bool learnedChanged{false};  ///< an SGD step was applied on this sample
};

struct SampleLoopConfig {
    calib::ModelSpec model{};
    calib::SgdStreamConfig sgd{};
    calib::ScreeningConfig screening{};
    double sensorSigma_nT{15.0};        ///< [nT] 1σ per axis
    double sigmaRefOverride_nT{0.0};    ///< [nT] 0 = the model's own figure
    bool allowTimeExtrapolation{true};  ///< evaluate the field model outside its years (flagged)
    bool shadowRls{false};  ///< run the shadow RLS on the accepted samples (`rls` in estimators)
    bool shadowEkf{false};  ///< run the shadow EKF on the accepted samples (`ekf` in estimators)
    /// The channels of the model's hk terms (calibration.hk_channels); count = model.hkCount.
    /// The loop only needs the regressor values (SampleInput::hk); the list identifies the
    /// terms in the estimator blobs and the published sets.
    HkChannelList hkChannels{};
};
static_assert(HK_MAX_REGRESSORS <= calib::MAX_HK, "every publishable hk term fits an Observation");

/// Counters published on magcal/status.
struct SampleCounters {
    std::uint64_t samples{0};
    std::uint64_t accepted{0};
    std::uint64_t timeBackwards{0};
    std::uint64_t fieldFailures{0};
    std::uint64_t frameFailures{0};
    std::uint64_t sgdSteps{0};
    std::uint64_t hkStale{0};  ///< screened-in samples not learned: housekeeping not fresh (+hk)
    std::array<std::uint64_t, calib::REJECT_REASON_COUNT> rejects{};
};

class SampleLoop {
public:
    /// @param[in] models the reference models (must outlive the loop)
    /// @param[in] orbit the orbit input buffer (must outlive the loop)
    SampleLoop(const field::ModelSet& models, geo::FrameTransformer frames,
               const OrbitBuffer& orbit, const SampleLoopConfig& cfg,
               const calib::CalibrationParams& learnedStart);

    /// Process one sample without a policy (tests, tools): evaluate(), calibrate() with
    /// `active`, then learn(). noexcept, no allocation.
    SampleOutput process(const SampleInput& in, const calib::CalibrationParams& active) noexcept;

    /// The first part of process(): reference, screening with `active`, the vector calibrated
    /// with the (not yet updated) learned set, counters; no estimator update. What is learned
    /// from this sample is kept for learn(). noexcept, no allocation.
    SampleOutput evaluate(const SampleInput& in, const calib::CalibrationParams& active) noexcept;
    /// out.calibrated_S_nT = `set` applied to the sample (its hk terms on in.hk).
    static void calibrate(const SampleInput& in, const calib::CalibrationParams& set,
                          SampleOutput& out) noexcept;
    /// The second part: the estimator updates (SGD step, shadow RLS) of the last evaluate()d
    /// sample, if it is to be learned from; sets out.learnedChanged. A second call (or one
    /// without an evaluate() before) does nothing. The daemon calls it after publishing the
    /// sample, so the updates are off the DRDY → published path. noexcept, no allocation.
    void learn(SampleOutput& out) noexcept;

    const calib::CalibrationParams& learned() const noexcept { return m_learned; }
    /// Restart the online estimators from `start` (the policy's "reset"); control path.
    void resetLearning(const calib::CalibrationParams& start) noexcept;
    const SampleCounters& counters() const noexcept { return m_counters; }
    const SampleLoopConfig& config() const noexcept { return m_cfg; }
    const calib::SgdStream& sgd() const noexcept { return m_sgd; }
    /// The shadow RLS (its set: shadowRls().estimate(out)).
    const ShadowRls& shadowRls() const noexcept { return m_rls; }
    /// Exact resume (app/estimator_state.hpp): continue SGD from a checkpointed state; the
    /// learned set follows it. False (nothing changed) when the state does not fit the model.
    bool restoreSgd(const calib::SgdStreamState& s) noexcept;
    bool restoreRls(const calib::RlsStatistics& s) noexcept { return m_rls.restore(s); }
    /// Restore the shadow EKF exactly (false, nothing changed: another model or a non-finite
    /// value).
    bool restoreEkf(const calib::EkfState& s) noexcept { return m_ekf.restore(s); }
    /// The shadow EKF (its set: shadowEkf().params()).
    const ShadowEkf& shadowEkf() const noexcept { return m_ekf; }
    /// After a detected calibration change: the screening's robust outlier
    /// scale restarts (warm-up: the next 50 samples set it), the EKF's covariance is inflated
    /// (it re-learns from the next samples, keeping its state), the RLS's statistics restart
    /// (it has no forgetting: its estimate would be the average of before and after); the SGD
    /// stream is left as it is (a restart of sgd-pre from a partly learned set diverged).
    /// Real-time safe (no allocation): the
    /// daemon calls it on the sample path (SamplePipeline, PolicyRunner::Step::relearn).
    void relearnAfterChange() noexcept;

private:
    const field::ModelSet& m_models;
    geo::FrameTransformer m_frames;
    const OrbitBuffer& m_orbit;
    SampleLoopConfig m_cfg;
    calib::Screening m_screen;
    calib::SgdStream m_sgd;
    ShadowRls m_rls;
    ShadowEkf m_ekf;
    calib::CalibrationParams m_learned;
    SampleCounters m_counters{};
    double m_lastT{-1e300};
    calib::Observation m_toLearn{};  ///< evaluate()'s sample for learn()
    bool m_learnPending{false};
};

}  // namespace magcal::daemon
