// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file state_fixtures.hpp
/// @brief State-store test fixtures shared by the daemon and policy tests: a valid stored set, a
/// valid quality block, NaN-aware set comparison, and the frame transformer the PolicyRunner
/// tests construct (leap-second table extrapolated: the synthetic streams are in 2027). Link
/// `magcal_test_support` for the include path.

#include <bit>
#include <cmath>
#include <cstdint>

#include <gtest/gtest.h>

#include "app/state_store.hpp"
#include "geo/transformer.hpp"

namespace magcal::test {

/// A valid learned diag set of sensor 7 with one hk term, a σ vector and a NaN validation RMS
/// (NaN must survive a restart bit-exactly).
inline daemon::StoredParameterSet storedSet(std::uint64_t version, double gain = 1.0,
                                            double offset_nT = 100.0) {
    daemon::StoredParameterSet s;
    s.version = version;
    s.sensorId = 7;
    s.model = "diag";
    s.matrix = {gain, 0, 0, 0, gain * 0.9, 0, 0, 0, gain * 1.1};
    s.offset_S_nT = {offset_nT, -offset_nT, 0.5 * offset_nT};
    s.hk = {daemon::HkTerm{1, {1.5, -2.5, 3.25}}};
    s.sigma = {0.01, 0.02, 0.03, 1.0, 2.0, 3.0};
    s.origin = daemon::ParamOrigin::LEARNED;
    s.reason = "validation improved by 12%";
    s.activated_unix_s = 1797206400.25;
    s.validationRms_nT = std::nan("");
    return s;
}

/// A valid quality block of a diag set (6 parameters): σ, a correlated positive definite
/// covariance with σ² on its diagonal, statistics and counts. `scale` multiplies σ.
inline daemon::StoredQuality storedQuality(double scale = 1.0) {
    daemon::StoredQuality q;
    q.known = true;
    q.estimator = 2;  // policy::Estimator::SGD_PRE
    q.modelKind = 1;  // calib::ModelKind::DIAG
    q.hkCount = 0;
    q.sigma = {1.5e-4 * scale, 2.5e-4 * scale, 3.5e-4 * scale,
               2.0 * scale,    3.0 * scale,    4.0 * scale};
    const std::size_t p = q.sigma.size();
    q.covariance.assign(p * p, 0.0);
    for (std::size_t i = 0; i < p; ++i) {
        for (std::size_t j = 0; j < p; ++j) {
            const double rho = i == j ? 1.0 : (i + 3 == j || j + 3 == i ? -0.6 : 0.1);
            q.covariance[i * p + j] = rho * q.sigma[i] * q.sigma[j];
        }
    }
    q.undetermined = 0;
    q.conditionNumber = 812.5;
    q.weakestDirection = {0.0, 0.0, 0.6, 0.0, 0.0, 0.8};
    q.sigmaInflation = 1.7;
    q.train = {1200, 0.25, 31.0, 38.5, 140.0};
    q.val = {300, -0.5, 32.0, 40.0, 120.0};
    q.trainStart_unix_s = 1797200000.0;
    q.trainEnd_unix_s = 1797206000.0;
    q.steps = 4800;
    q.epochs = 0;
    q.heldOutSamples = 300;
    return q;
}

/// Equal, comparing the validation RMS by its bits (NaN != NaN) and the rest with ==.
inline bool sameSet(const daemon::StoredParameterSet& a, const daemon::StoredParameterSet& b) {
    daemon::StoredParameterSet a2 = a;
    daemon::StoredParameterSet b2 = b;
    const bool rmsSame = std::bit_cast<std::uint64_t>(a.validationRms_nT) ==
                         std::bit_cast<std::uint64_t>(b.validationRms_nT);
    a2.validationRms_nT = b2.validationRms_nT = 0;
    return rmsSame && a2 == b2;
}

/// The frame transformer of the PolicyRunner tests.
inline geo::FrameTransformer testFrames() {
    geo::FrameConfig fc;
    fc.time.allowLeapTableExtrapolation = true;  // the synthetic streams are in 2027
    auto f = geo::FrameTransformer::create(fc);
    EXPECT_TRUE(f.has_value()) << (f ? "" : f.error().message);
    return *f;
}

}  // namespace magcal::test
