/// @file plots.cpp
/// @brief The replay's PNG plots, drawn by gnuplot run as a subprocess (no image code here):
/// magnitude against time (paper Fig. 7), error against time (Fig. 9), error histograms
/// (Figs. 4-6), the histogram of angular change (Fig. 11), SGD loss per epoch.

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>
#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "calib/calib.hpp"
#include "core/time.hpp"
#include "replay/replay.hpp"

extern char** environ;

namespace magcal::replay {

namespace {

namespace fs = std::filesystem;

/// Runs `gnuplot ARGS...` with stdout/stderr to `log`; returns the exit status (-1: no gnuplot).
int runGnuplot(const std::vector<std::string>& args, const std::string& log) {
    std::vector<char*> argv;
    std::string prog = "gnuplot";
    argv.push_back(prog.data());
    std::vector<std::string> copy = args;
    for (auto& a : copy) {
        argv.push_back(a.data());
    }
    argv.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_adddup2(&fa, 1, 2);
    posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
    pid_t pid = 0;
    const int rc = posix_spawnp(&pid, "gnuplot", &fa, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    if (rc != 0) {
        return -1;
    }
    int status = 0;
    while (::waitpid(pid, &status, 0) < 0) {
        if (errno != EINTR) {
            return -1;
        }
    }
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128;
}

std::string readSmall(const std::string& path) {
    std::string s;
    if (std::FILE* f = std::fopen(path.c_str(), "rb")) {
        char buf[4096];
        const std::size_t n = std::fread(buf, 1, sizeof buf, f);
        s.assign(buf, n);
        std::fclose(f);
    }
    return s;
}

/// Quote a string for a gnuplot script (single quotes; no escapes inside).
std::string q(const std::string& s) {
    std::string o = "'";
    for (char c : s) {
        if (c == '\'') {
            o += "''";
        } else {
            o += c;
        }
    }
    return o + "'";
}

double errorOf(const calib::CalibrationParams& p, const calib::Observation& o) {
    return calib::apply(p, o).norm() - o.refMagnitude_nT;
}

}  // namespace

Result<std::vector<fs::path>> writePlots(const ReplayResult& r, const fs::path& dir) {
    std::error_code ec;
    fs::create_directories(dir, ec);
    if (ec) {
        return fail(ErrorCode::IO_ERROR, dir.string() + ": cannot create: " + ec.message());
    }
    const fs::path work = dir / (".replay-plot." + std::to_string(::getpid()));
    fs::create_directories(work, ec);
    if (ec) {
        return fail(ErrorCode::IO_ERROR, work.string() + ": cannot create: " + ec.message());
    }
    struct Cleanup {
        fs::path p;
        ~Cleanup() {
            std::error_code e;
            fs::remove_all(p, e);
        }
    } cleanup{work};
    const std::string log = (work / "gnuplot.log").string();
    const bool cairo = runGnuplot({"-e", "set terminal pngcairo"}, log) == 0;
    const std::string term = cairo ? "set terminal pngcairo size 1100,650 enhanced font 'Sans,11'\n"
                                   : "set terminal png size 1100,650\n";

    // The sets to draw: the baseline, the best fit (lowest test mean |error|), others after.
    std::vector<const SetResult*> sets;
    const SetResult* base = nullptr;
    const SetResult* best = nullptr;
    for (const auto& s : r.sets) {
        if (!s.error.empty()) {
            continue;
        }
        if (s.name == r.baseline) {
            base = &s;
        }
        if (s.origin == "fit" && (best == nullptr || s.test.mean_abs_nT < best->test.mean_abs_nT)) {
            best = &s;
        }
        sets.push_back(&s);
    }
    const ObservationRows testView = r.testRows.empty() ? r.train() : r.test();
    const std::vector<calib::Observation> test = testView.materialise();  // plots only
    const std::span<const std::size_t> testRows = testView.rows();
    const double t0 = r.data.empty() ? 0.0 : r.data.front().t_unix_s;
    std::string t0text = "start";
    if (auto t = time::formatIso8601(t0, 0)) {
        t0text = *t;
    }
    const std::string xlabel = "time since " + t0text + " (h)";
    const std::string splitName = r.testRows.empty() ? "training" : "test";

    std::string script = term;
    script += "set grid\nset key outside right top box opaque\nset datafile separator ' '\n";
    std::vector<fs::path> outputs;
    auto png = [&](const std::string& name) {
        const fs::path out = dir / name;
        outputs.push_back(out);
        script += "set output " + q((work / name).string()) + "\n";
    };
    // Columns of fields drawn against time need the data sorted by time; test is.
    auto writeData = [&](const std::string& name, const std::string& body) -> Result<void> {
        const std::string p = (work / name).string();
        std::FILE* f = std::fopen(p.c_str(), "wb");
        if (f == nullptr) {
            return fail(ErrorCode::IO_ERROR, p + ": cannot create: " + std::strerror(errno));
        }
        const bool ok = std::fwrite(body.data(), 1, body.size(), f) == body.size();
        std::fclose(f);
        if (!ok) {
            return fail(ErrorCode::IO_ERROR, p + ": write failed");
        }
        return {};
    };

    // 1. magnitude vs time (Fig. 7): the first ~3 orbits (5 h) of accepted samples.
    {
        std::vector<const SetResult*> drawn;
        if (base != nullptr) {
            drawn.push_back(base);
        }
        if (best != nullptr && best != base) {
            drawn.push_back(best);
        }
        std::string body;
        std::size_t rows = 0;
        // accepted rows in time order: merge train/val and test row indices
        std::vector<std::size_t> idx = r.trainValRows;
        idx.insert(idx.end(), r.testRows.begin(), r.testRows.end());
        std::sort(idx.begin(), idx.end());
        const double window_s = 5.0 * 3600.0;
        const double tStart = idx.empty() ? t0 : r.data[idx.front()].t_unix_s;
        for (std::size_t i : idx) {
            const Row& row = r.data[i];
            if (row.t_unix_s - tStart > window_s) {
                break;
            }
            const calib::Observation o = makeObservation(r, i, r.sensorSigma_nT);
            char buf[64];
            std::snprintf(buf, sizeof buf, "%.6f %.2f", (row.t_unix_s - t0) / 3600.0,
                          row.ref_nT / 1000.0);
            body += buf;
            for (const auto* s : drawn) {
                std::snprintf(buf, sizeof buf, " %.3f", calib::apply(s->params, o).norm() / 1000.0);
                body += buf;
            }
            body += "\n";
            ++rows;
        }
        if (rows > 1) {
            if (auto w = writeData("mag.dat", body); !w) {
                return tl::unexpected(w.error());
            }
            png("magnitude_vs_time.png");
            script +=
                "set title 'Field magnitude: reference model and calibrated sets (first 5 h "
                "of accepted samples, like paper Fig. 7)'\n";
            script += "set xlabel " + q(xlabel) + "\nset ylabel '|B| (µT)'\n";
            script += "plot " + q((work / "mag.dat").string()) +
                      " using 1:2 with lines lw 2 lc rgb 'black' title 'reference |B_{ref}|'";
            int col = 3;
            for (const auto* s : drawn) {
                script += ", '' using 1:" + std::to_string(col++) + " with lines lw 1.3 title " +
                          q("calibrated, " + s->name);
            }
            script += "\n";
        }
    }

    // 2. error vs time per set on the test split (Fig. 9), sets within a readable range.
    std::vector<const SetResult*> errSets;
    for (const auto* s : sets) {
        if (s->origin == "default" && base != s) {
            continue;  // the identity on raw data is kilo-nT off and flattens the rest
        }
        errSets.push_back(s);
    }
    if (errSets.size() > 7) {
        errSets.resize(7);
    }
    {
        std::string body;
        const std::size_t stride = std::max<std::size_t>(1, test.size() / 20000);
        for (std::size_t k = 0; k < test.size(); k += stride) {
            char buf[48];
            std::snprintf(buf, sizeof buf, "%.6f", (r.data[testRows[k]].t_unix_s - t0) / 3600.0);
            body += buf;
            for (const auto* s : errSets) {
                std::snprintf(buf, sizeof buf, " %.2f", errorOf(s->params, test[k]));
                body += buf;
            }
            body += "\n";
        }
        if (!test.empty() && !errSets.empty()) {
            if (auto w = writeData("err.dat", body); !w) {
                return tl::unexpected(w.error());
            }
            png("error_vs_time.png");
            script += "set title " +
                      q("Magnitude error |B_C| - |B_{ref}| on the " + splitName +
                        " split, per set (like paper Fig. 9)") +
                      "\n";
            script += "set xlabel " + q(xlabel) + "\nset ylabel 'error (nT)'\n";
            script += "plot ";
            for (std::size_t i = 0; i < errSets.size(); ++i) {
                script +=
                    (i == 0 ? q((work / "err.dat").string()) : std::string("''")) +
                    " using 1:" + std::to_string(i + 2) + " with points pt 7 ps 0.35 title " +
                    q(errSets[i]->name + ", mean |e| " +
                      std::to_string(static_cast<int>(std::lround(errSets[i]->test.mean_abs_nT))) +
                      " nT") +
                    (i + 1 < errSets.size() ? ", " : "\n");
            }
        }
    }

    // 3. error histograms (Figs. 4-6), one per set, each over its own 99.5 % range.
    if (!test.empty()) {
        for (const auto* s : errSets) {
            std::vector<double> absErr;
            absErr.reserve(test.size());
            for (const auto& o : test) {
                absErr.push_back(std::abs(errorOf(s->params, o)));
            }
            std::sort(absErr.begin(), absErr.end());
            double lim =
                absErr[static_cast<std::size_t>(0.995 * static_cast<double>(absErr.size() - 1))];
            const double step = lim > 2000.0 ? 500.0 : (lim > 200.0 ? 50.0 : 10.0);
            lim = std::max(50.0, std::ceil(lim / step) * step);
            const double bin = lim / 40.0;
            std::string body;
            std::size_t outside = 0;
            for (const auto& o : test) {
                const double e = errorOf(s->params, o);
                if (std::abs(e) > lim) {
                    ++outside;
                    continue;
                }
                char buf[32];
                std::snprintf(buf, sizeof buf, "%.3f\n", e);
                body += buf;
            }
            const std::string dat = "hist_" + s->name + ".dat";
            if (auto w = writeData(dat, body); !w) {
                return tl::unexpected(w.error());
            }
            png("error_histogram_" + s->name + ".png");
            char title[256];
            std::snprintf(
                title, sizeof title,
                "Magnitude error on the %s split, set %s (like paper Figs. 4-6): mean |e| "
                "%.1f nT, RMS %.1f nT, %zu beyond ±%.0f nT",
                splitName.c_str(), s->name.c_str(), s->test.mean_abs_nT, s->test.rms_nT, outside,
                lim);
            script += "set title " + q(title) + "\n";
            script += "set xlabel '|B_C| - |B_{ref}| (nT)'\nset ylabel 'samples per bin'\n";
            script += "set xrange [" + std::to_string(-lim) + ":" + std::to_string(lim) + "]\n";
            script += "set style fill solid 0.6 border -1\nset boxwidth " + std::to_string(bin) +
                      "\nbin(x)=" + std::to_string(bin) + "*floor(x/" + std::to_string(bin) + ")+" +
                      std::to_string(bin / 2) + "\n";
            script += "plot " + q((work / dat).string()) +
                      " using (bin($1)):(1.0) smooth frequency with boxes lc rgb '#4472c4' title " +
                      q(std::to_string(test.size() - outside) + " samples") + "\n";
            script += "unset xrange\nset autoscale x\n";
        }
    }

    // 4. histogram of the angle between baseline- and best-calibrated vectors (Fig. 11).
    if (base != nullptr && best != nullptr && base != best && !test.empty()) {
        std::string body;
        double amax = 0.0;
        for (const auto& o : test) {
            const Eigen::Vector3d a = calib::apply(base->params, o);
            const Eigen::Vector3d b = calib::apply(best->params, o);
            const double c = std::clamp(a.dot(b) / (a.norm() * b.norm()), -1.0, 1.0);
            const double deg = std::acos(c) * 180.0 / M_PI;
            amax = std::max(amax, deg);
            char buf[32];
            std::snprintf(buf, sizeof buf, "%.5f\n", deg);
            body += buf;
        }
        if (auto w = writeData("angle.dat", body); !w) {
            return tl::unexpected(w.error());
        }
        const double bin = std::max(1e-3, amax / 40.0);
        png("angle_histogram.png");
        script += "set title " +
                  q("Angle between vectors calibrated by " + base->name + " and " + best->name +
                    " on the " + splitName + " split (like paper Fig. 11)") +
                  "\n";
        script += "set xlabel 'angular change (deg)'\nset ylabel 'samples per bin'\n";
        script += "set xrange [0:" + std::to_string(amax + bin) + "]\n";
        script += "set style fill solid 0.6 border -1\nset boxwidth " + std::to_string(bin) +
                  "\nbin(x)=" + std::to_string(bin) + "*floor(x/" + std::to_string(bin) + ")+" +
                  std::to_string(bin / 2) + "\n";
        script += "plot " + q((work / "angle.dat").string()) +
                  " using (bin($1)):(1.0) smooth frequency with boxes lc rgb '#c0504d' title " +
                  q(std::to_string(test.size()) + " samples") + "\n";
        script += "unset xrange\nset autoscale x\n";
    }

    // 5. SGD training and validation loss per epoch.
    {
        std::vector<const SetResult*> sgd;
        for (const auto* s : sets) {
            if (!s->lossTrain.empty()) {
                sgd.push_back(s);
            }
        }
        if (!sgd.empty()) {
            script += "set logscale y\n";
            png("sgd_loss.png");
            script +=
                "set title 'SGD loss 0.5·(|B_{ref}| - |B_C|)^2 per epoch (mean over the "
                "split; epoch 0 = start set)'\n";
            script += "set xlabel 'epoch'\nset ylabel 'loss (nT^2)'\nplot ";
            for (std::size_t i = 0; i < sgd.size(); ++i) {
                std::string body;
                for (std::size_t e = 0; e < sgd[i]->lossTrain.size(); ++e) {
                    char buf[80];
                    std::snprintf(buf, sizeof buf, "%zu %.6g %.6g\n", e, sgd[i]->lossTrain[e],
                                  e < sgd[i]->lossVal.size() ? sgd[i]->lossVal[e] : 0.0);
                    body += buf;
                }
                const std::string dat = "loss_" + sgd[i]->name + ".dat";
                if (auto w = writeData(dat, body); !w) {
                    return tl::unexpected(w.error());
                }
                script += q((work / dat).string()) + " using 1:2 with lines lw 2 lc " +
                          std::to_string(i + 1) + " title " + q(sgd[i]->name + " training") +
                          ", '' using 1:3 with lines lw 2 dt 2 lc " + std::to_string(i + 1) +
                          " title " + q(sgd[i]->name + " validation") +
                          (i + 1 < sgd.size() ? ", " : "\n");
            }
            script += "unset logscale y\n";
        }
    }
    script += "set output\n";
    const std::string scriptPath = (work / "plots.gp").string();
    if (auto w = writeData("plots.gp", script); !w) {
        return tl::unexpected(w.error());
    }
    const int rc = runGnuplot({scriptPath}, log);
    if (rc != 0) {
        return fail(ErrorCode::UNSUPPORTED,
                    rc < 0 ? std::string("gnuplot not found (install gnuplot-nox)")
                           : "gnuplot failed (" + std::to_string(rc) + "): " + readSmall(log));
    }
    for (const auto& out : outputs) {
        const fs::path tmp = work / out.filename();
        fs::rename(tmp, out, ec);
        if (ec) {
            return fail(ErrorCode::IO_ERROR, "cannot move " + tmp.string() + " to " + out.string() +
                                                 ": " + ec.message());
        }
    }
    return outputs;
}

}  // namespace magcal::replay
