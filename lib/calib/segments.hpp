#pragma once
/// @file segments.hpp
/// @brief Segmentation of a long, time-ordered recording into stretches with one calibration
/// each (`magcal replay --segments`): where does the best-fitting calibration change, and what
/// is each segment's fit. Pure maths on Observations; the replay wires it to its rows.
///
/// Method: binary segmentation on the likelihood of the batch fit (`nlls`). For a segment with
/// its fit θ̂, each sample is linearised at θ̂ (r_k, J_k, σ_k from `linearise`) and block prefix
/// sums of JᵀJ/σ², Jᵀr/σ², r²/σ² are formed, so the χ² of the best (linearised) fit of any
/// stretch [a, t) is χ² = Σr²/σ² − gᵀA⁻¹g from two prefix differences: every split point is
/// scored in O(p³) without refitting. The best split t* maximises the gain
/// G(t) = χ²(segment) − χ²(left) − χ²(right). It is then refined twice by re-linearising the
/// left part at the left fit and the right part at the right fit (the linearisation at the
/// blended θ̂ is only approximate for large changes) and scanning again. The split is kept when
///   G / (s²·κ) > penaltyScale · (p + 1) · ln n    (BIC: p new parameters and one location),
/// with s² = (χ²_left + χ²_right)/(n − 2p) the reduced χ² within the two parts, so a
/// reference error larger than the data's σ does not read as change, and κ = N/N_eff of the
/// segment's normalised residuals at its fit (B·var(means of blocks of B samples)/var(u),
/// ≥ 1), so an error correlated along the orbit (external fields) does not either: the
/// likelihood of correlated residuals counts each as 1/κ of an independent sample
/// (calibration-notes §4.2). Each accepted part is
/// split again (up to maxChanges). Candidate splits are block boundaries (blocks of
/// ⌈n/maxBlocks⌉ samples), so the location resolution is one block.
///
/// Limits: a change shorter than minSegmentSamples is not resolved; gradual drift is cut into
/// steps wherever the penalty is exceeded; κ is one number per segment, so a stretch with a
/// much stronger correlated error than the rest (a storm) can still split (a larger
/// penaltyScale protects against that, at the cost of missing small changes).

#include <cstddef>
#include <span>
#include <vector>

#include "calib/nlls.hpp"
#include "calib/types.hpp"
#include "core/result.hpp"

namespace magcal::calib {

struct SegmentationConfig {
    ModelSpec spec{ModelKind::SYM, 0};
    double penaltyScale{1.0};  ///< × the BIC penalty (p + 1)·ln n
    /// Shortest segment [samples]; 0 = max(20·p, n/50).
    std::size_t minSegmentSamples{0};
    int maxChanges{8};
    std::size_t maxBlocks{4096};  ///< candidate split points per scan
    /// Block length [samples] of the residual-correlation estimate N/N_eff; 0 = max(16, n/100).
    std::size_t correlationBlockSamples{0};
    NllsConfig nlls{};
};

struct Segment {
    std::size_t begin{0}, end{0};  ///< rows [begin, end)
    double tBegin_unix_s{0.0}, tEnd_unix_s{0.0};
    /// fitNlls on the segment's rows; its covariance and sigma are multiplied by
    /// correlationInflation (and sqrt of it), the N/N_eff of its residuals, so that they hold
    /// for residuals correlated along the orbit.
    FitReport fit;
    double correlationInflation{1.0};
};

struct ChangePoint {
    std::size_t index{0};  ///< first row of the new segment
    double t_unix_s{0.0};
    double gain{0.0};     ///< G / s² at the split (dimensionless, compare with penalty)
    double penalty{0.0};  ///< the penalty it exceeded
};

struct Segmentation {
    std::vector<Segment> segments;     ///< in time order, covering all rows
    std::vector<ChangePoint> changes;  ///< in time order (segments.size() − 1 entries)
};

/// Segment `rows` (time-ordered). Fails on invalid data (validateObservations of the whole
/// recording) or when a fit fails.
Result<Segmentation> segmentRecording(std::span<const Observation> rows,
                                      const SegmentationConfig& config = {});

}  // namespace magcal::calib
