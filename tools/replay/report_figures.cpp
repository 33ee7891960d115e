/// @file report_figures.cpp
/// @brief The sets compared and their figures (see report.hpp).

#include <algorithm>
#include <cstdio>

#include "calib/calib.hpp"
#include "replay/report.hpp"
#include "replay/rows.hpp"

namespace magcal::replay {

void addFixedSets(ReplayResult& res, const std::optional<calib::CalibrationParams>& existing,
                  const std::vector<std::pair<std::string, calib::CalibrationParams>>& compares) {
    auto addFixed = [&](const std::string& name, const std::string& origin,
                        const calib::CalibrationParams& p) {
        SetResult sr;
        sr.name = name;
        sr.origin = origin;
        sr.params = p;
        sr.model = calib::ModelSpec{
            isDiagonal(p.matrix) ? calib::ModelKind::DIAG : calib::ModelKind::SYM, 0};
        res.sets.push_back(std::move(sr));
    };
    addFixed("default", "default", calib::CalibrationParams{});
    if (existing) {
        addFixed("existing", "existing", *existing);
    }
    for (const auto& [name, p] : compares) {
        addFixed(name, "compare", p);
    }
}

void computeFigures(ReplayResult& res, calib::ModelKind kind) {
    const ObservationRows trainRows = res.train(), valRows = res.val(), testRows = res.test();
    double meanField = 0.0;
    for (std::size_t i = 0; i < res.trainCount; ++i) {
        meanField += res.data[res.trainValRows[i]].ref_nT;
    }
    meanField /= static_cast<double>(res.trainCount);
    for (auto& sr : res.sets) {
        if (!sr.error.empty()) {
            continue;
        }
        if (sr.fit) {
            // A fit's report already holds calib::magnitudeError's figures (the same
            // residualStats of the same params over the same sets): no second pass.
            sr.train = sr.fit->train;
            sr.val = sr.fit->val;
            sr.test = sr.fit->test;
            sr.observability = sr.fit->observability;
        } else {
            sr.val = statsOf(valRows, sr.params);
            sr.test = statsOf(testRows, sr.params);
            // The Fisher matrix Σ JᵀJ/σ² is NLLS's normal matrix with unit weights; its
            // fixed-size accumulation is several times cheaper than fisherInformation's
            // generic one (same sums, tests/unit/replay/nlls_fast_path_test.cpp), and the same
            // pass gives the training figures.
            const calib::ModelSpec ospec{kind, 0};
            const Eigen::MatrixXd fisher =
                calib::normalEquations(trainRows, ospec, sr.params, calib::ResidualForm::MAGNITUDE,
                                       0.0, &sr.train)
                    .a;
            sr.observability = calib::observability(fisher, ospec, meanField);
        }
        if (sr.origin == "fit") {
            for (const auto& w : sr.observability.weak) {
                char buf[96];
                std::snprintf(buf, sizeof buf,
                              "%s: weak direction, 1 sigma %.3g nT: ", sr.name.c_str(), w.sigma_nT);
                res.warnings.push_back(buf + w.description);
            }
            if (sr.fit && !sr.fit->converged) {
                res.warnings.push_back(sr.name + ": did not converge: " + sr.fit->reason);
            }
        }
    }
}

void computeAngles(ReplayResult& res) {
    res.baseline = res.options.uncalibrate ? "existing" : "default";
    const SetResult* base = nullptr;
    for (const auto& sr : res.sets) {
        if (sr.name == res.baseline) {
            base = &sr;
        }
    }
    const ObservationRows testRows = res.test();
    const ObservationRows angleData = testRows.empty() ? res.train() : testRows;
    for (const auto& sr : res.sets) {
        if (&sr == base || !sr.error.empty() || base == nullptr) {
            continue;
        }
        const auto st = anglesOf(angleData, base->params, sr.params);
        res.angles.push_back(
            AnglePair{base->name, sr.name, st.mean_deg, st.max_deg, st.std_deg, st.n});
    }
}

Result<void> finishReport(ReplayResult& res) {
    if (const auto truth = truthFileFor(res.options); !truth.empty()) {
        if (auto t = applyTruth(res, truth); !t) {
            return tl::unexpected(t.error());
        }
    }
    if (res.skippedRows > 0) {
        res.warnings.push_back(std::to_string(res.skippedRows) +
                               " malformed rows skipped (use --strict to make them fatal)");
    }
    return {};
}

}  // namespace magcal::replay
