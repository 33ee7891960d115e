// SPDX-License-Identifier: Apache-2.0
// daemon/policy: bounds, manual and auto activation, rollback, observability gate, commands and
// idempotency, and the A/B comparison against an offline recomputation with lib/calib metrics.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "app/store_mapping.hpp"
#include "calib/calib.hpp"
#include "policy/policy.hpp"
#include "synthetic.hpp"

namespace {

using namespace policy_test;

pol::PolicyConfig testConfig(pol::Mode mode) {
    pol::PolicyConfig c;
    c.mode = mode;
    c.holdoutEvery = 5;
    c.minValidationSamples = 100;
    c.sensorId = 3;
    return c;
}

pol::Command command(std::uint64_t id, pol::CommandKind kind) {
    pol::Command c;
    c.commandId = id;
    c.sensorId = 3;
    c.kind = kind;
    return c;
}

std::vector<pol::Event> drain(pol::Policy& p) {
    std::vector<pol::Event> out;
    pol::Event e;
    while (p.popEvent(e)) {
        out.push_back(e);
    }
    return out;
}

bool sameSet(const CalibrationParams& a, const CalibrationParams& b) {
    return a.matrix == b.matrix && a.offset_nT == b.offset_nT;
}

double meanAbsResidual(const std::vector<Observation>& data, const CalibrationParams& p) {
    return calib::magnitudeError(data, p).mean_abs_nT;
}

void expectRelNear(double a, double b, double rel) {
    EXPECT_LE(std::abs(a - b), rel * std::max(std::abs(b), 1e-300)) << a << " vs " << b;
}

// ---------------------------------------------------------------------------------------------

TEST(PolicyBounds, NamesParameterValueAndBound) {
    const pol::Bounds b;
    CalibrationParams s = truthSet();
    EXPECT_TRUE(pol::checkBounds(s, b).ok);

    CalibrationParams g = s;
    g.matrix(1, 1) = 2.5;
    pol::BoundsCheck c = pol::checkBounds(g, b);
    EXPECT_FALSE(c.ok);
    EXPECT_STREQ(c.param.data(), "M22");
    EXPECT_DOUBLE_EQ(c.value, 2.5);
    EXPECT_DOUBLE_EQ(c.bound, 2.0);
    EXPECT_EQ(std::string(c.message.data()), "M22=2.5 above gain_max 2");

    CalibrationParams o = s;
    o.offset_nT.z() = -250000.0;
    c = pol::checkBounds(o, b);
    EXPECT_STREQ(c.param.data(), "o_z");
    EXPECT_NE(std::string(c.message.data()).find("offset_max_nT"), std::string::npos);

    CalibrationParams x = s;
    x.matrix(0, 2) = 0.3;
    c = pol::checkBounds(x, b);
    EXPECT_STREQ(c.param.data(), "M13");
    EXPECT_DOUBLE_EQ(c.bound, 0.2);

    CalibrationParams lo = s;
    lo.matrix(2, 2) = 0.4;
    EXPECT_STREQ(pol::checkBounds(lo, b).param.data(), "M33");

    CalibrationParams n = s;
    n.offset_nT.y() = std::nan("");
    c = pol::checkBounds(n, b);
    EXPECT_TRUE(c.nonFinite);
    EXPECT_STREQ(c.param.data(), "o_y");

    // change bound per activation
    CalibrationParams far = s;
    far.offset_nT.x() += 25000.0;
    EXPECT_TRUE(pol::checkBounds(far, b).ok);
    c = pol::checkBounds(far, b, &s);
    EXPECT_FALSE(c.ok);
    EXPECT_TRUE(c.change);
    EXPECT_STREQ(c.param.data(), "o_x");
    EXPECT_DOUBLE_EQ(c.bound, 20000.0);
}

TEST(PolicyBounds, OutOfBoundsUploadIsRejectedAndChangesNothing) {
    pol::Policy p(testConfig(pol::Mode::MANUAL), truthSet());
    const std::uint64_t v0 = p.lastVersion();
    pol::Command load = command(11, pol::CommandKind::LOAD);
    load.setA = truthSet();
    load.setA.matrix(1, 1) = 2.3;
    const pol::CommandResult r = p.handle(load, 100.0);
    EXPECT_FALSE(r.accepted);
    EXPECT_EQ(r.reason, pol::AckReason::OUT_OF_BOUNDS);
    EXPECT_NE(r.message.find("M22=2.3 above gain_max 2"), std::string::npos) << r.message;
    EXPECT_TRUE(sameSet(p.active().params, truthSet()));
    EXPECT_EQ(p.candidate(), nullptr);
    EXPECT_EQ(p.lastVersion(), v0);
    EXPECT_TRUE(drain(p).empty());

    // a non-finite upload is a bad argument; a compare with an out-of-bounds set is refused
    pol::Command nan = command(12, pol::CommandKind::LOAD);
    nan.setA = truthSet();
    nan.setA.matrix(0, 0) = INFINITY;
    EXPECT_EQ(p.handle(nan, 101.0).reason, pol::AckReason::BAD_ARGUMENT);
    pol::Command cmp = command(13, pol::CommandKind::COMPARE);
    cmp.setA = truthSet();
    cmp.setB = truthSet();
    cmp.setB.offset_nT.x() = 300000.0;
    cmp.compareOrbits = 3;
    const pol::CommandResult rc = p.handle(cmp, 102.0);
    EXPECT_EQ(rc.reason, pol::AckReason::OUT_OF_BOUNDS);
    EXPECT_NE(rc.message.find("set B: o_x"), std::string::npos) << rc.message;
    EXPECT_EQ(p.compareResult().state, pol::CompareState::IDLE);
    EXPECT_EQ(p.lastVersion(), v0);
}

// ---------------------------------------------------------------------------------------------

TEST(PolicyManual, CandidateWaitsActivateAppliesRevertRestores) {
    pol::Policy p(testConfig(pol::Mode::MANUAL), wrongSet());
    Generator gen(1);
    const CalibrationParams learned = truthSet();
    std::uint64_t lastSeen = p.lastVersion();
    auto checkVersions = [&](const std::vector<pol::Event>& evs) {
        for (const pol::Event& e : evs) {
            if (e.kind == pol::EventKind::ACTIVATED || e.kind == pol::EventKind::CANDIDATE ||
                e.kind == pol::EventKind::ROLLED_BACK) {
                EXPECT_GT(e.set.version, lastSeen) << pol::toString(e.kind);
                lastSeen = e.set.version;
            }
        }
    };
    int candidates = 0;
    for (int i = 0; i < 2000; ++i) {
        pol::SampleInput in = gen.next();
        in.learned = &learned;
        p.setLearnedObservability(pol::ObservabilitySummary{true, 10.0, 0, {}});
        const pol::SampleOutcome o = p.onSample(in);
        EXPECT_EQ(o.heldOut, (i + 1) % 5 == 0);
        EXPECT_EQ(o.train, !o.heldOut);
        const auto evs = drain(p);
        checkVersions(evs);
        for (const auto& e : evs) {
            EXPECT_NE(e.kind, pol::EventKind::ACTIVATED);
            candidates += e.kind == pol::EventKind::CANDIDATE;
        }
    }
    ASSERT_GE(candidates, 1);
    ASSERT_NE(p.candidate(), nullptr);
    EXPECT_EQ(p.candidate()->origin, pol::Origin::LEARNED);
    EXPECT_TRUE(sameSet(p.active().params, wrongSet())) << "the candidate waits";
    const std::uint64_t oldVersion = p.active().version;

    const pol::CommandResult a = p.handle(command(21, pol::CommandKind::ACTIVATE), 5.0);
    ASSERT_TRUE(a.accepted) << a.message;
    EXPECT_TRUE(sameSet(p.active().params, truthSet()));
    EXPECT_GT(p.active().version, oldVersion);
    EXPECT_EQ(a.paramVersion, p.active().version);
    EXPECT_EQ(p.candidate(), nullptr);
    checkVersions(drain(p));

    pol::Command rv = command(22, pol::CommandKind::REVERT);
    rv.revertTarget = pol::RevertTarget::PREVIOUS;
    const pol::CommandResult r = p.handle(rv, 6.0);
    ASSERT_TRUE(r.accepted) << r.message;
    EXPECT_TRUE(sameSet(p.active().params, wrongSet()));
    EXPECT_EQ(p.active().parentVersion, oldVersion);
    EXPECT_GT(p.active().version, a.paramVersion);
    checkVersions(drain(p));

    pol::Command rf = command(23, pol::CommandKind::REVERT);
    rf.revertTarget = pol::RevertTarget::FACTORY;
    EXPECT_TRUE(p.handle(rf, 7.0).accepted);
    EXPECT_EQ(p.active().origin, pol::Origin::FACTORY);
    pol::Command rg = command(24, pol::CommandKind::REVERT);
    rg.revertTarget = pol::RevertTarget::GROUND;
    EXPECT_EQ(p.handle(rg, 8.0).reason, pol::AckReason::NO_SUCH_SET);
    EXPECT_EQ(p.handle(command(25, pol::CommandKind::ACTIVATE), 9.0).reason,
              pol::AckReason::NO_SUCH_SET);
}

TEST(PolicyManual, GroundLoadActivateAndFrozenMode) {
    pol::Policy p(testConfig(pol::Mode::MANUAL), wrongSet());
    pol::Command load = command(31, pol::CommandKind::LOAD);
    load.setA = truthSet();
    const pol::CommandResult l = p.handle(load, 1.0);
    ASSERT_TRUE(l.accepted) << l.message;
    ASSERT_NE(p.candidate(), nullptr);
    EXPECT_EQ(p.candidate()->origin, pol::Origin::GROUND);
    EXPECT_EQ(l.paramVersion, p.candidate()->version);
    EXPECT_TRUE(sameSet(p.active().params, wrongSet()));

    pol::Command fz = command(32, pol::CommandKind::SET_MODE);
    fz.mode = pol::Mode::FROZEN;
    EXPECT_TRUE(p.handle(fz, 2.0).accepted);
    EXPECT_EQ(p.mode(), pol::Mode::FROZEN);
    const pol::CommandResult wrong = p.handle(command(33, pol::CommandKind::ACTIVATE), 3.0);
    EXPECT_EQ(wrong.reason, pol::AckReason::WRONG_MODE);
    Generator gen(2);
    const CalibrationParams learned = truthSet();
    for (int i = 0; i < 1000; ++i) {
        pol::SampleInput in = gen.next();
        in.learned = &learned;
        EXPECT_FALSE(p.onSample(in).train) << "frozen: no learning";
    }
    EXPECT_TRUE(sameSet(p.active().params, wrongSet())) << "frozen: the active set is fixed";

    pol::Command mm = command(34, pol::CommandKind::SET_MODE);
    mm.mode = pol::Mode::MANUAL;
    EXPECT_TRUE(p.handle(mm, 4.0).accepted);
    pol::Command act = command(35, pol::CommandKind::ACTIVATE);
    act.targetVersion = l.paramVersion;
    ASSERT_TRUE(p.handle(act, 5.0).accepted);
    EXPECT_TRUE(sameSet(p.active().params, truthSet()));
    EXPECT_EQ(p.active().origin, pol::Origin::GROUND);
    pol::Command bad = command(36, pol::CommandKind::SET_MODE);
    bad.mode = static_cast<pol::Mode>(7);
    EXPECT_EQ(p.handle(bad, 6.0).reason, pol::AckReason::BAD_ARGUMENT);
    EXPECT_EQ(p.mode(), pol::Mode::MANUAL);
}

// ---------------------------------------------------------------------------------------------

TEST(PolicyAuto, LearnedSetActivatedAndValidationErrorHalves) {
    pol::PolicyConfig cfg = testConfig(pol::Mode::AUTO);
    pol::Policy p(cfg, wrongSet());
    Generator gen(3);
    calib::RlsEstimator rls(calib::ModelSpec{calib::ModelKind::DIAG, 0});
    CalibrationParams learned;
    bool haveLearned = false;
    std::vector<Observation> heldBefore;
    std::vector<Observation> heldAfter;
    long activatedAt = -1;
    const double before = [&] {
        Generator g2(99);
        std::vector<Observation> v;
        for (int i = 0; i < 500; ++i) {
            v.push_back(g2.next().obs);
        }
        return meanAbsResidual(v, wrongSet());
    }();
    for (long i = 0; i < 6000; ++i) {
        pol::SampleInput in = gen.next();
        in.learned = haveLearned ? &learned : nullptr;
        const pol::SampleOutcome o = p.onSample(in);
        if (o.train) {
            rls.update(in.obs);
            haveLearned = rls.estimate(learned);
        }
        if (i % 100 == 0 && haveLearned) {  // the daemon's 1 Hz status tick
            p.setLearnedObservability(pol::summarise(rls.observabilityNow(37500.0)));
        }
        for (const pol::Event& e : drain(p)) {
            if (e.kind == pol::EventKind::ACTIVATED && activatedAt < 0) {
                activatedAt = i;
                EXPECT_EQ(e.set.origin, pol::Origin::LEARNED);
                EXPECT_NE(std::string(e.message.data()).find("validation"), std::string::npos);
            }
            EXPECT_NE(e.kind, pol::EventKind::ROLLED_BACK) << e.message.data();
        }
        if (o.heldOut) {
            (activatedAt < 0 ? heldBefore : heldAfter).push_back(in.obs);
        }
    }
    // bounded: the first full window with a learned set (k·W = 500 accepted) plus one spare
    ASSERT_GE(activatedAt, 0) << "never activated";
    EXPECT_LE(activatedAt, 2 * 5 * 100 + 100);
    ASSERT_GT(heldAfter.size(), 200u);
    const double beforeHeld = meanAbsResidual(heldBefore, wrongSet());
    const double after = meanAbsResidual(heldAfter, p.active().params);
    EXPECT_LE(after, 0.5 * beforeHeld) << beforeHeld << " -> " << after;
    EXPECT_LE(after, 0.5 * before);
    std::printf("auto: activated at sample %ld; held-out mean |error| %.1f nT -> %.1f nT\n",
                activatedAt, beforeHeld, after);
    EXPECT_EQ(p.active().origin, pol::Origin::LEARNED);
    EXPECT_FALSE(p.monitoring()) << "the probation window ended without rollback";
}

TEST(PolicyAuto, LearnedSetBeyondChangeBoundIsBlockedWithReason) {
    pol::Policy p(testConfig(pol::Mode::AUTO), wrongSet());
    Generator gen(4);
    CalibrationParams learned = truthSet();  // true, but 25 µT away on o_x from the active set
    CalibrationParams active = truthSet();
    active.offset_nT.x() += 25000.0;
    pol::Policy q(testConfig(pol::Mode::AUTO), active);
    q.setLearnedObservability(pol::ObservabilitySummary{true, 10.0, 0, {}});
    bool blocked = false;
    for (int i = 0; i < 600; ++i) {
        pol::SampleInput in = gen.next();
        in.learned = &learned;
        q.onSample(in);
        for (const pol::Event& e : drain(q)) {
            ASSERT_NE(e.kind, pol::EventKind::ACTIVATED);
            if (e.kind == pol::EventKind::ACTIVATION_BLOCKED) {
                blocked = true;
                EXPECT_NE(std::string(e.message.data()).find("change of o_x"), std::string::npos)
                    << e.message.data();
            }
        }
    }
    EXPECT_TRUE(blocked);
    EXPECT_TRUE(sameSet(q.active().params, active));
}

// ---------------------------------------------------------------------------------------------

TEST(PolicyRollback, BadSetWithinBoundsIsRolledBack) {
    pol::PolicyConfig cfg = testConfig(pol::Mode::MANUAL);
    pol::Policy p(cfg, truthSet());
    pol::Command load = command(41, pol::CommandKind::LOAD);
    load.setA = truthSet();
    load.setA.offset_nT += Eigen::Vector3d(8000.0, -6000.0, 4000.0);  // within every bound
    ASSERT_TRUE(pol::checkBounds(load.setA, cfg.bounds, &p.active().params).ok);
    ASSERT_TRUE(p.handle(load, 1.0).accepted);
    const std::uint64_t goodVersion = p.active().version;
    const pol::CommandResult a = p.handle(command(42, pol::CommandKind::ACTIVATE), 2.0);
    ASSERT_TRUE(a.accepted) << a.message;
    EXPECT_TRUE(p.monitoring());
    drain(p);

    Generator gen(5);
    long rolledAt = -1;
    pol::Event rb;
    for (long i = 0; i < 3000 && rolledAt < 0; ++i) {
        p.onSample(gen.next());
        for (const pol::Event& e : drain(p)) {
            if (e.kind == pol::EventKind::ROLLED_BACK) {
                rolledAt = i;
                rb = e;
            }
        }
    }
    ASSERT_GE(rolledAt, 0) << "no rollback";
    std::printf("rollback: %ld samples after the activation: %s\n", rolledAt + 1,
                rb.message.data());
    // bounded: rollbackWindow (= W) held-out samples, every k-th accepted sample
    EXPECT_LT(rolledAt, static_cast<long>(cfg.minValidationSamples * cfg.holdoutEvery));
    EXPECT_TRUE(sameSet(p.active().params, truthSet()));
    EXPECT_EQ(p.active().parentVersion, goodVersion);
    EXPECT_GT(p.active().version, a.paramVersion);
    EXPECT_EQ(rb.set.version, p.active().version);
    EXPECT_NE(std::string(rb.message.data()).find("rollback"), std::string::npos);
    EXPECT_FALSE(p.monitoring());
}

TEST(PolicyRollback, GoodActivationIsKept) {
    pol::Policy p(testConfig(pol::Mode::MANUAL), wrongSet());
    pol::Command load = command(51, pol::CommandKind::LOAD);
    load.setA = truthSet();
    ASSERT_TRUE(p.handle(load, 1.0).accepted);
    ASSERT_TRUE(p.handle(command(52, pol::CommandKind::ACTIVATE), 2.0).accepted);
    Generator gen(6);
    for (int i = 0; i < 1200; ++i) {
        p.onSample(gen.next());
        for (const pol::Event& e : drain(p)) {
            EXPECT_NE(e.kind, pol::EventKind::ROLLED_BACK);
        }
    }
    EXPECT_FALSE(p.monitoring());
    EXPECT_TRUE(sameSet(p.active().params, truthSet()));
    EXPECT_LT(p.validationRms_nT(), 100.0);
}

// ---------------------------------------------------------------------------------------------

TEST(PolicyCommands, RepeatedIdReturnsFirstAckAndChangesNothing) {
    pol::Policy p(testConfig(pol::Mode::MANUAL), wrongSet());
    pol::Command load = command(61, pol::CommandKind::LOAD);
    load.setA = truthSet();
    const pol::CommandResult first = p.handle(load, 1.0);
    ASSERT_TRUE(first.accepted);
    drain(p);
    const std::uint64_t v = p.lastVersion();
    pol::Command again = load;
    again.setA = wrongSet();  // same id, other content: still the first outcome
    const pol::CommandResult second = p.handle(again, 2.0);
    EXPECT_TRUE(second.duplicate);
    EXPECT_EQ(second.reason, pol::AckReason::DUPLICATE);
    EXPECT_EQ(second.originalReason, pol::AckReason::OK);
    EXPECT_TRUE(second.accepted);
    EXPECT_EQ(second.paramVersion, first.paramVersion);
    EXPECT_EQ(second.message, first.message);
    EXPECT_EQ(p.lastVersion(), v);
    EXPECT_TRUE(sameSet(p.candidate()->params, truthSet()));
    EXPECT_TRUE(drain(p).empty());

    // a rejected command repeated is rejected again the same way
    pol::Command act = command(62, pol::CommandKind::ACTIVATE);
    act.targetVersion = 999;
    const pol::CommandResult r1 = p.handle(act, 3.0);
    EXPECT_EQ(r1.reason, pol::AckReason::NO_SUCH_SET);
    act.targetVersion = 0;  // would now succeed, but the id was used
    const pol::CommandResult r2 = p.handle(act, 4.0);
    EXPECT_FALSE(r2.accepted);
    EXPECT_EQ(r2.originalReason, pol::AckReason::NO_SUCH_SET);
    EXPECT_TRUE(sameSet(p.active().params, wrongSet()));

    // malformed: id 0, other sensor, unknown kind
    pol::Command zero = command(0, pol::CommandKind::SAVE);
    EXPECT_EQ(p.handle(zero, 5.0).reason, pol::AckReason::BAD_ARGUMENT);
    pol::Command other = command(63, pol::CommandKind::SAVE);
    other.sensorId = 9;
    EXPECT_EQ(p.handle(other, 5.0).reason, pol::AckReason::UNKNOWN_SENSOR);
    pol::Command kind = command(64, static_cast<pol::CommandKind>(42));
    EXPECT_EQ(p.handle(kind, 5.0).reason, pol::AckReason::BAD_ARGUMENT);
    pol::Command rv = command(65, pol::CommandKind::REVERT);
    rv.revertTarget = static_cast<pol::RevertTarget>(5);
    EXPECT_EQ(p.handle(rv, 5.0).reason, pol::AckReason::BAD_ARGUMENT);
    EXPECT_EQ(p.lastVersion(), v);
    EXPECT_TRUE(sameSet(p.active().params, wrongSet()));
    EXPECT_EQ(p.lastCommandId(), 65u);

    // save and reset request the daemon's actions
    EXPECT_TRUE(p.handle(command(66, pol::CommandKind::SAVE), 6.0).accepted);
    EXPECT_TRUE(p.handle(command(67, pol::CommandKind::RESET), 6.0).accepted);
    const auto evs = drain(p);
    ASSERT_EQ(evs.size(), 2u);
    EXPECT_EQ(evs[0].kind, pol::EventKind::SAVE);
    EXPECT_EQ(evs[1].kind, pol::EventKind::RESET_ESTIMATOR);
    EXPECT_TRUE(sameSet(evs[1].set.params, wrongSet())) << "reset keeps the active set";

    // idempotency and versions survive a restart through the persisted state
    pol::RestoredState st;
    st.active = p.active();
    st.history = p.historyCopy();
    st.hasCandidate = true;
    st.candidate = *p.candidate();
    st.maxVersionSeen = p.lastVersion();
    for (std::uint64_t id : {61u, 62u}) {
        pol::CommandResult rec;
        rec.commandId = id;
        rec.accepted = id == 61;
        rec.reason = id == 61 ? pol::AckReason::OK : pol::AckReason::NO_SUCH_SET;
        st.commands.push_back(rec);
    }
    pol::Policy q(testConfig(pol::Mode::MANUAL), wrongSet());
    q.restore(st);
    EXPECT_TRUE(q.handle(load, 7.0).duplicate);
    EXPECT_EQ(q.lastVersion(), p.lastVersion());
    const pol::CommandResult act2 = q.handle(command(68, pol::CommandKind::ACTIVATE), 8.0);
    ASSERT_TRUE(act2.accepted);
    EXPECT_GT(act2.paramVersion, p.lastVersion());
}

// ---------------------------------------------------------------------------------------------

TEST(PolicyObservability, DegenerateGeometryBlocksActivationAndNamesWeakParameters) {
    Generator gen(7);
    gen.degenerate = true;
    calib::RlsEstimator rls(calib::ModelSpec{calib::ModelKind::DIAG, 0});
    std::vector<pol::SampleInput> stream;
    for (int i = 0; i < 1500; ++i) {
        stream.push_back(gen.next());
        rls.update(stream.back().obs);
    }
    const calib::Observability ob = rls.observabilityNow(37500.0);
    ASSERT_FALSE(ob.weakParameters.empty()) << "the geometry is not degenerate enough";
    const pol::ObservabilitySummary sum = pol::summarise(ob);
    EXPECT_EQ(sum.weakCount, ob.weakParameters.size());

    pol::Policy p(testConfig(pol::Mode::AUTO), wrongSet());
    p.setLearnedObservability(sum);
    const CalibrationParams learned = truthSet();  // better on validation, but unobservable
    int blocked = 0;
    for (const pol::SampleInput& s : stream) {
        pol::SampleInput in = s;
        in.learned = &learned;
        p.onSample(in);
        for (const pol::Event& e : drain(p)) {
            ASSERT_NE(e.kind, pol::EventKind::ACTIVATED);
            if (e.kind == pol::EventKind::ACTIVATION_BLOCKED) {
                ++blocked;
                const std::string msg = e.message.data();
                EXPECT_NE(msg.find("poorly determined"), std::string::npos) << msg;
                EXPECT_NE(msg.find(ob.weakParameters.front()), std::string::npos) << msg;
            }
        }
    }
    EXPECT_GE(blocked, 1);
    std::printf("gate: weak [%s], condition %.3g, %d windows blocked\n", sum.weakParameters.data(),
                sum.conditionNumber, blocked);
    EXPECT_TRUE(sameSet(p.active().params, wrongSet()));

    // control: the same learned set with a well-determined report is activated
    pol::Policy q(testConfig(pol::Mode::AUTO), wrongSet());
    q.setLearnedObservability(pol::ObservabilitySummary{true, 50.0, 0, {}});
    bool activated = false;
    for (const pol::SampleInput& s : stream) {
        pol::SampleInput in = s;
        in.learned = &learned;
        q.onSample(in);
        for (const pol::Event& e : drain(q)) {
            activated |= e.kind == pol::EventKind::ACTIVATED;
        }
    }
    EXPECT_TRUE(activated);

    // and without any report the gate stays closed
    pol::Policy u(testConfig(pol::Mode::AUTO), wrongSet());
    for (const pol::SampleInput& s : stream) {
        pol::SampleInput in = s;
        in.learned = &learned;
        u.onSample(in);
    }
    EXPECT_TRUE(sameSet(u.active().params, wrongSet()));
}

// ---------------------------------------------------------------------------------------------

TEST(PolicyCompare, OrbitsFromPositionsFiguresMatchOfflineAndBetterSetWins) {
    pol::PolicyConfig cfg = testConfig(pol::Mode::AUTO);
    // sensor mounted rotated 90 degrees about body z
    cfg.dcmBodySensor = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    pol::Policy p(cfg, wrongSet());
    p.setLearnedObservability(pol::ObservabilitySummary{true, 10.0, 0, {}});
    Generator gen(8);
    gen.dcmBodySensor = cfg.dcmBodySensor;
    const CalibrationParams A = wrongSet();
    const CalibrationParams B = truthSet();

    pol::Command cmp = command(71, pol::CommandKind::COMPARE);
    cmp.setA = A;
    cmp.setB = B;
    cmp.compareOrbits = 2;
    const pol::CommandResult ack = p.handle(cmp, 0.0);
    ASSERT_TRUE(ack.accepted) << ack.message;
    EXPECT_EQ(p.compareResult().state, pol::CompareState::WAITING_FOR_NODE);
    EXPECT_EQ(p.handle(cmp, 0.0).reason, pol::AckReason::DUPLICATE);
    pol::Command cmp2 = cmp;
    cmp2.commandId = 72;
    EXPECT_EQ(p.handle(cmp2, 0.0).reason, pol::AckReason::BUSY);
    EXPECT_EQ(p.handle(command(73, pol::CommandKind::ACTIVATE), 0.0).reason, pol::AckReason::BUSY);

    std::vector<Observation> phaseA, phaseB, all;
    std::vector<calib::SunMagSample> sunA, sunB, sunAll;
    const CalibrationParams learned = truthSet();  // the shadow estimator keeps "learning"
    int trained = 0;
    long doneAt = -1;
    long nodes = 0;
    double prevZ = 0.0;
    for (long i = 0; i < 2000 && doneAt < 0; ++i) {
        pol::SampleInput in = gen.next();
        in.learned = &learned;
        in.accepted = (i % 7) != 3;  // some screened out: they count orbits but not figures
        nodes += (i > 0 && prevZ < 0.0 && in.orbit.pos_m[2] >= 0.0);
        prevZ = in.orbit.pos_m[2];
        const pol::SampleOutcome o = p.onSample(in);
        trained += o.train;
        if (in.accepted) {
            EXPECT_EQ(o.train, !o.heldOut) << "shadow estimators keep learning during the test";
        }
        const auto evs = drain(p);
        for (const pol::Event& e : evs) {
            EXPECT_NE(e.kind, pol::EventKind::ACTIVATED) << "no activation during a test";
            if (e.kind == pol::EventKind::COMPARE_DONE) {
                doneAt = i;
            }
        }
        const pol::CompareState st = p.compareResult().state;
        if (nodes == 0) {
            EXPECT_EQ(st, pol::CompareState::WAITING_FOR_NODE);
            EXPECT_EQ(o.which, pol::InUse::ACTIVE);
        } else if (nodes <= 2) {
            EXPECT_EQ(o.which, pol::InUse::COMPARE_A) << i;
            EXPECT_TRUE(sameSet(*o.inUse, A));
        } else if (nodes <= 4 && doneAt < 0) {
            EXPECT_EQ(o.which, pol::InUse::COMPARE_B) << i;
            EXPECT_TRUE(sameSet(*o.inUse, B));
        }
        if (!in.accepted || o.which == pol::InUse::ACTIVE) {
            continue;
        }
        calib::SunMagSample s;
        s.obs = in.obs;
        const Eigen::Vector3d sunS =
            cfg.dcmBodySensor.transpose() *
            Eigen::Vector3d(in.sun.sun_B[0], in.sun.sun_B[1], in.sun.sun_B[2]);
        s.sun_S = {sunS.x(), sunS.y(), sunS.z()};
        s.refSunMagAngle_rad = in.sun.refSunMagAngle_rad;
        all.push_back(in.obs);
        sunAll.push_back(s);
        if (o.which == pol::InUse::COMPARE_A) {
            phaseA.push_back(in.obs);
            sunA.push_back(s);
        } else {
            phaseB.push_back(in.obs);
            sunB.push_back(s);
        }
    }
    ASSERT_GE(doneAt, 0) << "comparison never finished";
    EXPECT_EQ(nodes, 5) << "done at the 5th node: 1 to start, 2 orbits of A, 2 of B";
    EXPECT_GT(trained, 500);
    const pol::CompareResult& c = p.compareResult();
    EXPECT_EQ(c.state, pol::CompareState::DONE);
    EXPECT_FALSE(c.aborted);
    ASSERT_GT(phaseA.size(), 300u);
    ASSERT_GT(phaseB.size(), 300u);

    const calib::ResidualStats offA = calib::magnitudeError(phaseA, A);
    const calib::ResidualStats offB = calib::magnitudeError(phaseB, B);
    EXPECT_EQ(c.a.magnitude.n, offA.n);
    EXPECT_EQ(c.b.magnitude.n, offB.n);
    expectRelNear(c.a.magnitude.mean_abs_nT, offA.mean_abs_nT, 1e-9);
    expectRelNear(c.b.magnitude.mean_abs_nT, offB.mean_abs_nT, 1e-9);
    expectRelNear(c.a.magnitude.rms_nT, offA.rms_nT, 1e-9);
    expectRelNear(c.a.magnitudeAll.mean_abs_nT, calib::magnitudeError(all, A).mean_abs_nT, 1e-9);
    expectRelNear(c.b.magnitudeAll.mean_abs_nT, calib::magnitudeError(all, B).mean_abs_nT, 1e-9);

    const calib::AngleStats sa = calib::sunMagAngleError(sunA, A);
    const calib::AngleStats sb = calib::sunMagAngleError(sunB, B);
    EXPECT_EQ(c.a.sunMag.n, sa.n);
    expectRelNear(c.a.sunMag.mean_deg, sa.mean_deg, 1e-9);
    expectRelNear(c.b.sunMag.mean_deg, sb.mean_deg, 1e-9);
    expectRelNear(c.b.sunMagAll.mean_deg, calib::sunMagAngleError(sunAll, B).mean_deg, 1e-9);

    const calib::AngleStats ang = calib::angularChange(all, A, B);
    EXPECT_EQ(c.angularChange.n, ang.n);
    expectRelNear(c.angularChange.mean_deg, ang.mean_deg, 1e-9);
    expectRelNear(c.angularChange.max_deg, ang.max_deg, 1e-9);
    expectRelNear(c.angularChange.std_deg, ang.std_deg, 1e-9);

    EXPECT_EQ(c.winner, 'B');
    std::printf(
        "compare: A %.1f nT %.2f deg (n=%zu), B %.1f nT %.2f deg (n=%zu); angle change mean "
        "%.2f max %.2f std %.2f deg\n",
        c.a.magnitude.mean_abs_nT, c.a.sunMag.mean_deg, c.a.magnitude.n, c.b.magnitude.mean_abs_nT,
        c.b.sunMag.mean_deg, c.b.magnitude.n, c.angularChange.mean_deg, c.angularChange.max_deg,
        c.angularChange.std_deg);
    EXPECT_LT(c.b.magnitude.mean_abs_nT, 0.5 * c.a.magnitude.mean_abs_nT);
    EXPECT_LT(c.b.sunMag.mean_deg, c.a.sunMag.mean_deg);
    EXPECT_GT(c.angularChange.mean_deg, 0.1);

    // after the test the output is the active set again, and the active set is unchanged
    const pol::SampleOutcome after = p.onSample(gen.next());
    EXPECT_EQ(after.which, pol::InUse::ACTIVE);
    EXPECT_TRUE(sameSet(p.active().params, wrongSet()));
}

TEST(PolicyCompare, AbortsWithoutOrbitInputAndRejectsBadOrbitCount) {
    pol::Policy p(testConfig(pol::Mode::MANUAL), truthSet());
    pol::Command cmp = command(81, pol::CommandKind::COMPARE);
    cmp.setA = truthSet();
    cmp.setB = wrongSet();
    cmp.compareOrbits = 0;
    EXPECT_EQ(p.handle(cmp, 1.8e9).reason, pol::AckReason::BAD_ARGUMENT);
    cmp.commandId = 82;
    cmp.compareOrbits = 17;
    EXPECT_EQ(p.handle(cmp, 1.8e9).reason, pol::AckReason::BAD_ARGUMENT);
    cmp.commandId = 83;
    cmp.compareOrbits = 1;
    ASSERT_TRUE(p.handle(cmp, 1.8e9).accepted);
    Generator gen(9);
    bool aborted = false;
    for (int i = 0; i < 400 && !aborted; ++i) {
        pol::SampleInput in = gen.next();
        in.orbit.valid = false;  // the orbit input stopped
        p.onSample(in);
        for (const pol::Event& e : drain(p)) {
            aborted |= e.kind == pol::EventKind::COMPARE_ABORTED;
        }
    }
    EXPECT_TRUE(aborted);
    EXPECT_TRUE(p.compareResult().aborted);
    EXPECT_EQ(p.compareResult().state, pol::CompareState::DONE);
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// State-store mapping: a set and a command record round-trip, and a restart through them keeps
// idempotency and version monotonicity.
namespace {
using namespace policy_test;

TEST(PolicyStoreMapping, RoundTripAndRestart) {
    pol::VersionedSet v;
    v.version = 7;
    v.origin = pol::Origin::GROUND;
    v.params = truthSet();
    v.params.matrix(0, 1) = 0.01;
    v.params.hkCount = 1;
    v.params.hk_nT_per_unit.col(0) = Eigen::Vector3d(1.5, -2.0, 3.0);
    v.activated_unix_s = 1.8e9;
    v.validationRms_nT = 12.5;
    const std::array<std::uint32_t, 1> ch{1};
    const magcal::daemon::StoredParameterSet s =
        magcal::daemon::toStored(v, 3, "sym+hk", "test", ch);
    EXPECT_EQ(s.version, 7u);
    EXPECT_EQ(s.origin, magcal::daemon::ParamOrigin::GROUND);
    EXPECT_DOUBLE_EQ(s.matrix[1], 0.01);
    ASSERT_EQ(s.hk.size(), 1u);
    EXPECT_EQ(s.hk[0].channel, 1u);
    const pol::VersionedSet back = magcal::daemon::fromStored(s);
    EXPECT_EQ(back.version, v.version);
    EXPECT_EQ(back.origin, v.origin);
    EXPECT_TRUE(back.params.matrix == v.params.matrix);
    EXPECT_TRUE(back.params.offset_nT == v.params.offset_nT);
    EXPECT_EQ(back.params.hkCount, 1);
    EXPECT_TRUE(back.params.hk_nT_per_unit.col(0) == v.params.hk_nT_per_unit.col(0));

    pol::Policy p(pol::PolicyConfig{}, wrongSet());
    pol::Command load;
    load.commandId = 91;
    load.kind = pol::CommandKind::LOAD;
    load.setA = truthSet();
    const pol::CommandResult r = p.handle(load, 5.0);
    ASSERT_TRUE(r.accepted);
    const magcal::daemon::CommandRecord rec = magcal::daemon::toRecord(r);
    EXPECT_EQ(rec.kind, "load");
    EXPECT_EQ(rec.reasonCode, 0u);

    pol::RestoredState st;
    st.active =
        magcal::daemon::fromStored(magcal::daemon::toStored(p.active(), 0, "diag", "active"));
    st.hasCandidate = true;
    st.candidate = magcal::daemon::fromStored(
        magcal::daemon::toStored(*p.candidate(), 0, "diag", "candidate"));
    st.commands.push_back(magcal::daemon::fromRecord(rec));
    pol::Policy q(pol::PolicyConfig{}, wrongSet());
    q.restore(st);
    const pol::CommandResult dup = q.handle(load, 6.0);
    EXPECT_TRUE(dup.duplicate);
    EXPECT_EQ(dup.kind, pol::CommandKind::LOAD);
    EXPECT_EQ(dup.paramVersion, r.paramVersion);
    pol::Command act;
    act.commandId = 92;
    act.kind = pol::CommandKind::ACTIVATE;
    const pol::CommandResult a = q.handle(act, 7.0);
    ASSERT_TRUE(a.accepted) << a.message;
    EXPECT_GT(a.paramVersion, r.paramVersion) << "versions continue above the restored ones";
    EXPECT_TRUE(sameSet(q.active().params, truthSet()));
}

}  // namespace
