#pragma once
/// @file training_window.hpp
/// @brief σ of a streaming estimator's set (SgdStream, the sgd-pre stream, RlsEstimator) at its
/// final point: the streaming estimators keep no data, so the caller keeps the most recent
/// trained samples in a fixed ring (allocated once) and asks for the report of any set on them.
/// The report is `reportAt` with SigmaMode::CORRELATED: the same Fisher information, reduced χ²
/// and √τ inflation (correlationTime) as the batch fits, so σ is comparable across estimators.

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "calib/types.hpp"
#include "calib/uncertainty.hpp"

namespace magcal::calib {

class TrainingWindow {
public:
    /// @param[in] capacity samples kept (the newest), >= 1 (clamped); allocated here
    explicit TrainingWindow(std::size_t capacity);

    /// Keep one trained sample, dropping the oldest when full. Non-finite samples are not kept
    /// (false). No allocation: the hot path may call it.
    bool add(const Observation& obs) noexcept;
    [[nodiscard]] std::size_t size() const noexcept { return m_size; }
    [[nodiscard]] std::size_t capacity() const noexcept { return m_ring.size(); }
    /// Samples ever added (kept or since dropped), for "trained on n of N" messages.
    [[nodiscard]] std::uint64_t added() const noexcept { return m_added; }
    void clear() noexcept {
        m_size = 0;
        m_head = 0;
    }
    /// Time of the oldest / newest kept sample [s] (0 when empty).
    [[nodiscard]] double oldest_unix_s() const noexcept;
    [[nodiscard]] double newest_unix_s() const noexcept;

    /// The kept samples in the order they were added (oldest first), copied into `out` (its
    /// capacity is reused, so a caller that keeps `out` allocates once).
    void ordered(std::vector<Observation>& out) const;

    /// The full report of `params` as the streaming estimator's final point on the kept
    /// samples: reportAt(train = window, spec, params, method, iterations, steps, mode).
    /// Control path (allocates). Fewer than paramCount(spec) + 1 samples: the report's
    /// covariance is empty and σ unknown (reason says why).
    [[nodiscard]] FitReport report(ModelSpec spec, const CalibrationParams& params,
                                   const std::string& method, int iterations, std::uint64_t steps,
                                   SigmaMode mode = SigmaMode::CORRELATED) const;

private:
    std::vector<Observation> m_ring;
    std::size_t m_head{0};  ///< next slot to write
    std::size_t m_size{0};
    std::uint64_t m_added{0};
};

}  // namespace magcal::calib
