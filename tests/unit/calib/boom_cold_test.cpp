// The boom-cold scenario (data/scenarios/boom-cold.toml) and the cold-start acceptance on its
// data through lib only (lib/sim generates, lib/field gives |B_ref|, lib/calib calibrates),
// with no start set: ≥ 95 % of the rows the truth set accepts are accepted, every parameter is
// within 4σ of the truth, and the test RMS is within 10 % of the empirical floor.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Eigenvalues>

#include "calib/calib.hpp"
#include "core/time.hpp"
#include "field/model_catalogue.hpp"
#include "sim/scenario.hpp"
#include "sim/simulator.hpp"
#include "sim/truth_field.hpp"

namespace magcal::calib {
namespace {

namespace fs = std::filesystem;

Result<sim::Scenario> loadScenario(const std::string& name) {
    const fs::path file = fs::path(MAGCAL_SOURCE_DIR) / "data/scenarios" / (name + ".toml");
    std::ifstream in(file);
    if (!in) {
        return fail(ErrorCode::NOT_FOUND, file.string() + ": cannot open");
    }
    std::stringstream ss;
    ss << in.rdbuf();
    return sim::parseScenario(ss.str(), name + ".toml");
}

TEST(BoomColdScenario, IsAnUncalibratedBoomWithNoGroundSet) {
    auto sc = loadScenario("boom-cold");
    ASSERT_TRUE(sc) << sc.error().message;
    EXPECT_EQ(sc->name, "boom-cold");
    EXPECT_DOUBLE_EQ(sc->orbit.altitude_km, 500.0);
    EXPECT_EQ(sc->attitude.mode, sim::AttitudeMode::TUMBLING);
    // Offsets of 20–40 µT on every axis.
    for (double o : sc->spacecraft.offset_nT) {
        EXPECT_GE(std::abs(o), 20000.0);
        EXPECT_LE(std::abs(o), 40000.0);
    }
    // Gains 0.8–1.2 (the eigenvalues of M too) and a small, symmetric soft iron.
    Eigen::Matrix3d m;
    for (int i = 0; i < 9; ++i) {
        m(i / 3, i % 3) = sc->spacecraft.matrix[static_cast<std::size_t>(i)];
    }
    EXPECT_LT((m - m.transpose()).norm(), 1e-15);
    const Eigen::Vector3d ev = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(m).eigenvalues();
    for (int a = 0; a < 3; ++a) {
        EXPECT_GE(m(a, a), 0.8);
        EXPECT_LE(m(a, a), 1.2);
        EXPECT_GE(ev(a), 0.8);
        EXPECT_LE(ev(a), 1.2);
    }
    double offDiag = 0.0;
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) {
            offDiag = i != j ? std::max(offDiag, std::abs(m(i, j))) : offDiag;
        }
    }
    EXPECT_GT(offDiag, 0.0) << "soft iron present";
    EXPECT_LT(offDiag, 0.02) << "small soft iron";
    // No ground set: the downlink is the raw field (factory set = identity).
    EXPECT_FALSE(sc->output.onboardCalibration);
}

/// Simulated rows of a scenario with |B_ref| from wmm2025, in time order, and the truth.
struct SimRows {
    std::vector<Observation> rows;
    CalibrationParams truth;
};

Result<SimRows> simulate(const sim::Scenario& sc) {
    const std::vector<fs::path> dirs{fs::path(MAGCAL_SOURCE_DIR) / "data/wmm"};
    auto fields = sim::loadTruthFields(sc.field, dirs);
    if (!fields) {
        return tl::unexpected(fields.error());
    }
    auto ref = field::loadModel("wmm2025", dirs);
    if (!ref) {
        return tl::unexpected(ref.error());
    }
    std::mt19937_64 rng(sc.seed);
    auto simr = sim::Simulator::create(sc, *fields->main, fields->crustal.get(), rng);
    if (!simr) {
        return tl::unexpected(simr.error());
    }
    SimRows out;
    out.truth.matrix = simr->truth().matrix;
    out.truth.offset_nT = simr->truth().offset_nT;
    sim::SimSample s;
    while (simr->next(s) == sim::SimStatus::OK) {
        if (s.saturated) {
            continue;  // the physical checks
        }
        auto year = time::decimalYear(s.t_unix_s);
        field::FieldSample fsmp;
        if (!year || ref->at({*year, s.geodetic}, fsmp) != field::FieldStatus::OK) {
            continue;  // outside the reference model: a physical check
        }
        Observation o;
        for (int a = 0; a < 3; ++a) {
            o.field_S_nT[static_cast<std::size_t>(a)] = s.fieldDownlink_S_nT(a);
        }
        o.refMagnitude_nT = fsmp.F_nT;
        o.refSigma_nT = fsmp.sigmaF_nT;
        o.sensorSigma_nT = simr->truth().sensorSigma_nT;
        o.t_unix_s = s.t_unix_s;
        out.rows.push_back(o);
    }
    return out;
}

/// Rows the truth set accepts: the 25 % rule and the 5σ robust screen under the truth.
std::vector<bool> truthAccepts(std::span<const Observation> rows, const CalibrationParams& truth) {
    std::vector<bool> ok(rows.size());
    const std::vector<bool> out = robustOutliers(rows, truth, 5.0);
    for (std::size_t i = 0; i < rows.size(); ++i) {
        const double r = apply(truth, rows[i]).norm() - rows[i].refMagnitude_nT;
        ok[i] = std::abs(r) <= 0.25 * rows[i].refMagnitude_nT && !out[i];
    }
    return ok;
}

TEST(BoomColdAcceptance, NoStartSetKeepsTheDataAndReachesTheFloor) {
    if (!fs::exists(fs::path(MAGCAL_SOURCE_DIR) / "data/wmm/igrf14.wmm")) {
        GTEST_SKIP() << "data/wmm/igrf14.wmm is missing (the truth model)";
    }
    auto sc = loadScenario("boom-cold");
    ASSERT_TRUE(sc) << sc.error().message;
    auto sim = simulate(*sc);
    ASSERT_TRUE(sim) << sim.error().message;
    const std::vector<Observation>& all = sim->rows;
    ASSERT_GT(all.size(), 8000u);
    // A time-ordered split: the first 70 % train, the last 30 % test.
    const std::size_t nTrain = all.size() * 7 / 10;
    const std::span<const Observation> train = std::span(all).first(nTrain);
    const std::span<const Observation> test = std::span(all).subspan(nTrain);
    const ModelSpec spec{ModelKind::SYM, 0};

    // The factory (identity) set does not explain the data: the paper's rule alone would
    // reject most rows.
    const StartSetCheck identity = checkStartSet(train, CalibrationParams{});
    EXPECT_FALSE(identity.explains);

    auto res = calibrateFromRows(train, spec);  // no start set
    ASSERT_TRUE(res) << res.error().message;
    EXPECT_EQ(res->path, StartPath::BOOTSTRAP);
    EXPECT_EQ(res->rejectedByStartSet, identity.beyond);

    // ≥ 95 % of the rows the truth would accept are accepted.
    const std::vector<bool> ok = truthAccepts(train, sim->truth);
    std::size_t truthOk = 0, both = 0;
    for (std::size_t i = 0; i < train.size(); ++i) {
        truthOk += ok[i] ? 1U : 0U;
        both += (ok[i] && res->kept[i]) ? 1U : 0U;
    }
    const double acceptedFraction = static_cast<double>(both) / static_cast<double>(truthOk);

    // Every parameter within 4σ (σ inflated by √τ of the training residuals).
    const ParamVec t = pack(sim->truth, spec);
    double worst = 0.0;
    for (int i = 0; i < paramCount(spec); ++i) {
        const double z = std::abs(res->fit.values(i) - t(i)) / res->fit.sigma(i);
        worst = std::max(worst, z);
        EXPECT_LT(z, 4.0) << res->fit.names[static_cast<std::size_t>(i)] << " "
                          << res->fit.values(i) << " vs truth " << t(i) << " σ "
                          << res->fit.sigma(i);
    }

    // Test RMS against the empirical floor (the truth set on the same rows).
    const std::vector<bool> okTest = truthAccepts(test, sim->truth);
    ResidualAccumulator learned, floor;
    for (std::size_t i = 0; i < test.size(); ++i) {
        if (okTest[i]) {
            learned.add(apply(res->fit.params, test[i]).norm() - test[i].refMagnitude_nT);
            floor.add(apply(sim->truth, test[i]).norm() - test[i].refMagnitude_nT);
        }
    }
    const double ratio = learned.stats().rms_nT / floor.stats().rms_nT;
    std::printf(
        "boom-cold, %zu train rows: identity rejects %zu (%.1f %%); bootstrap keeps %zu; "
        "%.2f %% of the %zu truth-accepted rows accepted; worst |error|/σ %.2f "
        "(inflation %.2f); test RMS %.1f nT vs floor %.1f nT (ratio %.3f)\n",
        train.size(), identity.beyond,
        100.0 * static_cast<double>(identity.beyond) / static_cast<double>(train.size()),
        res->keptFinal, 100.0 * acceptedFraction, truthOk, worst, res->fit.sigmaInflation,
        learned.stats().rms_nT, floor.stats().rms_nT, ratio);
    EXPECT_GE(acceptedFraction, 0.95);
    EXPECT_LE(ratio, 1.10);
    EXPECT_FALSE(res->fit.anyUndetermined());
}

}  // namespace
}  // namespace magcal::calib
