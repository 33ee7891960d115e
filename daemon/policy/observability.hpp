// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file observability.hpp
/// @brief The maths of the observability gate (README "Observability gate"): lib/calib's report
/// re-judged by the policy's own condition limit, and the hk terms' part, which the RLS behind
/// the report does not model: running moments of the trained samples' regressors and the test
/// of which hk coefficients those samples cannot determine. Pure; `HkMoments::add` is
/// allocation-free (fixed 4×4), the judgements allocate (control path).

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "calib/types.hpp"

namespace magcal::policy {

/// [nT] a direction whose 1σ field effect exceeds this is poorly determined (lib/calib's default).
inline constexpr double WEAK_SIGMA_NT = 50.0;

/// The observability the gate sees: lib/calib's report with its weak directions re-judged by the
/// policy's limit (eigenvalue below λ_max / maxConditionNumber, or σ above weakSigma_nT).
calib::Observability gateObservability(const calib::Observability& o, double maxConditionNumber,
                                       double weakSigma_nT);

/// The hk terms of a +hk model that the trained samples cannot determine, appended to
/// `weakParameters` as "c<k>": a channel that was not always zero whose variation not explained
/// by the other channels and a constant (the offset), 1/(Cov⁻¹)_kk, is below 1e-3 of its mean
/// square — lib/calib's weak rule (eigenvalue below λ_max/1e3) for a regressor. An always-zero
/// channel is not weak: its coefficient has no effect and SGD leaves it at its start value.
/// @param[in] mean, scatter Welford mean and centred scatter Σ(h−h̄)(h−h̄)ᵀ of n samples
void addWeakHkTerms(std::size_t channels, std::uint64_t n, const Eigen::Vector4d& mean,
                    const Eigen::Matrix4d& scatter, std::vector<std::string>& weakParameters);

/// Running mean and centred scatter of the first `channels` (≤ 4) hk regressors of the trained
/// samples (Welford), the input of addWeakHkTerms.
class HkMoments {
public:
    explicit HkMoments(std::size_t channels = 0) noexcept : m_channels(channels) {}
    /// Add one trained observation's regressors (no-op without hk terms). No allocation.
    void add(const calib::Observation& obs) noexcept;
    void reset() noexcept;
    /// Append the weak hk terms (addWeakHkTerms over what was added).
    void addWeak(std::vector<std::string>& weakParameters) const;

    std::uint64_t count() const noexcept { return m_n; }
    const Eigen::Vector4d& mean() const noexcept { return m_mean; }
    const Eigen::Matrix4d& scatter() const noexcept { return m_scatter; }

private:
    std::size_t m_channels{0};
    std::uint64_t m_n{0};
    Eigen::Vector4d m_mean{Eigen::Vector4d::Zero()};
    Eigen::Matrix4d m_scatter{Eigen::Matrix4d::Zero()};
};

}  // namespace magcal::policy
