/// @file pipeline.cpp
/// @brief `runPipeline`: the replay's steps in order, each in its own unit — options (options.cpp),
/// ingest (read, uncalibrate, reference, screen: ingest.cpp), split (split.cpp), the second
/// screening pass and the fits (fit.cpp), the compared sets and their figures (report_figures.cpp).
/// The Markdown and JSON text is report.cpp's.

#include <algorithm>
#include <chrono>
#include <string>
#include <vector>

#include "calib/calib.hpp"
#include "replay/coldstart.hpp"
#include "replay/fit.hpp"
#include "replay/ingest.hpp"
#include "replay/options.hpp"
#include "replay/replay.hpp"
#include "replay/report.hpp"
#include "replay/split.hpp"

namespace magcal::replay {

Result<ReplayResult> runPipeline(const ReplayOptions& opts, const Progress& progress) {
    ReplayResult res;
    res.options = opts;
    res.rejects.assign(calib::REJECT_REASON_COUNT, 0);

    // Options that can fail before any I/O.
    auto parsed = parseOptions(opts);
    if (!parsed) {
        return tl::unexpected(parsed.error());
    }
    const ParsedOptions& p = *parsed;

    // Read, uncalibrate, reference and screen in one streaming pass. The screen calibrates with the
    // existing set (identity without --uncalibrate).
    IngestConfig icfg;
    icfg.magUnit = p.unit;
    icfg.existing = p.existing;
    icfg.screenSet = p.existing ? *p.existing : calib::CalibrationParams{};
    icfg.keepLatitude = p.split.kind == SplitSpec::Kind::ORBIT;
    icfg.threads = p.threads;
    icfg.requireAccepted = false;  // the cold start below decides, and names the counts
    auto ingested = ingest(opts, icfg, res, progress);
    if (!ingested) {
        return tl::unexpected(ingested.error());
    }
    const calib::ModelSpec spec{p.kind, static_cast<std::uint8_t>(res.hkNames.size())};

    // Does the start set explain the data? If not, the start-free bootstrap's first set and a
    // screen against it replace the ingest's verdicts on the rows that passed the physical
    // checks (coldstart.hpp).
    if (auto c = coldStart(res, opts, spec, icfg.screenSet, p.existing.has_value(),
                           ingested->acceptedRow);
        !c) {
        return tl::unexpected(c.error());
    }

    // Split the accepted samples; the per-row latitude and the accepted list go afterwards.
    if (auto s = applySplit(p.split, spec, ingested->acceptedRow, ingested->lat, res); !s) {
        return tl::unexpected(s.error());
    }
    ingested->acceptedRow = {};
    ingested->lat = {};

    // Second screening pass with a fitted set: the running ROBUST_OUTLIER screen above calibrates
    // with the existing set, which is kilo-nT off on raw data, so its running scale is wide and
    // spikes of a few µT pass. Every method then fits the cleaned split.
    if (opts.residualScreen && opts.outlierK > 0.0) {
        if (auto r = screenResiduals(res, opts, spec); !r) {
            return tl::unexpected(r.error());
        }
    }

    addFixedSets(res, p.existing, p.compares);
    addBootstrapSet(res);

    // The fits, spread over the threads.
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<std::string> methods;
    for (const auto& m : p.methods) {
        if (m != "default") {
            methods.push_back(m);
        }
    }
    FitContext ctx;
    ctx.spec = spec;
    ctx.warm = p.existing ? &*p.existing : nullptr;
    if (ctx.warm == nullptr && !p.compares.empty()) {
        ctx.warm = &p.compares.front().second;
    }
    if (res.start.path == calib::StartPath::BOOTSTRAP) {
        ctx.warm = &res.start.first.params;  // the set the screen calibrated with
    }
    ctx.seed = opts.seed;
    ctx.recordLoss = !opts.plots.empty();
    ctx.correlatedSigma = opts.correlatedSigma;
    ctx.threads = p.threads;
    std::vector<SetResult> fitted = fitMethods(res, methods, ctx);
    res.fitSeconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    for (auto& f : fitted) {
        if (!f.error.empty()) {
            res.warnings.push_back(f.name + ": fit failed: " + f.error);
        }
        res.sets.push_back(std::move(f));
    }

    if (opts.segments) {
        // Every accepted row (train, validation and test together) in time order: the
        // segmentation is about when the calibration changed, not about held-out figures.
        std::vector<std::size_t> all(res.trainValRows);
        all.insert(all.end(), res.testRows.begin(), res.testRows.end());
        std::sort(all.begin(), all.end());
        const std::vector<calib::Observation> obs = ObservationRows(res, all).materialise();
        calib::SegmentationConfig sc;
        sc.spec = spec;
        if (auto seg = calib::segmentRecording(obs, sc); seg) {
            res.segmentation = std::move(*seg);
        } else {
            res.segmentsError = seg.error().message;
            res.warnings.push_back("--segments: " + res.segmentsError);
        }
    }

    computeFigures(res, spec.kind);
    computeAngles(res);
    if (auto f = finishReport(res); !f) {
        return tl::unexpected(f.error());
    }
    return res;
}

}  // namespace magcal::replay
