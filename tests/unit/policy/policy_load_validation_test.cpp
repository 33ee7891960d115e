// SPDX-License-Identifier: Apache-2.0
// A ground set (load, compare) must be a set this daemon can run as declared: its model known
// and no richer than calibration.model, its M of that model's structure, its hk terms on the
// configured channels in order. Otherwise it is refused with the reason, and nothing changes.
#include <gtest/gtest.h>

#include <ostream>
#include <string>

#include "calib/types.hpp"
#include "policy/policy.hpp"

namespace {

namespace pol = magcal::policy;
using magcal::calib::CalibrationParams;

constexpr std::uint32_t MODEL_UNKNOWN = 0, MODEL_BIAS = 1, MODEL_DIAG = 2, MODEL_SYM = 3;
constexpr std::uint32_t CH_TEMP = 1, CH_CURRENT = 2, CH_AUX3 = 8;

pol::PolicyConfig daemonConfig(std::uint32_t model, std::vector<std::uint32_t> hk = {}) {
    pol::PolicyConfig c;
    c.mode = pol::Mode::MANUAL;
    c.sensorId = 3;
    c.modelKind = model;
    c.hkChannels = std::move(hk);
    return c;
}

CalibrationParams symSet() {
    CalibrationParams p;
    p.matrix << 1.01, 0.02, 0.0, 0.02, 0.99, 0.01, 0.0, 0.01, 1.0;
    p.offset_nT << 100.0, -50.0, 20.0;
    return p;
}

pol::Command load(std::uint64_t id, const CalibrationParams& set, std::uint32_t model,
                  std::array<std::uint32_t, 4> hk = {}) {
    pol::Command c;
    c.commandId = id;
    c.sensorId = 3;
    c.kind = pol::CommandKind::LOAD;
    c.setA = set;
    c.declA = {true, model, hk};
    return c;
}

struct Case {
    const char* name;
    std::uint32_t daemonModel;
    std::vector<std::uint32_t> daemonHk;
    CalibrationParams set;
    std::uint32_t declaredModel;
    std::array<std::uint32_t, 4> declaredHk;
    const char* reason;  ///< in the ack's message
};

CalibrationParams antisymmetric() {
    CalibrationParams p = symSet();
    p.matrix(0, 1) = 0.05;
    p.matrix(1, 0) = -0.05;
    return p;
}

CalibrationParams withHk(int terms) {
    CalibrationParams p = symSet();
    p.hkCount = static_cast<std::uint8_t>(terms);
    for (int k = 0; k < terms; ++k) {
        p.hk_nT_per_unit.col(k) << 1.0, 2.0, 3.0;
    }
    return p;
}

void PrintTo(const Case& c, std::ostream* os) {
    *os << c.name;
}

class LoadValidation : public ::testing::TestWithParam<Case> {};

TEST_P(LoadValidation, IsRefusedWithTheReasonAndChangesNothing) {
    const Case& k = GetParam();
    pol::Policy p(daemonConfig(k.daemonModel, k.daemonHk), CalibrationParams{}, 0.0);
    const auto r = p.handle(load(7, k.set, k.declaredModel, k.declaredHk), 1.0);
    EXPECT_FALSE(r.accepted);
    EXPECT_EQ(r.reason, pol::AckReason::BAD_ARGUMENT);
    EXPECT_NE(r.message.find(k.reason), std::string::npos) << r.message;
    EXPECT_EQ(p.candidate(), nullptr) << "a refused load became the candidate";
    EXPECT_EQ(p.ground(), nullptr);
    pol::Event e;
    EXPECT_FALSE(p.popEvent(e)) << "a refused load queued an event";
    // Remembered like every rejected command: the repeat is refused the same way.
    const auto again = p.handle(load(7, k.set, k.declaredModel, k.declaredHk), 2.0);
    EXPECT_TRUE(again.duplicate);
    EXPECT_FALSE(again.accepted);
}

INSTANTIATE_TEST_SUITE_P(
    Faults, LoadValidation,
    ::testing::Values(
        Case{"model_unknown", MODEL_SYM, {}, symSet(), MODEL_UNKNOWN, {}, "MODEL_UNKNOWN"},
        Case{"model_out_of_range", MODEL_SYM, {}, symSet(), 9, {}, "not bias, diag or sym"},
        Case{
            "antisymmetric_on_sym", MODEL_SYM, {}, antisymmetric(), MODEL_SYM, {}, "not symmetric"},
        Case{"sym_on_diag", MODEL_DIAG, {}, symSet(), MODEL_SYM, {}, "cannot run on this diag"},
        Case{"off_diagonal_declared_diag",
             MODEL_SYM,
             {},
             symSet(),
             MODEL_DIAG,
             {},
             "off the diagonal"},
        Case{"hk_channel_not_configured",
             MODEL_SYM,
             {CH_TEMP},
             withHk(1),
             MODEL_SYM,
             {CH_AUX3, 0, 0, 0},
             "names channel 8"},
        Case{"hk_on_a_daemon_without_hk",
             MODEL_SYM,
             {},
             withHk(1),
             MODEL_SYM,
             {CH_TEMP, 0, 0, 0},
             "hk_channels: none"},
        Case{"hk_channels_swapped",
             MODEL_SYM,
             {CH_TEMP, CH_CURRENT},
             withHk(2),
             MODEL_SYM,
             {CH_CURRENT, CH_TEMP, 0, 0},
             "names channel 2"}),
    [](const auto& tp) { return std::string(tp.param.name); });

TEST(LoadValidation, SetsThatFitAreAccepted) {
    struct Ok {
        std::uint32_t daemon;
        std::vector<std::uint32_t> hk;
        CalibrationParams set;
        std::uint32_t model;
        std::array<std::uint32_t, 4> declared;
    };
    CalibrationParams diag;
    diag.matrix.diagonal() << 1.1, 0.9, 1.0;
    const Ok oks[] = {
        {MODEL_SYM, {}, symSet(), MODEL_SYM, {}},
        {MODEL_SYM, {}, diag, MODEL_DIAG, {}},
        {MODEL_DIAG, {}, diag, MODEL_DIAG, {}},
        {MODEL_SYM, {}, CalibrationParams{}, MODEL_BIAS, {}},
        {MODEL_SYM, {CH_TEMP, CH_CURRENT}, withHk(2), MODEL_SYM, {CH_TEMP, CH_CURRENT, 0, 0}},
        // Only the first configured channel given: the second term's coefficients stay 0.
        {MODEL_SYM, {CH_TEMP, CH_CURRENT}, withHk(1), MODEL_SYM, {CH_TEMP, 0, 0, 0}},
    };
    std::uint64_t id = 1;
    for (const auto& k : oks) {
        pol::Policy p(daemonConfig(k.daemon, k.hk), CalibrationParams{}, 0.0);
        const auto r = p.handle(load(id++, k.set, k.model, k.declared), 1.0);
        EXPECT_TRUE(r.accepted) << r.message;
        EXPECT_NE(p.candidate(), nullptr);
    }
}

TEST(LoadValidation, AnUndeclaredSetOrAnUncheckedDaemonSkipsTheCheck) {
    // In-process sets (tests, the daemon's own) carry no declaration.
    pol::Policy p(daemonConfig(MODEL_SYM), CalibrationParams{}, 0.0);
    pol::Command c = load(1, antisymmetric(), MODEL_SYM);
    c.declA.declared = false;
    EXPECT_TRUE(p.handle(c, 1.0).accepted);
    pol::Policy unchecked(daemonConfig(0), CalibrationParams{}, 0.0);
    EXPECT_TRUE(unchecked.handle(load(2, antisymmetric(), MODEL_UNKNOWN), 1.0).accepted);
}

TEST(LoadValidation, CompareChecksBothSets) {
    pol::Policy p(daemonConfig(MODEL_SYM), CalibrationParams{}, 0.0);
    pol::Command c;
    c.commandId = 5;
    c.sensorId = 3;
    c.kind = pol::CommandKind::COMPARE;
    c.compareOrbits = 1;
    c.setA = symSet();
    c.declA = {true, MODEL_SYM, {}};
    c.setB = antisymmetric();
    c.declB = {true, MODEL_SYM, {}};
    const auto r = p.handle(c, 1.0);
    EXPECT_FALSE(r.accepted);
    EXPECT_NE(r.message.find("set B: "), std::string::npos) << r.message;
}

}  // namespace
