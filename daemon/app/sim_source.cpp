// SPDX-License-Identifier: Apache-2.0
#include "app/sim_source.hpp"

#include <cmath>
#include <fstream>
#include <sstream>

#include "field/model_catalogue.hpp"

namespace magcal::daemon {

namespace fs = std::filesystem;

Result<fs::path> resolveScenario(const std::string& arg) {
    const bool looksLikeFile = arg.find('/') != std::string::npos ||
                               (arg.size() > 5 && arg.compare(arg.size() - 5, 5, ".toml") == 0);
    if (looksLikeFile) {
        if (!fs::exists(arg)) {
            return fail(ErrorCode::NOT_FOUND, "no scenario file " + arg);
        }
        return fs::path(arg);
    }
    std::string searched;
    // Installed scenarios first; the source tree's only from the build tree (as magcal simulate
    // and the model files): an installed magcald never reads a stale checkout's scenario.
    std::vector<fs::path> dirs{MAGCAL_INSTALL_DATA_DIR};
    if (field::runningFromBuildTree() == field::ProgramLocation::BUILD_TREE) {
        dirs.emplace_back(MAGCAL_SOURCE_DATA_DIR);
    }
    for (const fs::path& dir : dirs) {
        const fs::path p = dir / "scenarios" / (arg + ".toml");
        if (fs::exists(p)) {
            return p;
        }
        searched += " " + p.string();
    }
    return fail(ErrorCode::NOT_FOUND,
                "unknown scenario '" + arg + "' (looked for" + searched + ")");
}

bool simOrbitInFrame(geo::FrameTransformer& frames, const geo::FrameConfig& cfg, OrbitFrame frame,
                     double t_unix_s, const Eigen::Vector3d& pos_gcrs_m,
                     const Eigen::Vector3d& vel_gcrs_m_s, OrbitState& out) noexcept {
    Eigen::Vector3d pos = pos_gcrs_m;
    Eigen::Vector3d vel = vel_gcrs_m_s;
    if (frame == OrbitFrame::ITRS) {
        auto pv = frames.toItrs(geo::PositionFrame::GCRS, t_unix_s, geo::PosVel{pos, vel});
        if (!pv) {
            return false;
        }
        pos = pv->pos_m;
        vel = pv->vel_m_s;
    } else if (frame == OrbitFrame::TEME) {
        auto c2i = frames.gcrsToItrsMatrix(t_unix_s);
        auto t2i = geo::temeToItrsMatrix(t_unix_s, cfg);
        if (!c2i || !t2i) {
            return false;
        }
        const Eigen::Matrix3d tFromC = t2i->transpose() * *c2i;
        pos = tFromC * pos;
        vel = tFromC * vel;
    }
    out.t_unix_s = t_unix_s;
    out.frame = frame;
    for (int i = 0; i < 3; ++i) {
        out.pos_m[static_cast<std::size_t>(i)] = pos[i];
        out.vel_m_s[static_cast<std::size_t>(i)] = vel[i];
    }
    return true;
}

calib::CalibrationParams scenarioFactorySet(const sim::Scenario& sc) {
    calib::CalibrationParams p;
    if (sc.output.onboardCalibration) {
        for (int i = 0; i < 3; ++i) {
            p.matrix(i, i) = sc.output.onboardGain[static_cast<std::size_t>(i)];
            p.offset_nT(i) = -sc.output.onboardBias_nT[static_cast<std::size_t>(i)];
        }
    }
    return p;
}

Result<std::unique_ptr<SimSource>> SimSource::create(const SimSourceOptions& opt) {
    auto path = resolveScenario(opt.scenario);
    if (!path) {
        return tl::unexpected<Error>(path.error());
    }
    std::ifstream in(*path, std::ios::binary);
    std::stringstream text;
    text << in.rdbuf();
    auto parsed = sim::parseScenario(text.str(), path->string());
    if (!parsed) {
        return tl::unexpected<Error>(parsed.error());
    }
    sim::Scenario sc = *parsed;
    if (opt.seed) {
        sc.seed = *opt.seed;
    }
    if (opt.orbits) {
        sc.orbits = *opt.orbits;
        sc.duration_s = 0.0;
    }
    if (opt.epoch_unix_s) {
        sc.epoch_unix_s = *opt.epoch_unix_s;
    }
    std::unique_ptr<SimSource> self(new SimSource());
    self->m_epoch_unix_s = sc.epoch_unix_s;
    self->m_deadAfter_s = opt.sensorDeadAfter_s;
    auto fields = sim::loadTruthFields(sc.field, opt.modelDirs);
    if (!fields) {
        return fail(fields.error().code,
                    path->string() + ": field.truth_model: " + fields.error().message);
    }
    self->m_fields = std::move(*fields);
    std::mt19937_64 rng(sc.seed);
    auto simulator = sim::Simulator::create(sc, *self->m_fields.main, self->m_fields.crustal.get(),
                                            rng, opt.frames);
    if (!simulator) {
        return fail(simulator.error().code, path->string() + ": " + simulator.error().message);
    }
    self->m_sim.emplace(std::move(*simulator));
    self->m_period_s = self->m_sim->orbit().period_s();
    const double duration = sc.duration_s > 0 ? sc.duration_s : sc.orbits * self->m_period_s;
    self->m_total = static_cast<std::uint64_t>(std::floor(duration / sc.sampleInterval_s)) + 1;

    rm3100::EmulatorConfig ec;
    ec.timeMode = rm3100::TimeMode::SIMULATED;
    ec.noise_nT = self->m_sim->truth().sensorSigma_nT;
    ec.seed = sc.seed + 17;
    SimSource* raw = self.get();
    auto emu = rm3100::Rm3100Emulator::create(
        ec, [raw](double) -> rm3100::Field3 { return raw->m_rawNow; });
    if (!emu) {
        return tl::unexpected<Error>(emu.error());
    }
    self->m_emu = std::move(*emu);
    rm3100::Rm3100Config dc;
    dc.mode = rm3100::Mode::POLL;
    dc.selfTestAtInit = true;
    self->m_dev =
        std::make_unique<rm3100::Rm3100>(*self->m_emu, *self->m_emu, dc, self->m_emu.get());
    if (auto r = self->m_dev->init(); !r) {
        return tl::unexpected<Error>(rm3100::toError(r.error()));
    }
    return self;
}

SimSource::Next SimSource::next(SampleInput& in, sim::SimSample& truth) noexcept {
    if (!m_havePending) {
        const sim::SimStatus st = m_sim->next(m_pending);
        if (st == sim::SimStatus::END) {
            return Next::END;
        }
        if (st != sim::SimStatus::OK) {
            return Next::SIM_FAULT;
        }
        m_havePending = true;
    }
    if (m_deadAfter_s > 0.0 && !m_sensorDead &&
        m_pending.t_unix_s - m_epoch_unix_s >= m_deadAfter_s) {
        // Injected death: the chip stops answering for good (MISO reads zeros). The driver
        // keeps failing and re-initialising; the daemon keeps running and counting faults.
        rm3100::EmulatorFaults f = m_emu->faults();
        f.bus = rm3100::EmulatorFaults::Bus::DEAD_ZEROS;
        m_emu->setFaults(f);
        m_sensorDead = true;
    }
    m_rawNow = {m_pending.fieldRaw_S_nT.x(), m_pending.fieldRaw_S_nT.y(),
                m_pending.fieldRaw_S_nT.z()};
    auto s = m_dev->read();
    if (!s) {
        m_lastError = s.error();
        return Next::SENSOR_FAULT;  // the sample stays pending: retried on the next call
    }
    m_havePending = false;
    truth = m_pending;
    in.t_unix_s = m_pending.t_unix_s;
    in.field_S_nT = s->field_S_nT;
    in.saturated = (s->flags & rm3100::sample_flag::SATURATED) != 0;
    in.payloadCurrent_A = m_pending.payloadCurrent_A;
    return Next::SAMPLE;
}

}  // namespace magcal::daemon
