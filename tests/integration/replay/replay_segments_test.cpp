// SPDX-License-Identifier: Apache-2.0
// `magcal replay --segments` on a step-change recording (lib/sim through the telemetry writer,
// the columns magcal simulate writes): the change is found within 0.25 orbit of the step, each
// segment's parameters are within 4σ of its truth (before and after the step), and the report
// says when the calibration moved, as a date. Also `--methods ekf` runs the EKF.
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <random>
#include <string>

#include <gtest/gtest.h>

#include "calib/params.hpp"
#include "core/time.hpp"
#include "replay/replay.hpp"
#include "sim/simulator.hpp"
#include "sim/truth_field.hpp"
#include "sim_csv.hpp"

namespace {

using namespace magcal;
namespace fs = std::filesystem;

struct StepFile {
    fs::path csv;
    sim::EventTruth event;
    double period_s{0.0};
};

/// The step-change scenario as a CSV (once per process), with its event's truths.
const StepFile& stepFile() {
    static const StepFile f = [] {
        StepFile out;
        auto sc = replay_test::loadScenario("step-change");
        EXPECT_TRUE(sc) << sc.error().message;
        const fs::path dir =
            fs::temp_directory_path() / ("magcal_segments_" + std::to_string(::getpid()));
        fs::create_directories(dir);
        out.csv = dir / "step-change.csv";
        auto w = replay_test::writeSimCsv(*sc, out.csv);
        EXPECT_TRUE(w) << w.error().message;
        // The same scenario and seed give the same simulator: its events' truths.
        const std::vector<fs::path> dirs{replay_test::sourceDir() / "data/wmm"};
        auto fields = sim::loadTruthFields(sc->field, dirs);
        EXPECT_TRUE(fields) << fields.error().message;
        std::mt19937_64 rng(sc->seed);
        auto simr = sim::Simulator::create(*sc, *fields->main, fields->crustal.get(), rng);
        EXPECT_TRUE(simr) << simr.error().message;
        const auto events = simr->eventTruths();
        EXPECT_EQ(events.size(), 1U);
        if (!events.empty()) {
            out.event = events.front();
        }
        out.period_s = simr->orbit().period_s();
        return out;
    }();
    return f;
}

calib::CalibrationParams asSet(const sim::TruthParams& t) {
    calib::CalibrationParams p;
    p.matrix = t.matrix;
    p.offset_nT = t.offset_nT;
    return p;
}

TEST(ReplaySegments, StepChangeFoundWithinAQuarterOrbitAndEachSegmentAtItsTruth) {
    const StepFile& f = stepFile();
    ASSERT_GT(f.period_s, 0.0);
    replay::ReplayOptions o;
    o.file = f.csv;
    o.model = "sym";
    o.methods = "nlls";
    o.segments = true;
    auto r = replay::runPipeline(o);
    ASSERT_TRUE(r) << r.error().message;
    ASSERT_TRUE(r->segmentation) << r->segmentsError;
    const calib::Segmentation& sg = *r->segmentation;
    ASSERT_EQ(sg.changes.size(), 1U) << replay::markdownReport(*r);
    ASSERT_EQ(sg.segments.size(), 2U);
    const double dt = sg.changes[0].t_unix_s - f.event.t_unix_s;
    std::printf("step found %.1f s (%.4f orbit) from the step; gain %.1f, penalty %.1f\n", dt,
                dt / f.period_s, sg.changes[0].gain, sg.changes[0].penalty);
    EXPECT_LE(std::abs(dt), 0.25 * f.period_s);

    const calib::ModelSpec spec{calib::ModelKind::SYM, 0};
    const calib::ParamVec before = calib::pack(asSet(f.event.before), spec);
    const calib::ParamVec after = calib::pack(asSet(f.event.after), spec);
    for (std::size_t s = 0; s < 2; ++s) {
        const calib::FitReport& fit = sg.segments[s].fit;
        const calib::ParamVec& truth = s == 0 ? before : after;
        ASSERT_EQ(fit.values.size(), truth.size());
        for (Eigen::Index i = 0; i < truth.size(); ++i) {
            const auto k = static_cast<std::size_t>(i);
            EXPECT_LE(std::abs(fit.values(i) - truth(i)), 4.0 * fit.sigma(i))
                << "segment " << s + 1 << " " << fit.names[k] << " = " << fit.values(i) << " ± "
                << fit.sigma(i) << ", truth " << truth(i);
        }
    }
    // The report says when, as a date.
    const std::string md = replay::markdownReport(*r);
    auto day = time::formatIso8601(sg.changes[0].t_unix_s, 0);
    ASSERT_TRUE(day);
    const std::string date = day->substr(0, 10);  // YYYY-MM-DD
    EXPECT_NE(md.find("The calibration moved on " + date), std::string::npos) << md;
    EXPECT_NE(md.find("## Segments"), std::string::npos);
    EXPECT_NE(replay::jsonReport(*r).find("\"segments\""), std::string::npos);
}

TEST(ReplaySegments, MethodsEkfRunsTheEkf) {
    const StepFile& f = stepFile();
    replay::ReplayOptions o;
    o.file = f.csv;
    o.model = "sym";
    o.methods = "ekf,nlls";
    auto r = replay::runPipeline(o);
    ASSERT_TRUE(r) << r.error().message;
    const replay::SetResult* ekf = nullptr;
    const replay::SetResult* nlls = nullptr;
    for (const auto& s : r->sets) {
        ekf = s.name == "ekf" ? &s : ekf;
        nlls = s.name == "nlls" ? &s : nlls;
    }
    ASSERT_NE(ekf, nullptr);
    ASSERT_NE(nlls, nullptr);
    ASSERT_TRUE(ekf->error.empty()) << ekf->error;
    ASSERT_TRUE(ekf->fit);
    EXPECT_EQ(ekf->fit->method, "ekf");
    // With process noise the EKF follows the step: its offset at the end of the recording is
    // the post-step one, within 100 nT on x, while the batch fit blends before and after
    // (about half of the 1500 nT step).
    const double after_x = f.event.after.offset_nT.x();
    std::printf("o_x: ekf %.1f nT, nlls %.1f nT, truth after the step %.1f nT\n",
                ekf->params.offset_nT.x(), nlls->params.offset_nT.x(), after_x);
    EXPECT_LT(std::abs(ekf->params.offset_nT.x() - after_x), 100.0);
    EXPECT_GT(std::abs(nlls->params.offset_nT.x() - after_x), 300.0);
}

}  // namespace
