/// @file cmd_replay.cpp
/// @brief `magcal replay`: the paper's ground workflow on a telemetry CSV (interfaces.md).
/// The work is in tools/replay (library magcal_replay); this file maps flags to options.

#include <unistd.h>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>

#include "command_registry.hpp"
#include "core/number_text.hpp"
#include "replay/replay.hpp"

namespace magcal::cli {

namespace {

struct ReplayFlags {
    replay::ReplayOptions opts;
    std::string file;
    std::string json;
    std::string plots;
    std::string hk;
    std::vector<std::string> modelDirs;
    bool noPayloadFilter{false};
    bool noProgress{false};
    bool whiteSigma{false};
    bool noResidualScreen{false};
    std::string truth;
};

/// A lower bound on a number option whose message names the value and the bound (CLI11's
/// NonNegativeNumber prints DBL_MAX as the upper end of a range).
CLI::Validator atLeast(double bound, bool allowEqual) {
    const std::string rule = std::string(allowEqual ? ">= " : "> ") + magcal::numberText(bound);
    return CLI::Validator(
        [bound, allowEqual, rule](std::string& text) -> std::string {
            double v = 0.0;
            const auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
            if (ec != std::errc() || ptr != text.data() + text.size() || !std::isfinite(v)) {
                return "'" + text + "' is not a finite number";
            }
            if (v < bound || (!allowEqual && v == bound)) {
                return "'" + text + "' must be " + rule;
            }
            return {};
        },
        "NUMBER " + rule);
}

void setupReplay(CLI::App& sub, ExitCode& exitCode) {
    auto f = std::make_shared<ReplayFlags>();
    auto& o = f->opts;
    sub.add_option("FILE", f->file, "telemetry CSV (as magcal simulate writes it)")->required();
    sub.add_option("--mag-unit", o.magUnit, "unit of mag_x,mag_y,mag_z: nT|uT|mG|G|T")
        ->default_val("nT");
    sub.add_option("--uncalibrate", o.uncalibrate,
                   "SET the downlink was calibrated onboard with (g=..;b=.. or M=..;o=..): "
                   "undone first, and compared as set 'existing'");
    sub.add_option("--split", o.split,
                   "date:YYYY-MM-DD[,val=F] | random:TRAIN,VAL,TEST[,seed=N] | "
                   "orbit:TRAIN,VAL,TEST (fractions, or whole-orbit counts)")
        ->default_val("random:0.7,0.1,0.2,seed=1");
    sub.add_option("--methods", o.methods,
                   "default,sgd-b25s0,sgd-b1sb,sgd,sgd-pre,nlls,twostep,rls,ekf or all")
        ->default_val("sgd-b25s0,sgd-b1sb,nlls");
    sub.add_option("--model", o.model, "bias|diag|sym")->default_val("diag");
    sub.add_option("--hk", f->hk, "housekeeping regressor columns COL,COL,... (+hk model)");
    sub.add_option("--compare", o.compare, "NAME=SET to compare (repeatable)");
    sub.add_flag("--no-payload-filter", f->noPayloadFilter,
                 "keep samples with payload current on (the paper drops them)");
    sub.add_option("--json", f->json, "write the JSON report (interfaces.md schema) here");
    sub.add_option("--plots", f->plots, "write PNG plots (gnuplot) into this directory");
    sub.add_flag("--strict", o.strict, "a malformed row is fatal (exit 1) instead of skipped");
    sub.add_option("--field-model", o.fieldModel, "reference model: auto (by date) or a name")
        ->default_val("auto");
    sub.add_option("--model-dir", f->modelDirs, "extra directory searched for model files");
    // The library takes a negative --ref-sigma as "the model's figure"; on the command line a
    // negative value is a mistake, so it is refused here rather than silently replaced.
    sub.add_option("--sensor-sigma", o.sensorSigma_nT, "sensor noise 1 sigma per axis [nT], > 0")
        ->default_val(15.0)
        ->check(atLeast(0.0, false));
    sub.add_option("--ref-sigma", o.refSigma_nT,
                   "reference-field 1 sigma [nT], >= 0; default: the model's error figure")
        ->check(atLeast(0.0, true));
    sub.add_option("--outlier-k", o.outlierK, "robust outlier threshold in sigmas, >= 0 (0 = off)")
        ->default_val(5.0)
        ->check(atLeast(0.0, true));
    sub.add_option("--threads", o.threads, "threads for the reference and the fits, 1..64")
        ->default_val(2)
        ->check(CLI::Range(1U, 64U));
    sub.add_option("--seed", o.seed, "seed of the SGD shuffling")->default_val(1);
    sub.add_flag("--white-sigma", f->whiteSigma,
                 "report the white-noise 1 sigma (no inflation for correlated residuals)");
    sub.add_flag("--no-residual-screen", f->noResidualScreen,
                 "skip the second screening pass (k robust sigmas of the residuals of a first "
                 "NLLS fit)");
    sub.add_option("--truth", f->truth,
                   "truth JSON of magcal simulate: also report the empirical floor from the "
                   "simulated field (default: STEM.truth.json next to FILE, if present)");
    sub.add_flag("--segments", f->opts.segments,
                 "also find where the best-fitting calibration changes along the recording "
                 "(every accepted row, in time order) and fit each segment: the report says "
                 "when the calibration moved");
    sub.add_flag("--no-progress", f->noProgress, "no progress on stderr even on a terminal");
    sub.callback([f, &exitCode] {
        replay::ReplayOptions opts = f->opts;
        opts.file = f->file;
        opts.json = f->json;
        opts.plots = f->plots;
        opts.payloadFilter = !f->noPayloadFilter;
        opts.correlatedSigma = !f->whiteSigma;
        opts.residualScreen = !f->noResidualScreen;
        opts.truth = f->truth;
        opts.modelDirs.assign(f->modelDirs.begin(), f->modelDirs.end());
        opts.hk.clear();
        std::size_t start = 0;
        while (!f->hk.empty() && start <= f->hk.size()) {
            const std::size_t c = f->hk.find(',', start);
            const std::string part =
                f->hk.substr(start, c == std::string::npos ? std::string::npos : c - start);
            if (!part.empty()) {
                opts.hk.push_back(part);
            }
            if (c == std::string::npos) {
                break;
            }
            start = c + 1;
        }
        opts.progress = !f->noProgress && ::isatty(STDERR_FILENO) != 0;
        exitCode = replay::runReplay(opts, stdout, stderr);
    });
}

const bool registered = registerCommand(
    {"replay", "The paper's ground workflow on telemetry: fit, compare, report, plot",
     &setupReplay});

}  // namespace

}  // namespace magcal::cli
