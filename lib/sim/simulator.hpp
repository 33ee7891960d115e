#pragma once
/// @file simulator.hpp
/// @brief The streaming simulator: sample k at t_k = epoch + k·Δt, one call per sample, with
/// the per-sample truth beside the measurement. Deterministic for a given scenario and seed.
///
/// Chain per sample (lib/sim/README.md has the maths):
/// orbit (Kepler + secular J2, GCRS) → ITRS (geo::FrameTransformer) → true field in ITRS
/// (main model + optional crustal + ring current + auroral Gauss–Markov) → sensor frame
/// (attitude, mounting) → raw B_M = M⁻¹·B_S + o + Σ c_j h_j (+ outlier spike) → noise →
/// RM3100 counts (quantisation, saturation) → optional onboard calibration g∘(B_M + b).

#include <array>
#include <cstdint>
#include <memory>
#include <random>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "core/result.hpp"
#include "geo/frames.hpp"
#include "geo/transformer.hpp"
#include "sim/environment.hpp"
#include "sim/orbit.hpp"
#include "sim/scenario.hpp"

namespace magcal::sim {

/// A main-field source: the truth model (the tool plugs in lib/field; tests use the dipole).
class MainField {
public:
    virtual ~MainField() = default;
    /// Field [nT] in ITRS axes at a point. noexcept, must not allocate.
    /// @return false if the model cannot evaluate there (time or height outside its validity).
    virtual bool fieldItrs(double t_unix_s, const geo::GeodeticPoint& point,
                           const Eigen::Vector3d& pos_itrs_m,
                           Eigen::Vector3d& field_itrs_nT) const noexcept = 0;
};

/// Centred tilted dipole (environment.hpp), valid everywhere.
class DipoleField final : public MainField {
public:
    DipoleField(double poleLat_deg, double poleLon_deg, double b0_nT) noexcept;
    bool fieldItrs(double t_unix_s, const geo::GeodeticPoint& point,
                   const Eigen::Vector3d& pos_itrs_m,
                   Eigen::Vector3d& field_itrs_nT) const noexcept override;

private:
    Eigen::Vector3d m_north;
    double m_b0_nT;
};

/// The true calibration parameters, in the interfaces.md `params` shape:
/// B_C = M·(B_M − o − Σ c_COL·h_COL).
struct TruthParams {
    Eigen::Matrix3d matrix{Eigen::Matrix3d::Identity()};
    Eigen::Vector3d offset_nT{Eigen::Vector3d::Zero()};
    bool diagonal{true};                                        ///< M diagonal: paper form exists
    Eigen::Vector3d gain{Eigen::Vector3d::Ones()};              ///< paper g (diag of M)
    Eigen::Vector3d bias_nT{Eigen::Vector3d::Zero()};           ///< paper b = −o
    Eigen::Vector3d biasNn_nT{Eigen::Vector3d::Zero()};         ///< paper b_NN = g∘b
    Eigen::Vector3d payload_nT_per_A{Eigen::Vector3d::Zero()};  ///< column payload_current_a
    Eigen::Vector3d array_nT_per_A{Eigen::Vector3d::Zero()};    ///< column hk_array_current_a
    Eigen::Vector3d temp_nT_per_C{Eigen::Vector3d::Zero()};     ///< column temp_c
    double sensorSigma_nT{15.0};                                ///< white noise per axis
    double quantum_nT{1000.0 / 75.0};
};

/// One simulated sample with its truth.
struct SimSample {
    std::uint64_t index{0};
    double t_unix_s{0.0};  ///< [s] UTC
    OrbitState orbit;      ///< GCRS [m, m/s]
    Eigen::Vector3d pos_itrs_m{Eigen::Vector3d::Zero()};
    geo::GeodeticPoint geodetic;
    Eigen::Vector3d pos_out{Eigen::Vector3d::Zero()};         ///< position in the output frame
    Eigen::Matrix3d dcm_S_gcrs{Eigen::Matrix3d::Identity()};  ///< v_S = dcm_S_gcrs · v_gcrs
    Eigen::Vector3d fieldMain_itrs_nT{Eigen::Vector3d::Zero()};
    Eigen::Vector3d fieldCrustal_itrs_nT{Eigen::Vector3d::Zero()};
    Eigen::Vector3d fieldRing_itrs_nT{Eigen::Vector3d::Zero()};
    Eigen::Vector3d fieldAuroral_itrs_nT{Eigen::Vector3d::Zero()};
    Eigen::Vector3d fieldTrue_itrs_nT{Eigen::Vector3d::Zero()};
    Eigen::Vector3d fieldTrue_S_nT{Eigen::Vector3d::Zero()};      ///< what calibration recovers
    Eigen::Vector3d fieldRaw_S_nT{Eigen::Vector3d::Zero()};       ///< B_M before noise/quant.
    Eigen::Vector3d fieldMeasured_S_nT{Eigen::Vector3d::Zero()};  ///< B_M from the counts
    Eigen::Vector3d fieldDownlink_S_nT{Eigen::Vector3d::Zero()};  ///< what the CSV carries
    std::array<std::int32_t, 3> counts{};                         ///< RM3100 counts
    double dst_nT{0.0};
    double mlat_deg{0.0};       ///< dipole magnetic latitude
    double auroralWeight{0.0};  ///< 0..1
    bool eclipse{false};
    double payloadCurrent_A{0.0};
    double arrayCurrent_A{0.0};
    double temp_C{0.0};
    bool outlier{false};
    bool saturated{false};
    /// The true calibration at this sample (differs from Simulator::truth() after an event).
    Eigen::Matrix3d matrixTrue{Eigen::Matrix3d::Identity()};
    Eigen::Vector3d offsetTrue_nT{Eigen::Vector3d::Zero()};
};

/// An event of the scenario with the truth around it, on the sample grid: `before` at the
/// last sample before the event starts, `after` at the first sample from it on (a step) or at
/// the last sample of the drift (min(end, last sample)).
struct EventTruth {
    ScenarioEvent event;           ///< resolved: start_s, end_s, rate_nT_per_s set
    std::uint64_t firstSample{0};  ///< first sample index that sees the event
    double t_unix_s{0.0};          ///< epoch + start_s
    TruthParams before;
    TruthParams after;
};

enum class SimStatus : std::uint8_t { OK, END, FIELD_OUT_OF_RANGE, FRAME_FAULT };
std::string_view toString(SimStatus s) noexcept;

/// The simulator. Move-only; holds a reference to the MainField(s), which must outlive it.
class Simulator {
public:
    /// Build from a validated scenario. Draws the seeds of its random streams from `rng`
    /// (noise, auroral process, outliers, payload events each get their own stream).
    /// @return INVALID_ARGUMENT / OUT_OF_RANGE naming the problem (e.g. the time span outside the
    ///         leap-second table, no sun-synchronous inclination)
    /// `frames`: the frame configuration of the truth (the daemon passes its own, so that
    /// `frames.allow_leap_table_extrapolation` lets a run pass the leap-second table's end).
    static Result<Simulator> create(const Scenario& sc, const MainField& truth,
                                    const MainField* crustal, std::mt19937_64& rng,
                                    const geo::FrameConfig& frames = {});

    /// Generate the next sample (k = 0, 1, ...). noexcept, no allocation.
    /// @return OK, END after the last sample, or a fault (the sample is then incomplete).
    SimStatus next(SimSample& out) noexcept;

    std::uint64_t sampleCount() const noexcept { return m_count; }
    double epoch_unix_s() const noexcept { return m_sc.epoch_unix_s; }
    double sampleInterval_s() const noexcept { return m_sc.sampleInterval_s; }
    const KeplerJ2Orbit& orbit() const noexcept { return m_orbit; }
    /// The truth at the epoch (before any event).
    const TruthParams& truth() const noexcept { return m_truth; }
    /// The truth at time t (events applied). noexcept, no allocation.
    TruthParams truthAt(double t_unix_s) const noexcept;
    /// Each event with the truth before and after it (allocates; off the sample path).
    std::vector<EventTruth> eventTruths() const;
    const Scenario& scenario() const noexcept { return m_sc; }

    /// GCRS → body DCM of the attitude mode at t for the given orbit state.
    Eigen::Matrix3d dcmBodyGcrs(double t_unix_s, const OrbitState& s) const noexcept;

private:
    Simulator(const Scenario& sc, const MainField& truth, const MainField* crustal,
              const KeplerJ2Orbit& orbit);

    Scenario m_sc;
    const MainField* m_truthField;
    const MainField* m_crustal;
    KeplerJ2Orbit m_orbit;
    geo::FrameTransformer m_frames;
    TruthParams m_truth;
    Eigen::Matrix3d m_invMatrix{Eigen::Matrix3d::Identity()};
    Eigen::Matrix3d m_matrixNow{Eigen::Matrix3d::Identity()};  ///< M with the active gain steps
    std::size_t m_gainStepsActive{0};
    Eigen::Matrix3d m_dcmBody0{Eigen::Matrix3d::Identity()};
    Eigen::Matrix3d m_dcmSensorBody{Eigen::Matrix3d::Identity()};
    Eigen::Vector3d m_rate_B_rad_s{Eigen::Vector3d::Zero()};
    Eigen::Vector3d m_north_itrs{Eigen::Vector3d::UnitZ()};
    DstSeries m_dst;
    std::uint64_t m_count{0};
    std::uint64_t m_k{0};
    // state of the processes
    std::mt19937_64 m_rngNoise;
    std::mt19937_64 m_rngAurora;
    std::mt19937_64 m_rngOutlier;
    std::mt19937_64 m_rngPayload;
    Eigen::Vector3d m_aurora{Eigen::Vector3d::Zero()};
    double m_lastT{0.0};
    double m_temp_C{0.0};
    double m_nextRandomPayload_s{0.0};  ///< seconds since epoch
    double m_randomPayloadEnd_s{-1.0};
    Eigen::Vector3d m_sun_gcrs_m{Eigen::Vector3d::UnitX()};
    double m_sunT{-1e300};
};

}  // namespace magcal::sim
