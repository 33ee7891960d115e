// Unit tests of the replay's report unit (tools/replay/report.*, report_figures.cpp): the
// compared sets, their figures against lib/calib's own functions, the angular change against
// the baseline, the closing warnings, and the Markdown sections, on hand-made rows.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <string>
#include <vector>

#include "calib/calib.hpp"
#include "replay/fit.hpp"
#include "replay/report.hpp"
#include "synthetic_rows.hpp"

namespace {

using namespace magcal;

/// A result with the fixed sets (default, existing = the truth, one compare) and an NLLS fit.
replay::ReplayResult reportFixture() {
    const auto truth = replay_test::knownSet();
    auto res = replay_test::syntheticResult(2000, truth, 25.0, 9);
    res.options.uncalibrate = "g=0.82,0.88,0.86;b=34600,-5970,-130";
    auto compare = calib::parseSet("g=0.8,0.9,0.85;b=34000,-6000,0");
    EXPECT_TRUE(compare);
    replay::addFixedSets(res, truth, {{"other", *compare}});
    replay::FitContext ctx;
    ctx.spec = calib::ModelSpec{calib::ModelKind::DIAG, 0};
    for (auto& f : replay::fitMethods(res, {"nlls"}, ctx)) {
        res.sets.push_back(std::move(f));
    }
    replay::computeFigures(res, calib::ModelKind::DIAG);
    replay::computeAngles(res);
    return res;
}

TEST(ReplayReport, FixedSetsInOrderWithTheirOrigins) {
    const auto res = reportFixture();
    ASSERT_EQ(res.sets.size(), 4U);
    const char* names[] = {"default", "existing", "other", "nlls"};
    const char* origins[] = {"default", "existing", "compare", "fit"};
    for (std::size_t k = 0; k < 4; ++k) {
        EXPECT_EQ(res.sets[k].name, names[k]);
        EXPECT_EQ(res.sets[k].origin, origins[k]);
    }
    EXPECT_EQ(res.sets[0].params.matrix, Eigen::Matrix3d::Identity());
    EXPECT_EQ(res.sets[1].model.kind, calib::ModelKind::DIAG);  // diagonal matrix
}

TEST(ReplayReport, FiguresOfFixedSetsAreLibCalibsOwn) {
    const auto res = reportFixture();
    const auto train = res.train().materialise();
    const auto val = res.val().materialise();
    const auto test = res.test().materialise();
    for (std::size_t k = 0; k < 3; ++k) {
        const replay::SetResult& s = res.sets[k];
        SCOPED_TRACE(s.name);
        for (const auto& [got, obs] :
             {std::pair{s.train, &train}, std::pair{s.val, &val}, std::pair{s.test, &test}}) {
            const auto want = calib::magnitudeError(*obs, s.params);
            EXPECT_EQ(got.n, want.n);
            EXPECT_DOUBLE_EQ(got.mean_abs_nT, want.mean_abs_nT);
            EXPECT_DOUBLE_EQ(got.rms_nT, want.rms_nT);
            EXPECT_DOUBLE_EQ(got.max_nT, want.max_nT);
        }
    }
    // The truth set sits at the noise (25 nT RMS); the identity is kilo-nT off.
    EXPECT_NEAR(res.sets[1].test.rms_nT, 25.0, 3.0);
    EXPECT_GT(res.sets[0].test.mean_abs_nT, 1000.0);
    // A fit carries its own report's figures.
    const replay::SetResult& nlls = res.sets[3];
    ASSERT_TRUE(nlls.fit.has_value());
    EXPECT_EQ(nlls.test.n, nlls.fit->test.n);
    EXPECT_EQ(nlls.test.rms_nT, nlls.fit->test.rms_nT);
    EXPECT_NEAR(nlls.test.rms_nT, 25.0, 3.0);
}

TEST(ReplayReport, AnglesAgainstTheExistingBaselineEqualAngularChange) {
    const auto res = reportFixture();
    EXPECT_EQ(res.baseline, "existing");
    ASSERT_EQ(res.angles.size(), 3U);  // default, other, nlls against existing
    const auto test = res.test().materialise();
    for (const auto& a : res.angles) {
        EXPECT_EQ(a.a, "existing");
        const replay::SetResult* b = nullptr;
        for (const auto& s : res.sets) {
            if (s.name == a.b) {
                b = &s;
            }
        }
        ASSERT_NE(b, nullptr) << a.b;
        const auto want = calib::angularChange(test, res.sets[1].params, b->params);
        EXPECT_EQ(a.n, want.n);
        EXPECT_DOUBLE_EQ(a.mean_deg, want.mean_deg);
        EXPECT_DOUBLE_EQ(a.max_deg, want.max_deg);
    }
}

TEST(ReplayReport, WithoutUncalibrateTheBaselineIsDefault) {
    auto res = replay_test::syntheticResult(300, replay_test::knownSet(), 25.0, 10);
    replay::addFixedSets(res, std::nullopt, {});
    ASSERT_EQ(res.sets.size(), 1U);
    replay::computeFigures(res, calib::ModelKind::DIAG);
    replay::computeAngles(res);
    EXPECT_EQ(res.baseline, "default");
    EXPECT_TRUE(res.angles.empty());  // nothing else to compare
}

TEST(ReplayReport, FinishAddsTheSkippedRowsWarningAndRejectsAMissingTruthFile) {
    auto res = replay_test::syntheticResult(300, replay_test::knownSet(), 25.0, 11);
    res.skippedRows = 4;
    ASSERT_TRUE(replay::finishReport(res));
    ASSERT_EQ(res.warnings.size(), 1U);
    EXPECT_EQ(res.warnings[0], "4 malformed rows skipped (use --strict to make them fatal)");
    res.options.truth = "/nonexistent/truth.json";
    auto bad = replay::finishReport(res);
    ASSERT_FALSE(bad);
    EXPECT_NE(bad.error().message.find("/nonexistent/truth.json"), std::string::npos)
        << bad.error().message;
}

TEST(ReplayReport, MarkdownHasEverySectionAndJsonEverySet) {
    auto res = reportFixture();
    res.rejects.assign(calib::REJECT_REASON_COUNT, 0);
    res.rejects[static_cast<std::size_t>(calib::RejectReason::SATURATED)] = 2;
    const std::string md = replay::markdownReport(res);
    for (const char* h :
         {"# magcal replay: synthetic.csv", "## Test error per set (paper Table 2)",
          "## Parameters with 1σ (paper Table 3)", "## Angular change between sets (paper Fig. 11)",
          "## Rejected samples by reason", "## Fits", "## Observability and data warnings",
          "| SATURATED | 2 |", "| existing vs nlls |", "| gx |"}) {
        EXPECT_NE(md.find(h), std::string::npos) << h;
    }
    const auto j = nlohmann::json::parse(replay::jsonReport(res));
    ASSERT_EQ(j["sets"].size(), 4U);
    EXPECT_EQ(j["split"]["kind"], "time");
    EXPECT_EQ(j["sets"][3]["name"], "nlls");
    EXPECT_TRUE(j["sets"][3]["sigma"].is_object());
}

}  // namespace
