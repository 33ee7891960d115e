/// @file coldstart.cpp
/// @brief The replay's cold start (see coldstart.hpp): the start-set check, the bootstrap on
/// the rows that passed the physical checks, and the screen against the first set.

#include "replay/coldstart.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "calib/calib.hpp"
#include "replay/rows.hpp"

namespace magcal::replay {

namespace {

/// The reasons the screen gives after every physical check passed: a row with one of them
/// is a candidate for the bootstrap and is screened again against its first set.
bool passedPhysicalChecks(const Row& row) noexcept {
    const auto why = static_cast<calib::RejectReason>(row.reason);
    return row.ref_nT > 0.0 && (why == calib::RejectReason::ACCEPTED ||
                                why == calib::RejectReason::REFERENCE_MISMATCH ||
                                why == calib::RejectReason::ROBUST_OUTLIER);
}

std::string rejectCounts(const ReplayResult& res) {
    std::string counts;
    for (std::size_t r = 1; r < res.rejects.size(); ++r) {
        if (res.rejects[r] > 0) {
            counts += (counts.empty() ? "" : ", ") +
                      std::string(calib::toString(static_cast<calib::RejectReason>(r))) + " " +
                      std::to_string(res.rejects[r]);
        }
    }
    return counts.empty() ? "none" : counts;
}

/// Rows beyond the 25 % rule under `set`, counted by lib/calib's checkStartSet in blocks (one
/// 128-byte observation per row of a 1M-row file would be 128 MB).
std::uint64_t beyondRule(const ReplayResult& res, const std::vector<std::size_t>& rows,
                         const calib::CalibrationParams& set, const calib::BootstrapConfig& bc) {
    constexpr std::size_t BLOCK = 8192;
    std::vector<calib::Observation> block;
    block.reserve(std::min(BLOCK, rows.size()));
    std::uint64_t beyond = 0;
    for (std::size_t i = 0; i < rows.size(); i += BLOCK) {
        block.clear();
        for (std::size_t j = i; j < std::min(rows.size(), i + BLOCK); ++j) {
            block.push_back(makeObservation(res, rows[j], res.sensorSigma_nT));
        }
        beyond += calib::checkStartSet(block, set, bc).beyond;
    }
    return beyond;
}

}  // namespace

Result<void> coldStart(ReplayResult& res, const ReplayOptions& opts, calib::ModelSpec spec,
                       const calib::CalibrationParams& startSet, bool startIsExisting,
                       std::vector<std::size_t>& accepted) {
    StartReport& st = res.start;
    st.startSet = startIsExisting ? "existing" : "identity";
    std::vector<std::size_t> physical;
    physical.reserve(res.data.size());
    for (std::size_t i = 0; i < res.data.size(); ++i) {
        if (passedPhysicalChecks(res.data[i])) {
            physical.push_back(i);
        }
    }
    st.rows = physical.size();
    const std::string file = opts.file.string();
    if (physical.empty()) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    file + ": no sample passed screening (" + std::to_string(res.data.size()) +
                        " rows rejected: " + rejectCounts(res) +
                        "): no row passed the physical checks, nothing to calibrate from");
    }
    calib::BootstrapConfig bc;
    bc.outlierK = opts.outlierK;
    st.rejectedByStartSet = beyondRule(res, physical, startSet, bc);
    st.rejectedByScreenSet = st.rejectedByStartSet;
    const bool explains = static_cast<double>(st.rejectedByStartSet) <=
                          bc.maxMismatchFraction * static_cast<double>(st.rows);
    if (explains) {
        st.path = calib::StartPath::START_SET;
    } else {
        st.path = calib::StartPath::BOOTSTRAP;
        // The first set from a strided subsample, in time order.
        const std::size_t stride = std::max<std::size_t>(
            1, (physical.size() + BOOTSTRAP_MAX_ROWS - 1) / BOOTSTRAP_MAX_ROWS);
        std::vector<calib::Observation> sub;
        sub.reserve(physical.size() / stride + 1);
        for (std::size_t i = 0; i < physical.size(); i += stride) {
            sub.push_back(makeObservation(res, physical[i], res.sensorSigma_nT));
        }
        st.bootstrapRows = sub.size();
        auto first = calib::bootstrapFirstSet(sub, spec, bc);
        if (!first) {
            return fail(first.error().code,
                        file + ": cold start (the " + st.startSet + " set rejects " +
                            std::to_string(st.rejectedByStartSet) + " of " +
                            std::to_string(st.rows) +
                            " rows by the 25 % rule): " + first.error().message);
        }
        st.first = std::move(*first);
        const std::vector<std::string> names = calib::paramNames(spec);
        for (std::size_t i = 0; i < st.first.held.size() && i < names.size(); ++i) {
            if (st.first.held[i]) {
                st.heldParameters.push_back(names[i]);
            }
        }
        for (const std::string& w : st.first.warnings) {
            res.warnings.push_back("cold start: " + w);
        }
        // The same screen as the ingest pass (the rows passed every earlier check, payload
        // current included), against the first set, in time order: its running outlier scale
        // starts again from the first set's residuals.
        calib::ScreeningConfig scfg;
        scfg.rejectPayloadCurrent = opts.payloadFilter;
        scfg.outlierK = opts.outlierK;
        calib::Screening screen(scfg);
        calib::ScreenInput in{};
        accepted.clear();
        double sumRefVar = 0.0;
        for (std::size_t i : physical) {
            Row& row = res.data[i];
            --res.rejects[row.reason];
            in.obs = makeObservation(res, i, res.sensorSigma_nT);
            const calib::RejectReason why = screen.check(in, st.first.params);
            row.reason = static_cast<std::uint8_t>(why);
            ++res.rejects[row.reason];
            if (why == calib::RejectReason::ACCEPTED) {
                accepted.push_back(i);
                sumRefVar += in.obs.refSigma_nT * in.obs.refSigma_nT;
            }
        }
        st.rejectedByScreenSet =
            res.rejects[static_cast<std::size_t>(calib::RejectReason::REFERENCE_MISMATCH)];
        res.accepted = accepted.size();
        res.refSigmaRms_nT =
            accepted.empty() ? 0.0 : std::sqrt(sumRefVar / static_cast<double>(accepted.size()));
        res.floor_nT = std::sqrt(res.sensorSigma_nT * res.sensorSigma_nT +
                                 res.refSigmaRms_nT * res.refSigmaRms_nT);
    }
    if (accepted.empty()) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    file + ": no sample passed screening (" + std::to_string(res.data.size()) +
                        " rows rejected: " + rejectCounts(res) + "; cold start path " +
                        calib::toString(st.path) + ")");
    }
    if (st.path == calib::StartPath::BOOTSTRAP &&
        static_cast<double>(accepted.size()) <
            (1.0 - bc.maxMismatchFraction) * static_cast<double>(st.rows)) {
        res.warnings.push_back("cold start: the first set explains only " +
                               std::to_string(accepted.size()) + " of " + std::to_string(st.rows) +
                               " rows that passed the physical checks (25 % rule and outlier "
                               "screen)");
    }
    return {};
}

void addBootstrapSet(ReplayResult& res) {
    if (res.start.path != calib::StartPath::BOOTSTRAP) {
        return;
    }
    SetResult sr;
    sr.name = "bootstrap";
    sr.origin = "bootstrap";
    sr.params = res.start.first.params;
    sr.model = calib::ModelSpec{
        isDiagonal(sr.params.matrix) ? calib::ModelKind::DIAG : calib::ModelKind::SYM, 0};
    res.sets.push_back(std::move(sr));
}

}  // namespace magcal::replay
