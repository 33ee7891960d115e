/// @file report.cpp
/// @brief The replay's Markdown report (Tables 2 and 3, Fig. 11 statistics, rejects,
/// warnings), its JSON document (docs/interfaces.md schema) and the atomic file writer.

#include <unistd.h>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>
#include <map>
#include <string>

#include <nlohmann/json.hpp>

#include "calib/calib.hpp"
#include "core/time.hpp"
#include "replay/replay.hpp"
#include "replay/rows.hpp"

namespace magcal::replay {

namespace {

using nlohmann::json;

/// Fixed-point text with `digits` decimals.
std::string fix(int digits, double v) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.*f", digits, v);
    return buf;
}

/// σ per parameter name of a fitted set; empty when there is none.
std::map<std::string, double> sigmaByName(const SetResult& s) {
    std::map<std::string, double> out;
    if (!s.fit || !s.hasSigma) {
        return out;
    }
    for (std::size_t i = 0;
         i < s.fit->names.size() && i < static_cast<std::size_t>(s.fit->sigma.size()); ++i) {
        out[s.fit->names[i]] = s.fit->sigma(static_cast<Eigen::Index>(i));
    }
    return out;
}

/// True when the fit of `s` reports parameter `name` undetermined (lib/calib: rank-deficient,
/// condition past 1e12 or 1σ past 1e4 nT as field effect); its number is then not an estimate.
bool undeterminedIn(const SetResult& s, const std::string& name) {
    if (!s.fit) {
        return false;
    }
    for (std::size_t i = 0; i < s.fit->names.size(); ++i) {
        if (s.fit->names[i] == name) {
            return s.fit->isUndetermined(i);
        }
    }
    return false;
}

json finiteOrNull(double v) {
    return std::isfinite(v) ? json(v) : json(nullptr);
}

json metricsJson(const calib::ResidualStats& s) {
    return json{{"n", s.n},
                {"mean_abs_nT", finiteOrNull(s.mean_abs_nT)},
                {"rms_nT", finiteOrNull(s.rms_nT)},
                {"max_nT", finiteOrNull(s.max_nT)}};
}

std::array<double, 9> rowMajor(const Eigen::Matrix3d& m) {
    return {m(0, 0), m(0, 1), m(0, 2), m(1, 0), m(1, 1), m(1, 2), m(2, 0), m(2, 1), m(2, 2)};
}

const char* const AX[3] = {"x", "y", "z"};

/// One row of Table 3: its label, the σ name in FitReport::names, the value of a set.
struct ParamRow {
    std::string label;
    std::string sigmaName;
    std::function<double(const calib::CalibrationParams&)> get;
    double sign;
    int digits;
};

/// The rows of Table 3 for a model kind and the --hk columns.
std::vector<ParamRow> paramRows(calib::ModelKind kind, const std::vector<std::string>& hkNames) {
    std::vector<ParamRow> rows;
    if (kind == calib::ModelKind::DIAG) {
        for (int a = 0; a < 3; ++a) {
            rows.push_back(
                {std::string("g") + AX[a], "M" + std::to_string(a + 1) + std::to_string(a + 1),
                 [a](const calib::CalibrationParams& p) { return p.matrix(a, a); }, 1.0, 5});
        }
        for (int a = 0; a < 3; ++a) {
            rows.push_back({std::string("b") + AX[a] + " (nT)", std::string("o_") + AX[a],
                            [a](const calib::CalibrationParams& p) { return -p.offset_nT(a); }, 1.0,
                            1});
        }
    } else {
        if (kind == calib::ModelKind::SYM) {
            const int ij[6][2] = {{0, 0}, {1, 1}, {2, 2}, {0, 1}, {0, 2}, {1, 2}};
            for (const auto& e : ij) {
                const int a = e[0], b = e[1];
                const std::string n = "M" + std::to_string(a + 1) + std::to_string(b + 1);
                rows.push_back(
                    {n, n, [a, b](const calib::CalibrationParams& p) { return p.matrix(a, b); },
                     1.0, 5});
            }
        }
        for (int a = 0; a < 3; ++a) {
            rows.push_back({std::string("o") + AX[a] + " (nT)", std::string("o_") + AX[a],
                            [a](const calib::CalibrationParams& p) { return p.offset_nT(a); }, 1.0,
                            1});
        }
    }
    for (std::size_t k = 0; k < hkNames.size(); ++k) {
        for (int a = 0; a < 3; ++a) {
            rows.push_back({"c[" + hkNames[k] + "]" + AX[a] + " (nT/unit)",
                            "c" + std::to_string(k) + "_" + AX[a],
                            [k, a](const calib::CalibrationParams& p) {
                                return k < p.hkCount
                                           ? p.hk_nT_per_unit(a, static_cast<Eigen::Index>(k))
                                           : 0.0;
                            },
                            1.0, 2});
        }
    }
    return rows;
}

/// Header line and the test error per set (paper Table 2) with the floors.
void tableTwo(const ReplayResult& r, std::string& o) {
    auto line = [&](const std::string& s) { o += s + "\n"; };
    line("# magcal replay: " + r.options.file.string());
    line("");
    std::string models;
    for (const auto& m : r.modelNames) {
        models += (models.empty() ? "" : ", ") + m;
    }
    line("Rows read: " + std::to_string(r.rows) + ", accepted: " + std::to_string(r.accepted) +
         ", split " + r.options.split + " (train " + std::to_string(r.train().size()) + ", val " +
         std::to_string(r.val().size()) + ", test " + std::to_string(r.test().size()) +
         "). Model: " + r.options.model + ". Reference: " + models + ".");
    line("");

    const SetResult* base = nullptr;
    for (const auto& s : r.sets) {
        if (s.name == r.baseline) {
            base = &s;
        }
    }
    line("## Test error per set (paper Table 2)");
    line("");
    line("| set | n | average error (nT) | RMS (nT) | max (nT) | vs " + r.baseline + " |");
    line("|---|---:|---:|---:|---:|---:|");
    for (const auto& s : r.sets) {
        if (!s.error.empty()) {
            continue;
        }
        std::string change = "";
        if (base != nullptr && &s != base && base->test.mean_abs_nT > 0.0) {
            change = (s.test.mean_abs_nT >= base->test.mean_abs_nT ? "+" : "") +
                     fix(1, 100.0 * (s.test.mean_abs_nT / base->test.mean_abs_nT - 1.0)) + " %";
        }
        line("| " + s.name + " | " + std::to_string(s.test.n) + " | " + fix(1, s.test.mean_abs_nT) +
             " | " + fix(1, s.test.rms_nT) + " | " + fix(1, s.test.max_nT) + " | " + change + " |");
    }
    line("| floor sqrt(σ_s² + σ_ref²) | | " + fix(1, r.floor_nT * std::sqrt(2.0 / M_PI)) + " | " +
         fix(1, r.floor_nT) + " | | |");
    if (r.floorEmpirical_nT > 0.0) {
        line("| empirical floor (simulated truth) | | " +
             fix(1, r.floorEmpirical_nT * std::sqrt(2.0 / M_PI)) + " | " +
             fix(1, r.floorEmpirical_nT) + " | | |");
    }
    line("");
    if (r.floorEmpirical_nT > 0.0) {
        line("Empirical floor from " + r.truthFile + " (" + std::to_string(r.truthSamples) +
             " samples): RMS(|B_true| − |B_ref|) = " + fix(1, r.truthRefErrorRms_nT) +
             " nT, sensor noise and quantisation " + fix(1, r.truthSensor_nT) +
             " nT. The nominal floor below uses the model's global error figure instead.");
        line("");
    }
    line("Floor: σ_s = " + fix(1, r.sensorSigma_nT) +
         " nT (sensor), σ_ref = " + fix(1, r.refSigmaRms_nT) +
         " nT (reference-model RMS); the average-error floor is the Gaussian mean |error| "
         "(RMS·√(2/π)).");
    line("");
}

/// Which path produced the set the screen calibrated with, and what the 25 % rule against the
/// start set alone would have rejected (coldstart.hpp).
void startSection(const ReplayResult& r, std::string& o) {
    auto line = [&](const std::string& s) { o += s + "\n"; };
    const StartReport& st = r.start;
    line("## Start set");
    line("");
    const std::string against = "the 25 % rule against the " + st.startSet + " set rejects " +
                                std::to_string(st.rejectedByStartSet) + " of " +
                                std::to_string(st.rows) + " rows that passed the physical checks";
    if (st.path == calib::StartPath::BOOTSTRAP) {
        line("Path: **bootstrap**. The " + st.startSet +
             " set does not explain the data: " + against +
             " (more than half). The start-free bootstrap on " + std::to_string(st.bootstrapRows) +
             " of them (closed form, then " + std::to_string(st.first.robustIterations) +
             " robust refit(s) keeping " + std::to_string(st.first.robustKept) +
             " rows, robust σ " + fix(1, st.first.robustSigma_nT) +
             " nT) gave the first set `bootstrap`; the 25 % "
             "rule against it rejects " +
             std::to_string(st.rejectedByScreenSet) + ".");
    } else {
        line("Path: **start-set**. The " + st.startSet + " set explains the data: " + against +
             ".");
    }
    line("");
}

/// Parameters with 1σ (paper Table 3).
void tableThree(const ReplayResult& r, std::string& o) {
    auto line = [&](const std::string& s) { o += s + "\n"; };
    const calib::ModelKind kind = r.sets.empty() ? calib::ModelKind::DIAG : [&] {
        for (const auto& s : r.sets) {
            if (s.origin == "fit") {
                return s.model.kind;
            }
        }
        return r.options.model == "sym"    ? calib::ModelKind::SYM
               : r.options.model == "bias" ? calib::ModelKind::BIAS
                                           : calib::ModelKind::DIAG;
    }();
    line("## Parameters with 1σ (paper Table 3)");
    line("");
    std::string head = "| parameter |";
    std::string rule = "|---|";
    for (const auto& s : r.sets) {
        if (s.error.empty()) {
            head += " " + s.name + " |";
            rule += "---:|";
        }
    }
    line(head);
    line(rule);
    const std::vector<ParamRow> rows = paramRows(kind, r.hkNames);
    for (const auto& pr : rows) {
        std::string l = "| " + pr.label + " |";
        for (const auto& s : r.sets) {
            if (!s.error.empty()) {
                continue;
            }
            if (kind == calib::ModelKind::DIAG && !isDiagonal(s.params.matrix)) {
                l += " (not diagonal) |";
                continue;
            }
            const auto sig = sigmaByName(s);
            std::string cell = fix(pr.digits, pr.sign * pr.get(s.params));
            auto it = sig.find(pr.sigmaName);
            if (undeterminedIn(s, pr.sigmaName)) {
                cell = "undetermined";  // the value and its σ carry no information
            } else if (it != sig.end()) {
                cell += " ± " + fix(pr.digits, it->second);
            }
            l += " " + cell + " |";
        }
        line(l);
    }
    line("");
    line(
        "Paper form B_C = g∘(B_M + b); matrix form B_C = M·(B_M − o); b = −o. 1σ = sqrt of the "
        "covariance diagonal (inverse Fisher information × reduced χ²), fitted sets only, inflated "
        "by "
        "sqrt(τ), τ the autocorrelation time of the training residuals (correlated reference "
        "error; `--white-sigma` turns it off).");
    line("");
}

/// Angular change between sets (paper Fig. 11).
void angleTable(const ReplayResult& r, std::string& o) {
    auto line = [&](const std::string& s) { o += s + "\n"; };
    line("## Angular change between sets (paper Fig. 11)");
    line("");
    line("| sets | n | mean (deg) | max (deg) | std (deg) |");
    line("|---|---:|---:|---:|---:|");
    for (const auto& a : r.angles) {
        line("| " + a.a + " vs " + a.b + " | " + std::to_string(a.n) + " | " + fix(3, a.mean_deg) +
             " | " + fix(3, a.max_deg) + " | " + fix(3, a.std_deg) + " |");
    }
    line("");
}

/// Rejected samples by reason.
void rejectTable(const ReplayResult& r, std::string& o) {
    auto line = [&](const std::string& s) { o += s + "\n"; };
    line("## Rejected samples by reason");
    line("");
    line("| reason | count |");
    line("|---|---:|");
    for (std::size_t i = 1; i < r.rejects.size(); ++i) {
        if (r.rejects[i] > 0) {
            line(std::string("| ") + calib::toString(static_cast<calib::RejectReason>(i)) + " | " +
                 std::to_string(r.rejects[i]) + " |");
        }
    }
    if (r.skippedRows > 0) {
        line("| MALFORMED_ROW | " + std::to_string(r.skippedRows) + " |");
    }
    if (r.residualOutliers > 0) {
        line(
            "| RESIDUAL_OUTLIER (second pass after a first NLLS fit: deviation from the median "
            "residual > " +
            fix(1, r.residualLimit_nT) + " nT, or k·σ_r) | " + std::to_string(r.residualOutliers) +
            " |");
    }
    line("| (accepted) | " + std::to_string(r.accepted) + " |");
    line("");
}

/// Fit outcomes.
void fitTable(const ReplayResult& r, std::string& o) {
    auto line = [&](const std::string& s) { o += s + "\n"; };
    line("## Fits");
    line("");
    line("| set | iterations | converged | reason | condition number |");
    line("|---|---:|---|---|---:|");
    for (const auto& s : r.sets) {
        if (!s.error.empty()) {
            line("| " + s.name + " | | FAILED | " + s.error + " | |");
        } else if (s.fit) {
            line("| " + s.name + " | " + std::to_string(s.fit->iterations) + " | " +
                 (s.fit->converged ? "yes" : "no") + " | " + s.fit->reason + "; σ × " +
                 fix(2, s.sigmaInflation) + " | " +
                 [&] {
                     char b[32];
                     std::snprintf(b, sizeof b, "%.3g", s.observability.conditionNumber);
                     return std::string(b);
                 }() +
                 " |");
        }
    }
    line("");
}

/// A time as the ground engineer reads it: "2026-09-01 12:34:56 UTC" (the raw number if the
/// time cannot be formatted).
std::string utcText(double t_unix_s) {
    auto iso = time::formatIso8601(t_unix_s, 0);
    if (!iso) {
        return fix(3, t_unix_s) + " s (unix)";
    }
    std::string s = *iso;
    if (s.size() > 10 && s[10] == 'T') {
        s[10] = ' ';
    }
    if (!s.empty() && s.back() == 'Z') {
        s.pop_back();
    }
    return s + " UTC";
}

/// --segments: where the best-fitting calibration changes, and each segment's fit.
void segmentTable(const ReplayResult& r, std::string& o) {
    if (!r.options.segments) {
        return;
    }
    auto line = [&](const std::string& s) { o += s + "\n"; };
    line("## Segments");
    line("");
    if (!r.segmentation) {
        line("Segmentation failed: " + r.segmentsError);
        line("");
        return;
    }
    const calib::Segmentation& sg = *r.segmentation;
    if (sg.changes.empty()) {
        line("No change of the calibration found: one segment fits the whole recording.");
    }
    for (const auto& c : sg.changes) {
        line("- The calibration moved on " + utcText(c.t_unix_s) + " (accepted row " +
             std::to_string(c.index) + "; likelihood gain " + fix(1, c.gain) +
             " against a penalty of " + fix(1, c.penalty) + ").");
    }
    line("");
    line("| segment | from | to | rows | σ × | parameters ± 1σ |");
    line("|---|---|---|---:|---:|---|");
    for (std::size_t i = 0; i < sg.segments.size(); ++i) {
        const calib::Segment& s = sg.segments[i];
        std::string params;
        for (std::size_t k = 0; k < s.fit.names.size(); ++k) {
            const auto j = static_cast<Eigen::Index>(k);
            if (j >= s.fit.values.size()) {
                break;
            }
            char b[96];
            std::snprintf(b, sizeof b, "%s%s = %.6g ± %.3g", k == 0 ? "" : ", ",
                          s.fit.names[k].c_str(), s.fit.values(j),
                          j < s.fit.sigma.size() ? s.fit.sigma(j) : std::nan(""));
            params += b;
        }
        line("| " + std::to_string(i + 1) + " | " + utcText(s.tBegin_unix_s) + " | " +
             utcText(s.tEnd_unix_s) + " | " + std::to_string(s.end - s.begin) + " | " +
             fix(2, std::sqrt(s.correlationInflation)) + " | " + params + " |");
    }
    line("");
}

/// Observability and data warnings, and the skipped rows.
void warningList(const ReplayResult& r, std::string& o) {
    auto line = [&](const std::string& s) { o += s + "\n"; };
    line("## Observability and data warnings");
    line("");
    if (r.warnings.empty()) {
        line("None.");
    }
    for (const auto& w : r.warnings) {
        line("- " + w);
    }
    for (std::size_t i = 0; i < r.skippedMessages.size(); ++i) {
        line("- skipped: " + r.skippedMessages[i]);
    }
}

/// The cold-start decision: the path, the rows checked, what the 25 % rule against the start
/// set alone rejects and what it rejects against the set the screen used.
json startJson(const ReplayResult& r) {
    const StartReport& st = r.start;
    json j{{"path", calib::toString(st.path)},
           {"start_set", st.startSet},
           {"rows_checked", st.rows},
           {"rejected_by_start_set", st.rejectedByStartSet},
           {"rejected_by_screen_set", st.rejectedByScreenSet}};
    if (st.path == calib::StartPath::BOOTSTRAP) {
        auto setJson = [](const calib::CalibrationParams& p) {
            return json{{"matrix", rowMajor(p.matrix)},
                        {"offset_nT", {p.offset_nT.x(), p.offset_nT.y(), p.offset_nT.z()}}};
        };
        j["bootstrap"] = json{{"rows", st.bootstrapRows},
                              {"robust_iterations", st.first.robustIterations},
                              {"robust_kept", st.first.robustKept},
                              {"robust_sigma_nT", finiteOrNull(st.first.robustSigma_nT)},
                              {"closed_form", setJson(st.first.closedForm)},
                              {"first_set", setJson(st.first.params)},
                              {"held_parameters", st.heldParameters},
                              {"warnings", st.first.warnings}};
    }
    return j;
}

}  // namespace

std::string jsonReport(const ReplayResult& r) {
    json doc;
    std::vector<std::string> used;
    {
        std::vector<bool> seen(r.modelNames.size(), false);
        for (const auto& row : r.data) {
            if (row.ref_nT > 0.0 && row.model < seen.size()) {
                seen[row.model] = true;
            }
        }
        for (std::size_t i = 0; i < seen.size(); ++i) {
            if (seen[i]) {
                used.push_back(r.modelNames[i]);
            }
        }
    }
    doc["input"] = json{
        {"file", r.options.file.string()}, {"rows", r.rows},
        {"accepted", r.accepted},          {"model_epochs", used},
        {"skipped_rows", r.skippedRows},   {"uncalibrated", r.options.uncalibrate.has_value()}};
    json rej = json::object();
    for (std::size_t i = 1; i < r.rejects.size(); ++i) {
        rej[calib::toString(static_cast<calib::RejectReason>(i))] = r.rejects[i];
    }
    rej["MALFORMED_ROW"] = r.skippedRows;
    rej["RESIDUAL_OUTLIER"] = r.residualOutliers;
    doc["rejects"] = rej;
    doc["split"] = json{{"kind", r.splitKind},
                        {"train", r.train().size()},
                        {"val", r.val().size()},
                        {"test", r.test().size()},
                        {"spec", r.options.split}};
    doc["floor_nT"] = r.floor_nT;
    if (r.floorEmpirical_nT > 0.0) {
        doc["floor_empirical_nT"] = r.floorEmpirical_nT;
        doc["truth"] = json{{"file", r.truthFile},
                            {"samples", r.truthSamples},
                            {"ref_error_rms_nT", r.truthRefErrorRms_nT},
                            {"sensor_nT", r.truthSensor_nT}};
    }
    doc["sensor_sigma_nT"] = r.sensorSigma_nT;
    doc["ref_sigma_nT"] = r.refSigmaRms_nT;
    json sets = json::array();
    json failed = json::array();
    for (const auto& s : r.sets) {
        if (!s.error.empty()) {
            failed.push_back(json{{"name", s.name}, {"reason", s.error}});
            continue;
        }
        json j;
        j["name"] = s.name;
        j["origin"] = s.origin;
        j["model"] = calib::toString(s.model.kind);
        json params;
        params["matrix"] = rowMajor(s.params.matrix);
        params["offset_nT"] = {s.params.offset_nT.x(), s.params.offset_nT.y(),
                               s.params.offset_nT.z()};
        if (s.model.kind == calib::ModelKind::DIAG && isDiagonal(s.params.matrix)) {
            auto pf = calib::toPaper(s.params);
            if (pf) {
                params["paper"] =
                    json{{"g", {pf->g.x(), pf->g.y(), pf->g.z()}},
                         {"b_nT", {pf->b_nT.x(), pf->b_nT.y(), pf->b_nT.z()}},
                         {"b_nn_nT", {pf->b_nn_nT.x(), pf->b_nn_nT.y(), pf->b_nn_nT.z()}}};
            }
        }
        if (!r.hkNames.empty()) {
            json hk = json::object();
            for (std::size_t k = 0; k < r.hkNames.size(); ++k) {
                const bool has = k < s.params.hkCount;
                const auto c = s.params.hk_nT_per_unit.col(static_cast<Eigen::Index>(k));
                hk[r.hkNames[k]] = has ? json{c.x(), c.y(), c.z()} : json{0.0, 0.0, 0.0};
            }
            params["hk_nT_per_unit"] = hk;
        }
        j["params"] = params;
        const auto sig = sigmaByName(s);
        if (sig.empty()) {
            j["sigma"] = nullptr;
        } else {
            auto get = [&](const std::string& n) {
                auto it = sig.find(n);
                return it == sig.end() ? 0.0 : it->second;
            };
            std::array<double, 9> m{};
            for (int a = 0; a < 3; ++a) {
                for (int b = 0; b < 3; ++b) {
                    const int lo = std::min(a, b) + 1;
                    const int hi = std::max(a, b) + 1;
                    m[static_cast<std::size_t>(3 * a + b)] =
                        get("M" + std::to_string(lo) + std::to_string(hi));
                }
            }
            json sj;
            sj["matrix"] = m;
            sj["offset_nT"] = {get("o_x"), get("o_y"), get("o_z")};
            if (!r.hkNames.empty()) {
                json hk = json::object();
                for (std::size_t k = 0; k < r.hkNames.size(); ++k) {
                    const std::string p = "c" + std::to_string(k) + "_";
                    hk[r.hkNames[k]] = {get(p + "x"), get(p + "y"), get(p + "z")};
                }
                sj["hk_nT_per_unit"] = hk;
            }
            sj["inflation"] = s.sigmaInflation;
            j["sigma"] = sj;
        }
        json weak = json::array();
        for (const auto& w : s.observability.weak) {
            weak.push_back(
                json{{"sigma_nT", finiteOrNull(w.sigma_nT)}, {"description", w.description}});
        }
        j["observability"] =
            json{{"condition_number", finiteOrNull(s.observability.conditionNumber)},
                 {"weak_directions", weak},
                 {"weak_parameters", s.observability.weakParameters}};
        j["observability"]["undetermined_parameters"] =
            s.fit ? s.fit->observability.undeterminedParameters : std::vector<std::string>{};
        j["metrics"] = json{{"train", metricsJson(s.train)},
                            {"val", metricsJson(s.val)},
                            {"test", metricsJson(s.test)}};
        if (s.fit) {
            j["fit"] = json{{"iterations", s.fit->iterations},
                            {"converged", s.fit->converged},
                            {"reason", s.fit->reason}};
        } else {
            j["fit"] = json{{"iterations", 0},
                            {"converged", true},
                            {"reason", "fixed set (" + s.origin + "), not fitted"}};
        }
        sets.push_back(j);
    }
    doc["sets"] = sets;
    if (!failed.empty()) {
        doc["failed"] = failed;
    }
    json ang = json::object();
    for (const auto& a : r.angles) {
        ang[a.a + " vs " + a.b] = json{{"mean", finiteOrNull(a.mean_deg)},
                                       {"max", finiteOrNull(a.max_deg)},
                                       {"std", finiteOrNull(a.std_deg)},
                                       {"n", a.n}};
    }
    doc["angles_deg"] = ang;
    doc["start"] = startJson(r);
    doc["warnings"] = r.warnings;
    if (r.segmentation) {  // --segments only
        json segs = json::array();
        for (const auto& s : r.segmentation->segments) {
            json values = json::object();
            json sigma = json::object();
            for (std::size_t k = 0; k < s.fit.names.size(); ++k) {
                const auto j = static_cast<Eigen::Index>(k);
                values[s.fit.names[k]] =
                    j < s.fit.values.size() ? finiteOrNull(s.fit.values(j)) : json(nullptr);
                sigma[s.fit.names[k]] =
                    j < s.fit.sigma.size() ? finiteOrNull(s.fit.sigma(j)) : json(nullptr);
            }
            segs.push_back(json{{"t_begin_unix_s", s.tBegin_unix_s},
                                {"t_end_unix_s", s.tEnd_unix_s},
                                {"rows", s.end - s.begin},
                                {"correlation_inflation", s.correlationInflation},
                                {"values", values},
                                {"sigma", sigma}});
        }
        json changes = json::array();
        for (const auto& c : r.segmentation->changes) {
            changes.push_back(json{{"t_unix_s", c.t_unix_s},
                                   {"t_utc", utcText(c.t_unix_s)},
                                   {"gain", c.gain},
                                   {"penalty", c.penalty}});
        }
        doc["segments"] = json{{"segments", segs}, {"changes", changes}};
    }
    return doc.dump(2) + "\n";
}

std::string markdownReport(const ReplayResult& r) {
    std::string o;
    tableTwo(r, o);
    startSection(r, o);
    tableThree(r, o);
    angleTable(r, o);
    rejectTable(r, o);
    fitTable(r, o);
    segmentTable(r, o);
    warningList(r, o);
    return o;
}

Result<void> writeFileAtomic(const std::filesystem::path& path, const std::string& text) {
    const std::string tmp = path.string() + ".tmp." + std::to_string(::getpid());
    std::FILE* f = std::fopen(tmp.c_str(), "wb");
    if (f == nullptr) {
        return fail(ErrorCode::IO_ERROR, tmp + ": cannot create: " + std::strerror(errno));
    }
    const bool ok = std::fwrite(text.data(), 1, text.size(), f) == text.size() &&
                    std::fflush(f) == 0 && ::fsync(fileno(f)) == 0;
    const int saved = errno;
    if (std::fclose(f) != 0 || !ok) {
        std::remove(tmp.c_str());
        return fail(ErrorCode::IO_ERROR, tmp + ": write failed: " + std::strerror(saved));
    }
    if (std::rename(tmp.c_str(), path.c_str()) != 0) {
        const int e = errno;
        std::remove(tmp.c_str());
        return fail(ErrorCode::IO_ERROR,
                    "cannot rename " + tmp + " to " + path.string() + ": " + std::strerror(e));
    }
    return {};
}

}  // namespace magcal::replay
