// SPDX-License-Identifier: Apache-2.0
// Housekeeping regressors (+hk, calibration.hk_channels) in magcald's online estimators, driven
// through SampleLoop like sample_loop_test: the payload-heavy scenario's payload-current bias is
// learned by SGD (coefficient within 3σ of the simulated truth, σ from the Fisher information of
// the constant-rate natural-gradient stream), the residual on payload-on samples drops against
// the model without hk terms, stale housekeeping is calibrated but not learned, nothing is
// allocated per sample, the estimator blob keeps the hk terms and their channels, the shadow
// RLS learns the hk terms from every learned sample (within 3σ of the truth), and the config
// keys are validated; persisted sets map their hk terms onto the configured channels.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/LU>

#include "app/config.hpp"
#include "app/dds_convert.hpp"
#include "app/estimator_state.hpp"
#include "app/file_system.hpp"
#include "app/log.hpp"
#include "app/orbit_buffer.hpp"
#include "app/policy_runner.hpp"
#include "app/sample_loop.hpp"
#include "app/sample_pipeline.hpp"
#include "app/sim_source.hpp"
#include "calib/fisher.hpp"
#include "calib/nlls.hpp"
#include "calib/params.hpp"
#include "counting_allocator.hpp"
#include "field/model_catalogue.hpp"

namespace {

using namespace magcal;
using namespace magcal::daemon;

constexpr std::uint32_t PAYLOAD = 1;  // idl HK_CHANNEL_PAYLOAD_CURRENT_A
constexpr std::uint32_t ARRAY = 2;    // idl HK_CHANNEL_ARRAY_CURRENT_A
constexpr std::uint32_t TEMP = 6;     // idl HK_CHANNEL_TEMPERATURE_C (sensor temperature)
constexpr double LR = 0.01;           // calibration.sgd_rate_bias default (sgd-pre: the one rate)
constexpr std::uint32_t BATCH = 25;   // calibration.batch_size default

SampleLoopConfig loopConfig(const std::vector<std::uint32_t>& channels, bool payloadScreen) {
    SampleLoopConfig lc;  // magcald's defaults: sym, sgd-pre with the full Fisher, rls
    lc.model.kind = calib::ModelKind::SYM;
    lc.model.hkCount = static_cast<std::uint8_t>(channels.size());
    lc.sgd.preconditioned = true;
    lc.sgd.fullFisher = true;
    lc.sgd.biasLearningRate = LR;
    lc.sgd.hkLearningRate = LR;
    lc.sgd.batchSize = BATCH;
    lc.screening.maxPositionAge_s = 10.0;
    lc.screening.rejectPayloadCurrent = payloadScreen;
    lc.shadowRls = true;
    lc.hkChannels.count = static_cast<std::uint8_t>(channels.size());
    for (std::size_t k = 0; k < channels.size(); ++k) {
        lc.hkChannels.channel[k] = channels[k];
    }
    return lc;
}

/// The simulator side's adcs/housekeeping for a sample (what PacedSimSource publishes).
HousekeepingSample housekeepingOf(const sim::SimSample& t) {
    HousekeepingSample hs;
    hs.t_unix_s = t.t_unix_s;
    hs.payloadCurrent_A = t.payloadCurrent_A;
    hs.payloadOn = t.payloadCurrent_A != 0.0;
    hs.arrayCurrent_A = t.arrayCurrent_A;
    hs.sensorTemperature_C = t.temp_C;
    hs.boardTemperature_C = t.temp_C;
    hs.eclipse = t.eclipse;
    hs.validMask = 0x3F;
    return hs;
}

struct Rig {
    std::unique_ptr<SimSource> source;
    std::optional<field::ModelSet> models;
    OrbitBuffer orbit{64, 10.0, 120.0};
    HousekeepingHolder hk{5.0};  // orbit.hk_staleness_limit_s default
    std::optional<SampleLoop> loop;
    calib::CalibrationParams active;  ///< the set in use (the policy's, in the daemon)
    SampleLoopConfig cfg;
    SampleInput in;
    sim::SimSample truth;

    Rig(const std::vector<std::uint32_t>& channels, bool payloadScreen,
        std::optional<double> orbits = std::nullopt)
        : cfg(loopConfig(channels, payloadScreen)) {
        const auto dirs = field::modelSearchPath({}, "");
        SimSourceOptions so;
        so.scenario = "payload-heavy";
        so.orbits = orbits;
        so.modelDirs = dirs;
        auto s = SimSource::create(so);
        EXPECT_TRUE(s) << s.error().message;
        source = std::move(*s);
        auto m = field::ModelSet::load("auto", dirs);
        EXPECT_TRUE(m) << m.error().message;
        models.emplace(std::move(*m));
        loop.emplace(*models, geo::FrameTransformer{}, orbit, cfg, calib::CalibrationParams{});
    }
    /// One sample through the daemon's input path (orbit, housekeeping → regressors → loop).
    /// False at the end of the scenario.
    bool step(SampleOutput& out, bool feedHk = true) {
        if (source->next(in, truth) != SimSource::Next::SAMPLE) {
            return false;
        }
        OrbitState s;
        s.t_unix_s = truth.t_unix_s;
        s.frame = OrbitFrame::GCRS;
        for (int k = 0; k < 3; ++k) {
            s.pos_m[static_cast<std::size_t>(k)] = truth.orbit.pos_gcrs_m[k];
            s.vel_m_s[static_cast<std::size_t>(k)] = truth.orbit.vel_gcrs_m_s[k];
        }
        (void)orbit.push(s);
        if (feedHk) {
            (void)hk.update(housekeepingOf(truth));
        }
        HousekeepingSample held;
        in.payloadCurrent_A =
            hk.get(in.t_unix_s, held) == LatestStatus::FRESH ? held.payloadCurrent_A : 0.0;
        const HkRegressors reg = hk.regressors(in.t_unix_s, cfg.hkChannels);
        std::copy(reg.value.begin(), reg.value.begin() + reg.count, in.hk.begin());
        in.hkCount = reg.count;
        in.hkFresh = reg.fresh;
        out = loop->process(in, active);
        return true;
    }
    /// The observation the loop built for the current sample (for Fisher and residuals).
    calib::Observation observation(const SampleOutput& out) const {
        calib::Observation o;
        o.field_S_nT = in.field_S_nT;
        o.refMagnitude_nT = out.refMagnitude_nT;
        o.refSigma_nT = out.refSigma_nT;
        o.sensorSigma_nT = cfg.sensorSigma_nT;
        o.t_unix_s = in.t_unix_s;
        o.hk = in.hk;
        o.hkCount = in.hkCount;
        return o;
    }
};

double rms(const std::vector<double>& r) {
    double s = 0.0;
    for (double v : r) {
        s += v * v;
    }
    return r.empty() ? 0.0 : std::sqrt(s / static_cast<double>(r.size()));
}

/// A whole payload-heavy run (20 orbits, 4 s samples) as magcald would do it: the policy's
/// activation is mimicked by making the learned set active every 1000 samples after the first
/// 2000 (the screen then uses a good set, as in the daemon).
struct FullRun {
    calib::ModelSpec spec{};
    calib::CalibrationParams learned;
    sim::TruthParams truth;
    std::vector<double> lastOrbitOn, lastOrbitOff;  ///< learned-set residuals [nT], last orbit
    std::vector<calib::Observation> lastLearned;    ///< learned samples of the last orbit
    /// Every learned sample, in order, with all three simulated regressors (payload current,
    /// array current, temperature) whatever the configured channels: the Fisher analysis.
    std::vector<calib::Observation> learnedAll;
    std::vector<std::uint32_t> channels;
    SampleCounters counters;
    std::uint64_t rlsSamples{0}, sgdSamples{0};
    calib::CalibrationParams rls;  ///< the shadow RLS set at the end
    bool haveRls{false};
    std::size_t samples{0};
};

FullRun runPayloadHeavy(const std::vector<std::uint32_t>& channels, bool payloadScreen) {
    Rig rig(channels, payloadScreen);
    FullRun r;
    r.spec = rig.cfg.model;
    r.channels = channels;
    r.truth = rig.source->simulator().truth();
    const double period_s = rig.source->orbitPeriod_s();
    const double tEnd =
        rig.source->scenario().epoch_unix_s +
        static_cast<double>(rig.source->totalSamples()) * rig.source->scenario().sampleInterval_s;
    SampleOutput out;
    while (rig.step(out)) {
        ++r.samples;
        if (r.samples >= 2000 && r.samples % 1000 == 0) {
            rig.active = rig.loop->learned();
        }
        if (out.reason == calib::RejectReason::ACCEPTED && !(out.flags & out_flag::HK_STALE)) {
            calib::Observation o = rig.observation(out);
            o.hk = {rig.truth.payloadCurrent_A, rig.truth.arrayCurrent_A, rig.truth.temp_C};
            o.hkCount = 3;
            r.learnedAll.push_back(o);
        }
        if (rig.in.t_unix_s < tEnd - period_s || rig.truth.outlier || !(out.refMagnitude_nT > 0)) {
            continue;
        }
        // The last orbit: every sample with a reference that is not a simulated outlier, also
        // those the paper's rule rejects (payload on), scored with the learned set.
        const bool screenedIn = out.reason == calib::RejectReason::ACCEPTED ||
                                out.reason == calib::RejectReason::PAYLOAD_CURRENT_ON;
        if (!screenedIn) {
            continue;
        }
        const double res =
            std::hypot(out.learned_S_nT[0], out.learned_S_nT[1], out.learned_S_nT[2]) -
            out.refMagnitude_nT;
        (rig.truth.payloadCurrent_A != 0.0 ? r.lastOrbitOn : r.lastOrbitOff).push_back(res);
        if (out.reason == calib::RejectReason::ACCEPTED && !(out.flags & out_flag::HK_STALE)) {
            r.lastLearned.push_back(rig.observation(out));
        }
    }
    r.learned = rig.loop->learned();
    r.counters = rig.loop->counters();
    r.rlsSamples = rig.loop->shadowRls().samples();
    r.haveRls = rig.loop->shadowRls().estimate(r.rls);
    r.sgdSamples = rig.loop->sgd().samples();
    return r;
}

const FullRun& withHk() {  // the brief's configuration: the payload current only
    static const FullRun r = runPayloadHeavy({PAYLOAD}, false);
    return r;
}
const FullRun& withAllHk() {  // every regressor the scenario's truth has
    static const FullRun r = runPayloadHeavy({PAYLOAD, ARRAY, TEMP}, false);
    return r;
}
const FullRun& withoutHk() {  // today's behaviour: no hk terms, the paper's payload rule
    static const FullRun r = runPayloadHeavy({}, true);
    return r;
}

/// Where the online SGD should end, and its spread, from the Fisher information of the samples
/// it learned from. The stream is a constant-rate natural-gradient step θ ← θ − lr·F⁻¹·ḡ per
/// batch of B samples, i.e. θ ← (1 − lr)·θ + lr·θ_batch: its end point is the least-squares
/// fit with the sample weights w = (1 − lr)^(age/B) (a memory of B/lr = 2500 samples), and
/// for white residuals of variance s² (those of the configured model at its end point) its
/// covariance is the weighted-LS sandwich
/// s²·F⁻¹·G·F⁻¹ with F = Σ w JJᵀ, G = Σ w² JJᵀ (≈ the CRLB of N_eff = 2B/lr = 5000 samples).
/// J is the full model's (sym + payload, array, temperature terms) at the simulated truth; a
/// configured model that leaves terms out (o) converges to θ*_r + F_rr⁻¹·F_ro·c*_o (the
/// omitted-variable bias of least squares), which is what it is tested against.
struct Prediction {
    std::vector<std::string> names;  ///< reduced (configured) parameter names
    Eigen::VectorXd expected;        ///< θ*_r + bias from the omitted terms
    Eigen::VectorXd sigma;           ///< 1σ of the stream's stationary spread
    Eigen::VectorXd bias;            ///< the omitted-variable part of `expected`
    double s_nT{0.0};                ///< weighted rms residual of the learned (configured) set
};

Prediction predict(const FullRun& r) {
    const calib::ModelSpec full{calib::ModelKind::SYM, 3};
    calib::CalibrationParams t;
    t.matrix = r.truth.matrix;
    t.offset_nT = r.truth.offset_nT;
    t.hkCount = 3;
    t.hk_nT_per_unit.col(0) = r.truth.payload_nT_per_A;
    t.hk_nT_per_unit.col(1) = r.truth.array_nT_per_A;
    t.hk_nT_per_unit.col(2) = r.truth.temp_nT_per_C;
    const calib::ParamVec theta = calib::pack(t, full);
    const int n = calib::paramCount(full);
    Eigen::MatrixXd f = Eigen::MatrixXd::Zero(n, n), g = Eigen::MatrixXd::Zero(n, n);
    double sw = 0.0, sr2 = 0.0;
    const std::size_t count = r.learnedAll.size();
    calib::Linearisation lin;
    for (std::size_t k = 0; k < count; ++k) {
        const double age = static_cast<double>(count - 1 - k);
        const double w = std::pow(1.0 - LR, age / BATCH);
        if (!calib::linearise(full, t, r.learnedAll[k], lin)) {
            continue;
        }
        const Eigen::VectorXd j = lin.jacobian;
        f += w * j * j.transpose();
        g += w * w * j * j.transpose();
        sw += w;
        // s²: the residual of the stream's own (configured) model at its end point, i.e. the
        // noise and reference error plus whatever the omitted terms leave (apply() uses the
        // configured set's hk terms, the first entries of this sample's payload/array/temp).
        calib::Linearisation own;
        if (calib::linearise(r.spec, r.learned, r.learnedAll[k], own)) {
            sr2 += w * own.residual_nT * own.residual_nT;
        }
    }
    // Reduced (configured) parameters: the 9 core ones and the configured channels' terms.
    const std::uint32_t order[3] = {PAYLOAD, ARRAY, TEMP};
    std::vector<int> red, omit;
    for (int i = 0; i < 9; ++i) {
        red.push_back(i);
    }
    for (std::uint32_t ch : r.channels) {
        const int c = static_cast<int>(std::find(order, order + 3, ch) - order);
        for (int a = 0; a < 3; ++a) {
            red.push_back(9 + 3 * c + a);
        }
    }
    for (int i = 9; i < n; ++i) {
        if (std::find(red.begin(), red.end(), i) == red.end()) {
            omit.push_back(i);
        }
    }
    const auto sub = [](const Eigen::MatrixXd& m, const std::vector<int>& a,
                        const std::vector<int>& b) {
        Eigen::MatrixXd out(a.size(), b.size());
        for (std::size_t i = 0; i < a.size(); ++i) {
            for (std::size_t j = 0; j < b.size(); ++j) {
                out(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) = m(a[i], b[j]);
            }
        }
        return out;
    };
    const Eigen::MatrixXd frrInv = sub(f, red, red).inverse();
    Prediction p;
    const auto fullNames = calib::paramNames(full);
    const auto redSize = static_cast<Eigen::Index>(red.size());
    p.expected.resize(redSize);
    p.bias = Eigen::VectorXd::Zero(redSize);
    for (Eigen::Index i = 0; i < redSize; ++i) {
        p.expected(i) = theta(red[static_cast<std::size_t>(i)]);
        p.names.push_back(fullNames[static_cast<std::size_t>(red[static_cast<std::size_t>(i)])]);
    }
    if (!omit.empty()) {
        Eigen::VectorXd co(static_cast<Eigen::Index>(omit.size()));
        for (std::size_t i = 0; i < omit.size(); ++i) {
            co(static_cast<Eigen::Index>(i)) = theta(omit[i]);
        }
        p.bias = frrInv * sub(f, red, omit) * co;
        p.expected += p.bias;
    }
    p.s_nT = std::sqrt(sr2 / sw);
    const Eigen::MatrixXd cov = p.s_nT * p.s_nT * frrInv * sub(g, red, red) * frrInv;
    p.sigma = cov.diagonal().cwiseSqrt();
    return p;
}

/// The learned payload coefficient against the prediction, within 3σ.
void expectPayloadCoefficient(const FullRun& r, const char* what) {
    ASSERT_GT(r.learnedAll.size(), 20000U);
    const Prediction p = predict(r);
    const calib::ParamVec learned = calib::pack(r.learned, r.spec);
    ASSERT_EQ(learned.size(), p.expected.size());
    ASSERT_EQ(p.names[9], "c0_x");
    for (int i = 0; i < 3; ++i) {
        const double truth = r.truth.payload_nT_per_A(i);
        std::printf(
            "%s: payload coefficient %c learned %.1f, truth %.1f, expected %.1f "
            "(omitted-term bias %.1f), 1 sigma %.1f nT/A; residual s %.1f nT\n",
            what, "xyz"[i], learned(9 + i), truth, p.expected(9 + i), p.bias(9 + i), p.sigma(9 + i),
            p.s_nT);
        EXPECT_LT(p.sigma(9 + i), 0.03 * std::abs(truth)) << "the bound must be informative";
        EXPECT_LT(std::abs(learned(9 + i) - p.expected(9 + i)), 3.0 * p.sigma(9 + i))
            << what << " " << p.names[static_cast<std::size_t>(9 + i)];
    }
}

TEST(HkRegressors, PayloadCoefficientConvergesToTheTruthWithinThreeSigma) {
    // All of the scenario's regressors configured: the model is right, the expected value is
    // the truth itself.
    const FullRun& all = withAllHk();
    const Prediction p = predict(all);
    EXPECT_EQ(p.bias.cwiseAbs().maxCoeff(), 0.0);
    expectPayloadCoefficient(all, "payload+array+temperature");
}

TEST(HkRegressors, PayloadOnlyConvergesToTheTruthPlusTheOmittedTermsBias) {
    // Only the payload current (the paper's channel): the array-current and temperature biases
    // are unmodelled, and over the stream's memory they correlate with the payload schedule,
    // so least squares (and the stream) moves the payload coefficient by F_rr⁻¹·F_ro·c_o.
    const FullRun& r = withHk();
    expectPayloadCoefficient(r, "payload only");
    for (int i = 0; i < 3; ++i) {  // and it is still the payload bias, not something else
        EXPECT_LT(std::abs(r.learned.hk_nT_per_unit(i, 0) - r.truth.payload_nT_per_A(i)),
                  0.25 * r.truth.payload_nT_per_A.norm());
    }
}

TEST(HkRegressors, ResidualOnPayloadOnSamplesDropsVersusTheModelWithoutHk) {
    const FullRun& hk = withHk();
    const FullRun& none = withoutHk();
    ASSERT_GT(hk.lastOrbitOn.size(), 300U);
    ASSERT_GT(none.lastOrbitOn.size(), 300U);
    const double on = rms(hk.lastOrbitOn), onNone = rms(none.lastOrbitOn);
    const double off = rms(hk.lastOrbitOff), offNone = rms(none.lastOrbitOff);
    std::printf(
        "last orbit, learned set: payload on %.1f nT rms (+hk) vs %.1f (no hk), payload "
        "off %.1f vs %.1f; n on %zu, off %zu\n",
        on, onNone, off, offNone, hk.lastOrbitOn.size(), hk.lastOrbitOff.size());
    const FullRun& all = withAllHk();
    std::printf(
        "last orbit, learned set with payload+array+temperature terms: payload on %.1f "
        "nT rms, off %.1f\n",
        rms(all.lastOrbitOn), rms(all.lastOrbitOff));
    // No hk: the payload bias (|c|·1.2 A ≈ 1.8 µT) is in the payload-on residual in full. With
    // the payload term what is left there is the unmodelled array/temperature bias, as on the
    // payload-off samples (~170 nT here); with every term, noise and reference error.
    EXPECT_LT(on, 0.3 * onNone) << "the payload bias is modelled";
    EXPECT_LT(on, 2.0 * off);
    EXPECT_LT(rms(all.lastOrbitOn), 0.1 * onNone);
    EXPECT_LT(rms(all.lastOrbitOff), 0.5 * offNone);
    // The payload-off samples do not pay for it (both models have the same unmodelled array
    // current and temperature bias there).
    EXPECT_LT(off, 1.5 * offNone);
    // Without hk the paper's rule rejected payload-on samples; with hk they are learned from.
    EXPECT_GT(
        none.counters.rejects[static_cast<std::size_t>(calib::RejectReason::PAYLOAD_CURRENT_ON)],
        5000U);
    EXPECT_EQ(
        hk.counters.rejects[static_cast<std::size_t>(calib::RejectReason::PAYLOAD_CURRENT_ON)], 0U);
    EXPECT_GT(hk.counters.accepted, none.counters.accepted + 5000U);
}

TEST(HkRegressors, ShadowRlsLearnsTheHkTermsFromEveryLearnedSample) {
    // The shadow RLS has the configured hk terms (calib::RlsHk::ESTIMATE): it sees every
    // learned sample, payload on or off, as SGD does.
    for (const FullRun* r : {&withHk(), &withAllHk(), &withoutHk()}) {
        EXPECT_EQ(r->rlsSamples, r->sgdSamples) << r->channels.size() << " channels";
        ASSERT_TRUE(r->haveRls);
        EXPECT_EQ(r->rls.hkCount, r->spec.hkCount);
    }
    // All three channels: the same batch statistics over the learned samples (the learnedAll
    // regressors are payload, array, temperature: the configured order) give the RLS set and
    // its covariance; every hk coefficient is within 3σ of the simulated truth.
    const FullRun& all = withAllHk();
    ASSERT_EQ(all.learnedAll.size(), all.rlsSamples);
    calib::RlsEstimator batch(all.spec, Eigen::Matrix3d::Identity(), calib::RlsHk::ESTIMATE);
    for (const calib::Observation& o : all.learnedAll) {
        batch.update(o);
    }
    calib::CalibrationParams b;
    ASSERT_TRUE(batch.estimate(b));
    EXPECT_LT((calib::pack(b, all.spec) - calib::pack(all.rls, all.spec)).cwiseAbs().maxCoeff(),
              1e-3)
        << "the shadow RLS is the batch estimate of what it learned from";
    // σ: the RLS covariance (white residuals) inflated by sqrt(τ), τ the integrated
    // autocorrelation time of the RLS set's residuals along the stream (calibration-notes §4.2:
    // the reference error, IGRF truth against the WMM reference, is correlated along the orbit).
    std::vector<double> res;
    for (const calib::Observation& o : all.learnedAll) {
        res.push_back(calib::apply(all.rls, o).norm() - o.refMagnitude_nT);
    }
    double mean = 0.0;
    for (double v : res) {
        mean += v;
    }
    mean /= static_cast<double>(res.size());
    const auto acf = [&](std::size_t lag) {
        double num = 0.0;
        double den = 0.0;
        for (std::size_t i = 0; i < res.size(); ++i) {
            den += (res[i] - mean) * (res[i] - mean);
            if (i + lag < res.size()) {
                num += (res[i] - mean) * (res[i + lag] - mean);
            }
        }
        return num / den;
    };
    double tau = 1.0;
    for (std::size_t lag = 1; lag < 2000; ++lag) {
        const double rho = acf(lag);
        if (rho < 0.05) {
            break;
        }
        tau += 2.0 * rho;
    }
    const Eigen::MatrixXd cov = batch.covariance() * tau;
    // The same samples through lib/calib's batch NLLS (Levenberg–Marquardt on the magnitude
    // residual): the maximum-likelihood set the RLS should reproduce.
    auto nl = calib::fitNlls(calib::DataSplit{all.learnedAll, {}, {}}, all.spec);
    ASSERT_TRUE(nl) << nl.error().message;
    const calib::ParamVec nlv = calib::pack(nl->params, all.spec);
    const Eigen::Vector3d truth[3] = {all.truth.payload_nT_per_A, all.truth.array_nT_per_A,
                                      all.truth.temp_nT_per_C};
    std::printf("rls: %zu samples, residual tau %.1f samples\n", res.size(), tau);
    for (int k = 0; k < 3; ++k) {
        for (int a = 0; a < 3; ++a) {
            const int i = 9 + 3 * k + a;
            const double sigma = std::sqrt(cov(i, i));
            const double est = all.rls.hk_nT_per_unit(a, k);
            std::printf("rls c%d[%d] = %9.2f nlls %9.2f truth %9.2f sigma %6.2f (%+.1f sigma)\n", k,
                        a, est, nlv(i), truth[k](a), sigma, (est - truth[k](a)) / sigma);
            EXPECT_LT(std::abs(est - truth[k](a)), 3.0 * sigma) << "c" << k << " axis " << a;
            EXPECT_LT(std::abs(est - nlv(i)), 0.3 * sigma) << "c" << k << " axis " << a;
        }
    }
    // On magcal/params (dds_convert.hpp toIdl, what publishActive sends when the RLS set is
    // activated: `rls` first in calibration.estimators) the RLS set carries its three hk terms
    // labelled with the configured channels, as the SGD set does.
    magcal_CalibrationParams wire;
    policy::VersionedSet vs;
    vs.version = 7;
    vs.origin = policy::Origin::LEARNED;
    vs.params = all.rls;
    toIdl(vs, 1, magcal_MODEL_SYM, magcal_ORIGIN_LEARNED, wire, all.channels);
    for (int k = 0; k < 3; ++k) {
        EXPECT_EQ(static_cast<std::uint32_t>(wire.param_set.hk_channel[k]),
                  all.channels[static_cast<std::size_t>(k)]);
        for (int a = 0; a < 3; ++a) {
            EXPECT_EQ(wire.param_set.hk_coeff_S_nT_per_unit[3 * k + a],
                      all.rls.hk_nT_per_unit(a, k));
        }
    }
    // And its set is at the floor on the last orbit's learned samples, like SGD's.
    const double rmsRls = calib::residualStats(all.lastLearned, all.rls).rms_nT;
    const double rmsSgd = calib::residualStats(all.lastLearned, all.learned).rms_nT;
    std::printf("last orbit rms: rls %.1f nT, sgd %.1f nT\n", rmsRls, rmsSgd);
    EXPECT_LT(rmsRls, 1.2 * rmsSgd);
}

TEST(HkRegressors, StaleHousekeepingIsCalibratedWithTheActiveSetButNotLearned) {
    Rig rig({PAYLOAD}, false, 0.3);
    SampleOutput out;
    for (int i = 0; i < 100; ++i) {
        ASSERT_TRUE(rig.step(out));
        EXPECT_FALSE(out.flags & out_flag::HK_STALE);
    }
    // An active set with a payload term, so the output shows whether the regressor is used.
    calib::CalibrationParams active = rig.loop->learned();
    active.hkCount = 1;
    active.hk_nT_per_unit.col(0) = Eigen::Vector3d(-850.0, 1240.0, 560.0);
    rig.active = active;
    const std::uint64_t learnedBefore = rig.loop->sgd().samples();
    const std::uint64_t acceptedBefore = rig.loop->counters().accepted;
    std::uint64_t freshAccepted = 0;  // the first sample after the stop is still fresh
    HousekeepingSample held;
    ASSERT_NE(rig.hk.get(rig.truth.t_unix_s, held), LatestStatus::MISSING);
    // Housekeeping stops: 4 s samples, 5 s limit → stale from the second sample on.
    int stale = 0;
    for (int i = 0; i < 30; ++i) {
        ASSERT_TRUE(rig.step(out, false));
        // magcal/calibrated's quality flags, as SamplePipeline composes them for this sample.
        const std::uint32_t quality = calibratedQualityFlags(0, out.flags, rig.in.saturated);
        if (!(out.flags & out_flag::HK_STALE)) {
            EXPECT_FALSE(quality & magcal_QUALITY_HK_STALE);
            freshAccepted += out.reason == calib::RejectReason::ACCEPTED ? 1 : 0;
            continue;
        }
        ++stale;
        EXPECT_TRUE(quality & magcal_QUALITY_HK_STALE) << "stale housekeeping on the sample";
        EXPECT_FALSE(rig.in.hkFresh);
        // Calibrated with the active set on the held (last known) regressor.
        calib::Observation o = rig.observation(out);
        EXPECT_DOUBLE_EQ(o.hk[0], held.payloadCurrent_A);
        const Eigen::Vector3d want = calib::apply(active, o);
        EXPECT_DOUBLE_EQ(out.calibrated_S_nT[0], want.x());
        EXPECT_DOUBLE_EQ(out.calibrated_S_nT[1], want.y());
        EXPECT_DOUBLE_EQ(out.calibrated_S_nT[2], want.z());
    }
    EXPECT_GE(stale, 25);
    EXPECT_LE(freshAccepted, 1U);
    EXPECT_EQ(rig.loop->counters().hkStale, static_cast<std::uint64_t>(stale));
    EXPECT_EQ(rig.loop->sgd().samples(), learnedBefore + freshAccepted) << "not learned from";
    EXPECT_EQ(rig.loop->counters().accepted, acceptedBefore + freshAccepted)
        << "not counted as accepted";
    // Housekeeping returns: learning resumes.
    for (int i = 0; i < 10; ++i) {
        ASSERT_TRUE(rig.step(out));
    }
    EXPECT_GT(rig.loop->sgd().samples(), learnedBefore);
}

TEST(HkRegressors, CalibratedQualityFlagsCarryEachSourceBit) {
    EXPECT_EQ(calibratedQualityFlags(0, 0, false), 0U);
    EXPECT_EQ(calibratedQualityFlags(0, out_flag::HK_STALE, false), magcal_QUALITY_HK_STALE);
    EXPECT_EQ(calibratedQualityFlags(0, out_flag::REJECTED, false), magcal_QUALITY_REJECTED);
    EXPECT_EQ(calibratedQualityFlags(0, out_flag::POSITION_INVALID, false),
              magcal_QUALITY_NO_REFERENCE);
    EXPECT_EQ(calibratedQualityFlags(0, 0, true), magcal_QUALITY_SATURATED);
    EXPECT_EQ(calibratedQualityFlags(magcal_QUALITY_COMPARE_B,
                                     out_flag::HK_STALE | out_flag::REJECTED, true),
              magcal_QUALITY_COMPARE_B | magcal_QUALITY_HK_STALE | magcal_QUALITY_REJECTED |
                  magcal_QUALITY_SATURATED);
    // The new bit is distinct from every other QUALITY_ bit (additive IDL change).
    EXPECT_EQ(magcal_QUALITY_HK_STALE & (magcal_QUALITY_SATURATED | magcal_QUALITY_REJECTED |
                                         magcal_QUALITY_NO_REFERENCE | magcal_QUALITY_UNCALIBRATED |
                                         magcal_QUALITY_COMPARE_B | magcal_QUALITY_DEVICE_FAULT),
              0U);
}

TEST(HkRegressors, WithoutHkTermsStaleHousekeepingChangesNothing) {
    Rig rig({}, true, 0.2);
    SampleOutput out;
    for (int i = 0; i < 20; ++i) {
        ASSERT_TRUE(rig.step(out, i < 5));
        EXPECT_FALSE(out.flags & out_flag::HK_STALE);
    }
    EXPECT_EQ(rig.loop->counters().hkStale, 0U);
}

TEST(HkRegressors, NothingIsAllocatedPerSample) {
    Rig rig({PAYLOAD, ARRAY}, false, 0.3);
    SampleOutput out;
    for (int i = 0; i < 60; ++i) {  // warm-up: first frame refresh, first SGD steps
        ASSERT_TRUE(rig.step(out));
    }
    std::size_t allocations = 0;
    std::uint64_t hkSteps = rig.loop->counters().sgdSteps;
    {
        magcal::test::AllocationScope scope;
        for (int i = 0; i < 300; ++i) {
            ASSERT_TRUE(rig.step(out));
        }
        allocations = scope.allocations();
    }
    hkSteps = rig.loop->counters().sgdSteps - hkSteps;
    EXPECT_EQ(allocations, 0U) << "housekeeping holder + regressors + loop with 2 hk terms";
    EXPECT_GT(hkSteps, 5U);
    EXPECT_EQ(rig.loop->learned().hkCount, 2);
}

TEST(HkRegressors, EstimatorBlobKeepsTheHkTermsAndTheirChannels) {
    Rig straight({PAYLOAD}, false, 0.8);  // 0.8 orbit of 4 s samples: ~1150
    Rig resumed({PAYLOAD}, false, 0.8);
    SampleOutput out;
    for (int i = 0; i < 437 + 300; ++i) {
        ASSERT_TRUE(straight.step(out));
    }
    for (int i = 0; i < 437; ++i) {
        ASSERT_TRUE(resumed.step(out));
    }
    const calib::ModelSpec spec = resumed.cfg.model;
    const auto blobs = estimatorBlobs(*resumed.loop, spec, 5);
    const EstimatorBlob* sgd = findBlob(blobs, "sgd");
    ASSERT_NE(sgd, nullptr);
    EXPECT_EQ(sgd->schemaVersion, SGD_BLOB_SCHEMA);
    const std::uint32_t payload[] = {PAYLOAD};
    auto c = decodeSgdBlob(*sgd, spec, payload);
    ASSERT_TRUE(c) << c.error().message;
    ASSERT_EQ(c->hkChannels.size(), 1U);
    EXPECT_EQ(c->hkChannels[0], PAYLOAD);
    EXPECT_NE(c->state.d.col(0).norm(), 0.0) << "the hk term is in the state";

    // Restart from the blob: continues exactly (the hk coefficient included).
    const calib::CalibrationParams persisted = resumed.loop->learned();
    resumed.loop.emplace(*resumed.models, geo::FrameTransformer{}, resumed.orbit, resumed.cfg,
                         persisted);
    Logger log(LogLevel::ERROR);
    EXPECT_EQ(restoreEstimators(*resumed.loop, blobs, spec, 5, log), 2);
    for (int i = 0; i < 300; ++i) {
        ASSERT_TRUE(resumed.step(out));
    }
    const Eigen::Vector3d a = straight.loop->learned().hk_nT_per_unit.col(0);
    const Eigen::Vector3d b = resumed.loop->learned().hk_nT_per_unit.col(0);
    EXPECT_LT((a - b).cwiseAbs().maxCoeff(), 1e-6) << a.transpose() << " vs " << b.transpose();
    EXPECT_EQ(straight.loop->sgd().samples(), resumed.loop->sgd().samples());

    // Another channel list: refused, naming both.
    const std::uint32_t array[] = {ARRAY};
    auto e = decodeSgdBlob(*sgd, spec, array);
    ASSERT_FALSE(e);
    EXPECT_NE(e.error().message.find("payload_current_A"), std::string::npos) << e.error().message;
    EXPECT_NE(e.error().message.find("array_current_A"), std::string::npos) << e.error().message;
    // restoreEstimators refuses it too (logged) for a loop with other channels: SGD starts fresh.
    SampleLoop other(*resumed.models, geo::FrameTransformer{}, resumed.orbit,
                     loopConfig({ARRAY}, false), persisted);
    // RLS records its channels too (blob schema 2): refused as well, both start fresh.
    EXPECT_EQ(restoreEstimators(other, blobs, spec, 5, log), 0);
    EXPECT_EQ(other.shadowRls().samples(), 0U);
    EXPECT_EQ(other.sgd().samples(), 0U);

    // Schema 2 (before the channel list): read without hk terms, refused with them.
    EstimatorBlob v2 = *sgd;
    v2.schemaVersion = SGD_BLOB_SCHEMA_NO_CHANNELS;
    v2.data.resize(v2.data.size() - 4);  // no channel list
    e = decodeSgdBlob(v2, spec, payload);
    ASSERT_FALSE(e);
    EXPECT_NE(e.error().message.find("schema 2"), std::string::npos) << e.error().message;
    Rig plain({}, true, 0.2);
    for (int i = 0; i < 60; ++i) {
        ASSERT_TRUE(plain.step(out));
    }
    EstimatorBlob plain2 = *findBlob(estimatorBlobs(*plain.loop, plain.cfg.model, 2), "sgd");
    plain2.schemaVersion = SGD_BLOB_SCHEMA_NO_CHANNELS;  // same bytes without hk terms
    auto p = decodeSgdBlob(plain2, plain.cfg.model);
    ASSERT_TRUE(p) << p.error().message;
    EXPECT_EQ(p->state.samples, plain.loop->sgd().samples());
}

TEST(HkRegressors, HolderRegressorsFreshStaleMissingInvalid) {
    HousekeepingHolder h(5.0);
    HkChannelList ch;
    ch.count = 2;
    ch.channel = {PAYLOAD, 6, 0, 0};  // payload current, sensor temperature
    HkRegressors r = h.regressors(100.0, ch);
    EXPECT_FALSE(r.fresh);
    EXPECT_EQ(r.count, 2);
    EXPECT_EQ(r.value[0], 0.0);
    HousekeepingSample s;
    s.t_unix_s = 100.0;
    s.payloadCurrent_A = 1.2;
    s.sensorTemperature_C = 21.5;
    s.validMask = 0x21;  // channels 1 and 6
    ASSERT_TRUE(h.update(s));
    r = h.regressors(103.0, ch);
    EXPECT_TRUE(r.fresh);
    EXPECT_EQ(r.value[0], 1.2);
    EXPECT_EQ(r.value[1], 21.5);
    r = h.regressors(106.0, ch);  // 6 s old, limit 5 s: held, not fresh
    EXPECT_FALSE(r.fresh);
    EXPECT_EQ(r.value[0], 1.2);
    s.t_unix_s = 107.0;
    s.validMask = 0x01;  // temperature not valid
    ASSERT_TRUE(h.update(s));
    r = h.regressors(107.0, ch);
    EXPECT_FALSE(r.fresh);
    EXPECT_EQ(r.value[1], 0.0);
    EXPECT_EQ(hkChannelFromName("sensor_temperature_C"), 6U);
    EXPECT_EQ(hkChannelFromName("nope"), 0U);
    EXPECT_EQ(hkChannelName(PAYLOAD), "payload_current_A");
}

TEST(HkRegressors, PolicyRunnerCalibratesWithTheHkTermsAndFlagsStaleHousekeeping) {
    const std::string dir = std::string(MAGCAL_BINARY_DIR) + "/test-tmp/hk_policy_runner";
    std::filesystem::remove_all(dir);
    PosixFileSystem posix;
    StateStore store(posix, {.dir = dir, .backgroundWrites = false});
    store.open();
    Logger log(LogLevel::ERROR);
    geo::FrameConfig fc;
    fc.time.allowLeapTableExtrapolation = true;
    auto frames = geo::FrameTransformer::create(fc);
    ASSERT_TRUE(frames.has_value());
    PolicyRunner::Options o;
    o.spec = {calib::ModelKind::SYM, 1};
    o.hkChannels = {PAYLOAD};
    calib::CalibrationParams factory;
    factory.hkCount = 1;
    factory.hk_nT_per_unit.col(0) = Eigen::Vector3d(-850.0, 1240.0, 560.0);
    PolicyRunner runner(o, factory, *frames, store, log, 1.8e9);
    runner.restore();

    SampleInput in;
    in.t_unix_s = 1.8e9;
    in.field_S_nT = {21000.0, -5000.0, 33000.0};
    in.hk[0] = 1.2;
    in.hkCount = 1;
    SampleOutput out;
    out.refMagnitude_nT = 40000.0;
    out.reason = calib::RejectReason::ACCEPTED;
    (void)runner.onSample(in, out, factory);
    calib::Observation obs{.field_S_nT = in.field_S_nT, .hk = in.hk, .hkCount = 1};
    const Eigen::Vector3d want = calib::apply(factory, obs);
    EXPECT_DOUBLE_EQ(out.calibrated_S_nT[0], want.x()) << "the set's payload term applied";
    EXPECT_DOUBLE_EQ(out.calibrated_S_nT[1], want.y());
    EXPECT_GT(std::abs(out.calibrated_S_nT[1] - in.field_S_nT[1]), 1000.0);
    magcal_Status st{};
    toIdl(runner.status(), st);
    EXPECT_FALSE(st.flags & magcal_STATUS_HK_STALE);

    in.t_unix_s += 1.0;
    out.flags = out_flag::HK_STALE;
    (void)runner.onSample(in, out, factory);
    st = magcal_Status{};
    toIdl(runner.status(), st);
    EXPECT_TRUE(st.flags & magcal_STATUS_HK_STALE);
    in.t_unix_s += 1.0;
    out.flags = 0;
    (void)runner.onSample(in, out, factory);
    st = magcal_Status{};
    toIdl(runner.status(), st);
    EXPECT_FALSE(st.flags & magcal_STATUS_HK_STALE) << "fresh again";

    // The per-sample part with hk terms (regressor moments for the gate) allocates nothing.
    std::size_t allocations = 0;
    {
        magcal::test::AllocationScope scope;
        for (int i = 0; i < 500; ++i) {
            in.t_unix_s += 1.0;
            in.hk[0] = (i / 50) % 2 == 0 ? 1.2 : 0.0;
            (void)runner.learnNext();
            (void)runner.onSample(in, out, factory);
        }
        allocations = scope.allocations();
    }
    EXPECT_EQ(allocations, 0U);
}

/// Welford mean and centred scatter of the first `c` regressors of `obs` (as policy::HkMoments).
void hkMoments(const std::vector<calib::Observation>& obs, int c, std::uint64_t& n,
               Eigen::Vector4d& mean, Eigen::Matrix4d& scatter) {
    n = 0;
    mean.setZero();
    scatter.setZero();
    for (const auto& o : obs) {
        Eigen::Vector4d h = Eigen::Vector4d::Zero();
        for (int i = 0; i < c; ++i) {
            h(i) = o.hk[static_cast<std::size_t>(i)];
        }
        ++n;
        const Eigen::Vector4d d = h - mean;
        mean += d / static_cast<double>(n);
        scatter += d * (h - mean).transpose();
    }
}

TEST(HkRegressors, ObservabilityGateFlagsHkTermsTheSamplesCannotDetermine) {
    // payload-heavy: payload current, array current and temperature all vary, and not in
    // proportion: every term is determined.
    const FullRun& all = withAllHk();
    std::uint64_t n = 0;
    Eigen::Vector4d mean;
    Eigen::Matrix4d scatter;
    hkMoments(all.learnedAll, 3, n, mean, scatter);
    std::vector<std::string> weak;
    policy::addWeakHkTerms(3, n, mean, scatter, weak);
    EXPECT_TRUE(weak.empty()) << weak.front();
    // A constant temperature is the offset again; a channel proportional to another one cannot
    // be told from it; an always-zero channel has no effect (not weak).
    std::vector<calib::Observation> synth(all.learnedAll.begin(), all.learnedAll.begin() + 5000);
    for (auto& o : synth) {
        o.hk = {o.hk[0], 21.0, 2.5 * o.hk[0], 0.0};
    }
    hkMoments(synth, 4, n, mean, scatter);
    weak.clear();
    policy::addWeakHkTerms(4, n, mean, scatter, weak);
    ASSERT_EQ(weak.size(), 3U);
    EXPECT_EQ(weak[0], "c0");
    EXPECT_EQ(weak[1], "c1");
    EXPECT_EQ(weak[2], "c2");
}

TEST(HkRegressors, PersistedSetsMapTheirHkTermsOntoTheConfiguredChannels) {
    StoredParameterSet s;
    s.version = 7;
    s.hk = {HkTerm{PAYLOAD, {1.0, 2.0, 3.0}}, HkTerm{ARRAY, {4.0, 5.0, 6.0}}};
    std::string note;
    const std::uint32_t same[] = {PAYLOAD, ARRAY};
    policy::VersionedSet v = withConfiguredHk(s, same, &note);
    EXPECT_EQ(v.params.hkCount, 2);
    EXPECT_EQ(v.params.hk_nT_per_unit(2, 1), 6.0);
    EXPECT_TRUE(note.empty()) << note;
    // The array current only: its term becomes term 0; the payload term is dropped.
    const std::uint32_t arrayOnly[] = {ARRAY};
    v = withConfiguredHk(s, arrayOnly, &note);
    ASSERT_EQ(v.params.hkCount, 1);
    EXPECT_EQ(v.params.hk_nT_per_unit(0, 0), 4.0);
    EXPECT_EQ(v.params.hk_nT_per_unit(0, 1), 0.0);
    EXPECT_NE(note.find("v7"), std::string::npos) << note;
    // A new channel without a stored term: 0; no channels: no terms.
    const std::uint32_t withTemp[] = {TEMP, PAYLOAD};
    v = withConfiguredHk(s, withTemp);
    ASSERT_EQ(v.params.hkCount, 2);
    EXPECT_EQ(v.params.hk_nT_per_unit.col(0).norm(), 0.0);
    EXPECT_EQ(v.params.hk_nT_per_unit(1, 1), 2.0);
    EXPECT_EQ(withConfiguredHk(s, {}).params.hkCount, 0);
    // Terms stored without channels keep their order (sets from before the channels).
    s.hk[0].channel = 0;
    s.hk[1].channel = 0;
    v = withConfiguredHk(s, arrayOnly);
    EXPECT_EQ(v.params.hkCount, 2);
    EXPECT_EQ(v.params.hk_nT_per_unit(0, 0), 1.0);
}

TEST(HkRegressors, ConfigKeysAreValidatedAndDumped) {
    auto c = parseConfig("[calibration]\nhk_channels = [\"payload_current_A\"]\n", "t.toml");
    ASSERT_TRUE(c) << c.error().message;
    EXPECT_EQ(c->calibration.hkChannels.size(), 1U);
    EXPECT_EQ(c->calibration.payloadScreen, "auto");
    EXPECT_FALSE(payloadScreenOn(c->calibration)) << "auto: payload bias modelled";
    c = parseConfig("[calibration]\nhk_channels = [\"array_current_A\"]\n", "t.toml");
    ASSERT_TRUE(c);
    EXPECT_TRUE(payloadScreenOn(c->calibration)) << "auto: payload bias not modelled";
    c = parseConfig(
        "[calibration]\nhk_channels = [\"payload_current_A\"]\npayload_screen = \"on\"\n",
        "t.toml");
    ASSERT_TRUE(c);
    EXPECT_TRUE(payloadScreenOn(c->calibration));
    EXPECT_TRUE(payloadScreenOn(defaultConfig().calibration)) << "default: today's behaviour";
    EXPECT_TRUE(defaultConfig().calibration.hkChannels.empty());

    c = parseConfig("[calibration]\nhk_channels = [\"payload_current_mA\"]\n", "t.toml");
    ASSERT_FALSE(c);
    EXPECT_NE(c.error().message.find("calibration.hk_channels"), std::string::npos);
    EXPECT_NE(c.error().message.find("payload_current_mA"), std::string::npos);
    c = parseConfig(
        "[calibration]\nhk_channels = [\"aux_0\", \"aux_1\", \"aux_2\", \"aux_3\", "
        "\"array_current_A\"]\n",
        "t.toml");
    ASSERT_FALSE(c);
    EXPECT_NE(c.error().message.find("at most 4"), std::string::npos) << c.error().message;
    c = parseConfig("[calibration]\npayload_screen = \"maybe\"\n", "t.toml");
    ASSERT_FALSE(c);
    EXPECT_NE(c.error().message.find("calibration.payload_screen"), std::string::npos);

    const std::string dump = dumpConfig(defaultConfig());
    EXPECT_NE(dump.find("hk_channels = []"), std::string::npos);
    EXPECT_NE(dump.find("payload_screen = \"auto\""), std::string::npos);
    auto back = parseConfig(dump, "dump.toml");
    EXPECT_TRUE(back) << "the dump parses: " << (back ? "" : back.error().message);
}

}  // namespace
