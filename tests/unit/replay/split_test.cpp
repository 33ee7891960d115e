// Unit tests of the replay's split unit (tools/replay/split.*): --split parsing and its
// errors, and the assignment of accepted samples on hand-made rows (no file, no field model).
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>
#include <string>
#include <vector>

#include "replay/split.hpp"

namespace {

using namespace magcal;
using replay::SplitSpec;

/// n rows at 1 s, all accepted.
struct Rows {
    std::vector<replay::Row> data;
    std::vector<std::size_t> accepted;
    explicit Rows(std::size_t n) : data(n), accepted(n) {
        for (std::size_t i = 0; i < n; ++i) {
            data[i].t_unix_s = 1.8e9 + static_cast<double>(i);
        }
        std::iota(accepted.begin(), accepted.end(), std::size_t{0});
    }
};

std::array<std::size_t, 4> countParts(const std::vector<std::uint8_t>& part) {
    std::array<std::size_t, 4> c{};
    for (auto p : part) {
        ++c.at(p);
    }
    return c;
}

TEST(ReplaySplitParse, EveryKindAndItsDefaults) {
    auto r = replay::parseSplit("random:7,1,2,seed=9");
    ASSERT_TRUE(r) << r.error().message;
    EXPECT_EQ(r->kind, SplitSpec::Kind::RANDOM);
    EXPECT_DOUBLE_EQ(r->a, 0.7);
    EXPECT_DOUBLE_EQ(r->b, 0.1);
    EXPECT_DOUBLE_EQ(r->c, 0.2);
    EXPECT_EQ(r->seed, 9U);
    auto d = replay::parseSplit("date:2026-06-03");
    ASSERT_TRUE(d) << d.error().message;
    EXPECT_EQ(d->kind, SplitSpec::Kind::DATE);
    EXPECT_EQ(d->date_unix_s, 1780444800.0);
    EXPECT_DOUBLE_EQ(d->b, 0.1);  // the paper's 675/75
    auto o = replay::parseSplit("orbit:3,1,3");
    ASSERT_TRUE(o) << o.error().message;
    EXPECT_TRUE(o->orbitCounts);
    EXPECT_EQ(o->a, 3.0);
    auto of = replay::parseSplit("orbit:0.5,0.25,0.25");
    ASSERT_TRUE(of) << of.error().message;
    EXPECT_FALSE(of->orbitCounts);
    auto t = replay::parseSplit("time:6, 2 ,2");
    ASSERT_TRUE(t) << t.error().message;
    EXPECT_EQ(t->kind, SplitSpec::Kind::TIME);
    EXPECT_DOUBLE_EQ(t->a, 0.6);
    EXPECT_DOUBLE_EQ(t->b, 0.2);
    EXPECT_DOUBLE_EQ(t->c, 0.2);
    EXPECT_STREQ(replay::toString(SplitSpec::Kind::TIME), "time");
}

TEST(ReplaySplitParse, ErrorsNameTheOptionAndTheBadItem) {
    auto expectError = [](const std::string& text, const std::string& needle) {
        auto r = replay::parseSplit(text);
        ASSERT_FALSE(r) << text;
        EXPECT_NE(r.error().message.find(needle), std::string::npos) << r.error().message;
        EXPECT_NE(r.error().message.find("--split '" + text + "'"), std::string::npos)
            << r.error().message;
    };
    expectError("random:0.7,0.1", "needs three shares");
    expectError("time:0.7,0.1", "needs three shares");
    expectError("time:0,0.5,0.5", "the train share must be positive");
    expectError("time:0.7,-0.1,0.4", "negative share");
    expectError("time:0.7,0.1,0.2,seed=3", "'seed=3' is not a finite number");
    expectError("time:0.7,x,0.2", "'x' is not a finite number");
    expectError("date:2026-6-3", "YYYY-MM-DD");
    expectError("date:2026-02-30", "bad date '2026-02-30'");
    expectError("date:2026-06-03,val=1.5", "val must be in [0, 1)");
    expectError("date:2026-06-03,test=1", "unknown item 'test=1'");
    expectError("hours:1,2,3", "unknown kind 'hours' (date, random, orbit or time)");
    auto noColon = replay::parseSplit("random");
    ASSERT_FALSE(noColon);
    EXPECT_NE(noColon.error().message.find("time:TRAIN,VAL,TEST"), std::string::npos);
}

TEST(ReplaySplitAssign, RandomSharesAreExactAndSeeded) {
    Rows rows(1000);
    auto spec = replay::parseSplit("random:0.7,0.1,0.2,seed=3");
    ASSERT_TRUE(spec);
    const auto part = replay::assignParts(*spec, rows.data, rows.accepted, {});
    const auto c = countParts(part);
    EXPECT_EQ(c[replay::TRAIN], 700U);
    EXPECT_EQ(c[replay::VAL], 100U);
    EXPECT_EQ(c[replay::TEST], 200U);
    EXPECT_EQ(part, replay::assignParts(*spec, rows.data, rows.accepted, {}));
    auto other = replay::parseSplit("random:0.7,0.1,0.2,seed=4");
    ASSERT_TRUE(other);
    EXPECT_NE(part, replay::assignParts(*other, rows.data, rows.accepted, {}));
    // Shuffled: test samples are spread over the file, not a block at its end.
    EXPECT_NE(std::find(part.begin(), part.begin() + 100, replay::TEST), part.begin() + 100);
}

TEST(ReplaySplitAssign, DateSplitTestsEverythingFromTheDate) {
    Rows rows(1000);
    SplitSpec spec;
    spec.kind = SplitSpec::Kind::DATE;
    spec.date_unix_s = 1.8e9 + 600.0;
    spec.b = 0.25;
    const auto part = replay::assignParts(spec, rows.data, rows.accepted, {});
    for (std::size_t k = 0; k < part.size(); ++k) {
        EXPECT_EQ(part[k] == replay::TEST, k >= 600) << k;
    }
    const auto c = countParts(part);
    EXPECT_EQ(c[replay::VAL], 150U);  // 25 % of the 600 before the date
    EXPECT_EQ(c[replay::TRAIN], 450U);
}

TEST(ReplaySplitAssign, OrbitSplitCountsAscendingCrossingsAndDropsLaterOrbits) {
    // 10 orbits of 100 samples; the latitude's sign carrier is a sine per orbit.
    Rows rows(1000);
    std::vector<double> lat(rows.data.size());
    for (std::size_t i = 0; i < lat.size(); ++i) {
        lat[i] = std::sin(2.0 * M_PI * (static_cast<double>(i) + 0.5) / 100.0);
    }
    auto counts = replay::parseSplit("orbit:3,1,2");
    ASSERT_TRUE(counts);
    const auto part = replay::assignParts(*counts, rows.data, rows.accepted, lat);
    for (std::size_t k = 0; k < part.size(); ++k) {
        const std::size_t orbit = k / 100;
        const std::uint8_t want = orbit < 3   ? replay::TRAIN
                                  : orbit < 4 ? replay::VAL
                                  : orbit < 6 ? replay::TEST
                                              : replay::UNUSED;
        ASSERT_EQ(part[k], want) << "sample " << k;
    }
    auto fractions = replay::parseSplit("orbit:0.5,0.2,0.3");
    ASSERT_TRUE(fractions);
    const auto c = countParts(replay::assignParts(*fractions, rows.data, rows.accepted, lat));
    EXPECT_EQ(c[replay::TRAIN], 500U);
    EXPECT_EQ(c[replay::VAL], 200U);
    EXPECT_EQ(c[replay::TEST], 300U);
    EXPECT_EQ(c[replay::UNUSED], 0U);
}

TEST(ReplaySplitAssign, TimeSplitIsInTimeOrderWithRoundedShares) {
    Rows rows(1001);
    // Every other row accepted: the fractions are of the accepted samples, not of the rows.
    std::vector<std::size_t> accepted;
    for (std::size_t i = 0; i < rows.data.size(); i += 2) {
        accepted.push_back(i);
    }
    ASSERT_EQ(accepted.size(), 501U);
    auto spec = replay::parseSplit("time:0.6,0.15,0.25");
    ASSERT_TRUE(spec) << spec.error().message;
    const auto part = replay::assignParts(*spec, rows.data, accepted, {});
    // round(0.6·501) = 301 train, round(0.15·501) = 75 validation, 125 test, in that order.
    for (std::size_t k = 0; k < part.size(); ++k) {
        const std::uint8_t want = k < 301 ? replay::TRAIN : k < 376 ? replay::VAL : replay::TEST;
        ASSERT_EQ(part[k], want) << "sample " << k;
    }
    // No test share: everything after training is validation (never out of range).
    auto noTest = replay::parseSplit("time:0.9,0.1,0");
    ASSERT_TRUE(noTest);
    const auto c = countParts(replay::assignParts(*noTest, rows.data, accepted, {}));
    EXPECT_EQ(c[replay::TRAIN] + c[replay::VAL], 501U);
    EXPECT_EQ(c[replay::TEST], 0U);
}

TEST(ReplaySplitApply, FillsTheSplitsAndRefusesTooFewTrainingSamples) {
    Rows rows(100);
    replay::ReplayResult res;
    res.data = rows.data;
    res.options.file = "x.csv";
    res.options.split = "time:0.5,0.2,0.3";
    auto spec = replay::parseSplit(res.options.split);
    ASSERT_TRUE(spec);
    const calib::ModelSpec model{calib::ModelKind::DIAG, 0};
    ASSERT_TRUE(replay::applySplit(*spec, model, rows.accepted, {}, res));
    EXPECT_EQ(res.splitKind, "time");
    EXPECT_EQ(res.trainCount, 50U);
    EXPECT_EQ(res.train().size(), 50U);
    EXPECT_EQ(res.val().size(), 20U);
    EXPECT_EQ(res.test().size(), 30U);
    EXPECT_EQ(res.train().rows().back(), 49U);
    EXPECT_EQ(res.val().rows().front(), 50U);
    EXPECT_EQ(res.test().rows().front(), 70U);
    EXPECT_TRUE(res.warnings.empty());

    replay::ReplayResult few;
    few.data = rows.data;
    few.options.file = "x.csv";
    few.options.split = "time:0.05,0.05,0.9";
    auto fewSpec = replay::parseSplit(few.options.split);
    ASSERT_TRUE(fewSpec);
    auto r = replay::applySplit(*fewSpec, model, rows.accepted, {}, few);
    ASSERT_FALSE(r);
    EXPECT_NE(r.error().message.find("x.csv: the split 'time:0.05,0.05,0.9' leaves 5 training "
                                     "samples, too few for 6 parameters"),
              std::string::npos)
        << r.error().message;

    replay::ReplayResult noTest;
    noTest.data = rows.data;
    auto noTestSpec = replay::parseSplit("time:0.8,0.2,0");
    ASSERT_TRUE(noTestSpec);
    ASSERT_TRUE(replay::applySplit(*noTestSpec, model, rows.accepted, {}, noTest));
    ASSERT_EQ(noTest.warnings.size(), 1U);
    EXPECT_EQ(noTest.warnings[0], "the test split is empty: Table 2 uses no data");
}

}  // namespace
