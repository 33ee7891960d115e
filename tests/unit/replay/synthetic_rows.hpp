#pragma once
// Test helper: a ReplayResult of hand-made rows (no file, no field model) whose raw field is
// the inverse of a known calibration of random directions, split in time order.
#include <cmath>
#include <numeric>
#include <random>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/LU>

#include "calib/params.hpp"
#include "replay/replay.hpp"
#include "replay/split.hpp"

namespace magcal::replay_test {

/// The paper-form set g = (0.82, 0.88, 0.86), b = (34600, -5970, -130) nT.
inline calib::CalibrationParams knownSet() {
    auto p = calib::parseSet("g=0.82,0.88,0.86;b=34600,-5970,-130");
    EXPECT_TRUE(p);
    return *p;
}

/// n rows at 10 s: a calibrated field of 30-50 µT in a random direction, |B_ref| = its
/// magnitude plus Gaussian noise of `noise_nT`, and the raw field B_M = M⁻¹·B_C + o of
/// `truth`. Split `split` (time order by default), sensor σ 15 nT, one model of σ 100 nT.
inline replay::ReplayResult syntheticResult(std::size_t n, const calib::CalibrationParams& truth,
                                            double noise_nT, std::uint64_t seed = 1,
                                            const std::string& split = "time:0.6,0.2,0.2") {
    replay::ReplayResult res;
    res.options.file = "synthetic.csv";
    res.options.split = split;
    res.modelNames = {"model"};
    res.modelSigma_nT = {100.0};
    res.sensorSigma_nT = 15.0;
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> g(0.0, 1.0);
    std::uniform_real_distribution<double> f(30000.0, 50000.0);
    const Eigen::Matrix3d inv = truth.matrix.inverse();
    res.data.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
        Eigen::Vector3d d(g(rng), g(rng), g(rng));
        const Eigen::Vector3d bc = d.normalized() * f(rng);
        const Eigen::Vector3d bm = inv * bc + truth.offset_nT;
        replay::Row& row = res.data[i];
        row.t_unix_s = 1.8e9 + 10.0 * static_cast<double>(i);
        row.mag_nT = {bm.x(), bm.y(), bm.z()};
        row.ref_nT = bc.norm() + noise_nT * g(rng);
        row.line = static_cast<std::uint32_t>(i + 2);
    }
    res.rows = n;
    res.accepted = n;
    std::vector<std::size_t> accepted(n);
    std::iota(accepted.begin(), accepted.end(), std::size_t{0});
    auto spec = replay::parseSplit(split);
    EXPECT_TRUE(spec) << (spec ? "" : spec.error().message);
    auto s =
        replay::applySplit(*spec, calib::ModelSpec{calib::ModelKind::DIAG, 0}, accepted, {}, res);
    EXPECT_TRUE(s) << (s ? "" : s.error().message);
    return res;
}

}  // namespace magcal::replay_test
