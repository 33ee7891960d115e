/// @file replay.cpp
/// @brief `runReplay`: the whole command around the pipeline (outputs, progress, exit codes).

#include <unistd.h>
#include <chrono>
#include <cstdio>

#include "replay/replay.hpp"

namespace magcal::replay {

int runReplay(const ReplayOptions& opts, std::FILE* out, std::FILE* err) {
    using Clock = std::chrono::steady_clock;
    if (auto c = checkOptions(opts); !c) {
        std::fprintf(err, "magcal replay: %s\n", c.error().message.c_str());
        return 2;
    }
    const auto start = Clock::now();
    auto last = start - std::chrono::seconds(1);  // the first call prints at once
    Progress progress;
    if (opts.progress) {
        progress = [&](const char* stage, std::uint64_t done, std::uint64_t total) {
            const auto now = Clock::now();
            if (now - last < std::chrono::milliseconds(250)) {
                return;
            }
            last = now;
            const double el = std::chrono::duration<double>(now - start).count();
            const double rate = el > 0.0 ? static_cast<double>(done) / el : 0.0;
            if (total > 0 && rate > 0.0) {
                std::fprintf(err, "\r%s: %llu/%llu rows, %.0f rows/s, ETA %.0f s   ", stage,
                             static_cast<unsigned long long>(done),
                             static_cast<unsigned long long>(total), rate,
                             static_cast<double>(total - std::min(done, total)) / rate);
            } else {
                std::fprintf(err, "\r%s: %llu rows, %.0f rows/s   ", stage,
                             static_cast<unsigned long long>(done), rate);
            }
            std::fflush(err);
        };
    }
    auto res = runPipeline(opts, progress);
    if (opts.progress) {
        std::fprintf(err, "\r%60s\r", "");
    }
    if (!res) {
        std::fprintf(err, "magcal replay: %s\n", res.error().message.c_str());
        return 1;
    }
    for (const auto& m : res->skippedMessages) {
        std::fprintf(err, "magcal replay: skipped %s\n", m.c_str());
    }
    if (res->skippedRows > res->skippedMessages.size()) {
        std::fprintf(err, "magcal replay: %llu malformed rows skipped in all\n",
                     static_cast<unsigned long long>(res->skippedRows));
    }
    // Files first, so that a failure to write them is reported before the tables.
    if (!opts.json.empty()) {
        if (auto w = writeFileAtomic(opts.json, jsonReport(*res)); !w) {
            std::fprintf(err, "magcal replay: %s\n", w.error().message.c_str());
            return 1;
        }
    }
    if (!opts.plots.empty()) {
        auto p = writePlots(*res, opts.plots);
        if (!p) {
            std::fprintf(err, "magcal replay: plots: %s\n", p.error().message.c_str());
            return 1;
        }
    }
    const std::string md = markdownReport(*res);
    std::fwrite(md.data(), 1, md.size(), out);
    std::fflush(out);
    if (opts.progress) {
        std::fprintf(err,
                     "magcal replay: read %.2f s, reference %.2f s (%u threads), fits %.2f s\n",
                     res->readSeconds, res->referenceSeconds, opts.threads, res->fitSeconds);
    }
    return 0;
}

}  // namespace magcal::replay
