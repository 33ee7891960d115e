// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file setup.hpp
/// @brief The bodies of the composition root's set-up steps (app.cpp `setupTopology`): each
/// turns the configuration into one part's options, or builds the part, and logs what it did.
/// Start-up only (allocates, may throw nothing: errors are values naming the key).

#include <cstdint>
#include <filesystem>
#include <optional>
#include <span>
#include <vector>

#include "app/config.hpp"
#include "app/controller.hpp"
#include "app/dds_adapter.hpp"
#include "app/file_system.hpp"
#include "app/health.hpp"
#include "app/log.hpp"
#include "app/paced_sim_source.hpp"
#include "app/rm3100_source.hpp"
#include "app/sample_loop.hpp"
#include "app/sim_source.hpp"
#include "app/state_store.hpp"
#include "calib/types.hpp"
#include "field/model_catalogue.hpp"
#include "geo/transformer.hpp"

namespace magcal::daemon {

/// What the state directory holds for the estimators at start-up.
struct StartState {
    bool hadActive{false};  ///< a persisted active set (magcal/params origin RESTORED)
    bool resumed{false};    ///< a persisted learned set: learning resumes from it
    calib::CalibrationParams learnedSet;  ///< valid when resumed
    std::uint64_t resumedVersion{0};      ///< the learned set's version when resumed
    LearnedVersions versions;             ///< the checkpoints' version numbers
};

/// Open the state store in `state.dir` (else $STATE_DIRECTORY) and log what it holds.
void openStateStore(std::optional<StateStore>& store, FileSystem& fs, const Config& cfg,
                    Logger& log);
/// The learned set and versions to start from (hk terms matched to `hkIds` by channel).
StartState readStartState(const StateStore& store, std::span<const std::uint32_t> hkIds,
                          Logger& log);

/// field.model_dir (if set), then the search path of lib/field (installed data, then
/// $MAGCAL_MODEL_PATH, then GeographicLib's magnetic directory; the source tree's data only for a
/// build-tree binary).
std::vector<std::filesystem::path> modelDirs(const Config& cfg);
/// The reference models of field.model; the error names the key.
Result<field::ModelSet> loadFieldModels(const Config& cfg);
/// [frames] as the transformer's configuration.
geo::FrameConfig frameConfig(const Config& cfg);

/// The emulator + simulator source of `sim.*` (sim.epoch = "now": dated at start-up).
Result<std::unique_ptr<SimSource>> createSimSource(const Config& cfg, std::optional<double> orbits,
                                                   Logger& log);
/// The pacing and simulator-side options of the paced source.
PacingOptions pacingOptions(const Config& cfg);

/// calibration.model (+hk: one bias term per calibration.hk_channels entry, in order).
calib::ModelSpec modelSpec(const Config& cfg);
/// The sample loop's configuration ([calibration], [field] sigmas, [orbit] staleness).
SampleLoopConfig loopConfig(const Config& cfg, Logger& log);

/// The DDS adapter's options; `device` gives the gain and cycle count on magcal/raw.
DdsAdapter::Options ddsOptions(const Config& cfg, bool simulated, const rm3100::Rm3100& device);

/// READY=1 and the "magcald running: ..." notice: what runs, at which rate, on which domain.
void announceRunning(const Config& cfg, Notifier& notifier, const StateStore& store,
                     const DdsAdapter& dds, const PacedSimSource* sim, const Rm3100Source* hw,
                     Logger& log);

/// realtime.mlockall, timer slack, realtime.cpu, realtime.sched_fifo: each logged on failure
/// (the daemon runs on without it).
void applyRealtime(const Config& cfg, Logger& log);

}  // namespace magcal::daemon
