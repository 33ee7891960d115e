#pragma once
/// @file sim_source.hpp
/// @brief The `emulator` driver fed by lib/sim: the streaming simulator produces the true raw
/// field B_M and the orbit; the RM3100 emulator turns B_M into SPI register bytes (noise,
/// quantisation, faults); the real `Rm3100` driver reads them (probe, BIST, POLL, DRDY).
/// So the daemon's sensor path is the production one, only the silicon is emulated.

#include <filesystem>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "app/orbit_buffer.hpp"
#include "app/sample_loop.hpp"
#include "calib/types.hpp"
#include "core/result.hpp"
#include "geo/transformer.hpp"
#include "rm3100/rm3100.hpp"
#include "rm3100/rm3100_emulator.hpp"
#include "sim/scenario.hpp"
#include "sim/simulator.hpp"
#include "sim/truth_field.hpp"

namespace magcal::daemon {

/// A scenario name resolves to SCENARIOS/NAME.toml in the installed data dir, then (only when
/// magcald runs from its build tree) in the source tree's data/; anything with a '/' or ending in
/// .toml is a file. The error names every path looked at.
Result<std::filesystem::path> resolveScenario(const std::string& arg);

/// The simulator side's orbit state in `frame` (`sim.orbit_frame`), from the simulated GCRS
/// state: ITRS via the transformer (velocity with the Earth-rotation term), TEME by the
/// rotation TEME←GCRS at t (velocity rotated too: TEME's drift against GCRS, precession and
/// nutation, is ~1e-11 rad/s, i.e. < 1e-4 m/s at LEO radius). GCRS is copied.
/// @param[in] cfg the frame configuration (DUT1, polar motion) of `frames`, for TEME
/// @return false when a frame conversion fails (out is then unchanged)
bool simOrbitInFrame(geo::FrameTransformer& frames, const geo::FrameConfig& cfg, OrbitFrame frame,
                     double t_unix_s, const Eigen::Vector3d& pos_gcrs_m,
                     const Eigen::Vector3d& vel_gcrs_m_s, OrbitState& out) noexcept;

/// The factory set of a simulation: the scenario's on-board ("existing analytical") set when it
/// has one, B_C = g∘(B_M + b) as M = diag(g), o = −b; else the identity.
calib::CalibrationParams scenarioFactorySet(const sim::Scenario& sc);

struct SimSourceOptions {
    std::string scenario{"tumbling-leo"};
    std::optional<double> orbits;  ///< override the scenario's length
    std::optional<std::uint64_t> seed;
    std::vector<std::filesystem::path> modelDirs;  ///< field model search path
    /// [s] UTC: replaces the scenario's epoch (`sim.epoch = "now"` dates the run at start-up
    /// wall-clock time so sample times compare with a subscriber's clock at --speed 1).
    std::optional<double> epoch_unix_s;
    /// [s] fault injection: the emulated bus dies this many simulated seconds after the epoch
    /// (every read fails from then on); 0 = never.
    double sensorDeadAfter_s{0.0};
    /// The truth's frames (frames.*: a run may pass the leap-second table's end when allowed).
    geo::FrameConfig frames{};
};

class SimSource {
public:
    enum class Next : std::uint8_t { SAMPLE, END, SENSOR_FAULT, SIM_FAULT };

    /// Load the scenario and truth fields, build the simulator, the emulator and the driver,
    /// and initialise the driver (probe REVID + BIST + configure).
    static Result<std::unique_ptr<SimSource>> create(const SimSourceOptions& opt);

    /// One sample: simulator step → emulator conversion → `Rm3100::read()`. The driver's
    /// counts-to-nT field is returned in `in`; the truth in `truth`. noexcept, no allocation.
    /// SENSOR_FAULT: the read failed (the driver counts it and re-initialises itself).
    Next next(SampleInput& in, sim::SimSample& truth) noexcept;

    rm3100::Rm3100Emulator& emulator() noexcept { return *m_emu; }
    rm3100::Rm3100& device() noexcept { return *m_dev; }
    const rm3100::Rm3100& device() const noexcept { return *m_dev; }
    const sim::Simulator& simulator() const noexcept { return *m_sim; }
    const sim::Scenario& scenario() const noexcept { return m_sim->scenario(); }
    /// Orbital period [s] of the scenario's orbit.
    double orbitPeriod_s() const noexcept { return m_period_s; }
    std::uint64_t totalSamples() const noexcept { return m_total; }
    rm3100::DeviceError lastError() const noexcept { return m_lastError; }
    /// The injected sensor death (sensorDeadAfter_s) has happened.
    bool sensorDead() const noexcept { return m_sensorDead; }

private:
    SimSource() = default;
    sim::TruthFields m_fields;
    std::optional<sim::Simulator> m_sim;
    std::unique_ptr<rm3100::Rm3100Emulator> m_emu;
    std::unique_ptr<rm3100::Rm3100> m_dev;
    std::array<double, 3> m_rawNow{};  ///< the field the emulator converts next [nT]
    double m_period_s{5400.0};
    std::uint64_t m_total{0};
    rm3100::DeviceError m_lastError{};
    sim::SimSample m_pending{};
    bool m_havePending{false};
    double m_epoch_unix_s{0.0};
    double m_deadAfter_s{0.0};
    bool m_sensorDead{false};
};

}  // namespace magcal::daemon
