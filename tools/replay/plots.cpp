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

/// The plot script being built, the data files beside it and the PNGs it will write, in a
/// private working directory under the output directory (removed afterwards).
class PlotScript {
public:
    PlotScript(const ReplayResult& r, fs::path dir, fs::path work, const std::string& term)
        : m_r(r), m_dir(std::move(dir)), m_work(std::move(work)) {
        m_script = term;
        m_script += "set grid\nset key outside right top box opaque\nset datafile separator ' '\n";
        // The sets to draw: the baseline, the best fit (lowest test mean |error|), others after.
        for (const auto& s : m_r.sets) {
            if (!s.error.empty()) {
                continue;
            }
            if (s.name == m_r.baseline) {
                m_base = &s;
            }
            if (s.origin == "fit" &&
                (m_best == nullptr || s.test.mean_abs_nT < m_best->test.mean_abs_nT)) {
                m_best = &s;
            }
            m_sets.push_back(&s);
        }
        const ObservationRows testView = m_r.testRows.empty() ? m_r.train() : m_r.test();
        m_test = testView.materialise();  // plots only
        m_testRows = testView.rows();
        m_t0 = m_r.data.empty() ? 0.0 : m_r.data.front().t_unix_s;
        std::string t0text = "start";
        if (auto t = time::formatIso8601(m_t0, 0)) {
            t0text = *t;
        }
        m_xlabel = "time since " + t0text + " (h)";
        m_splitName = m_r.testRows.empty() ? "training" : "test";
        // Sets within a readable range for the error plots.
        for (const auto* s : m_sets) {
            if (s->origin == "default" && m_base != s) {
                continue;  // the identity on raw data is kilo-nT off and flattens the rest
            }
            m_errSets.push_back(s);
        }
        if (m_errSets.size() > 7) {
            m_errSets.resize(7);
        }
    }

    /// Every plot of the report, in order, then the script itself.
    Result<void> build() {
        for (auto step :
             {&PlotScript::magnitude, &PlotScript::errorVsTime, &PlotScript::errorHistograms,
              &PlotScript::angleHistogram, &PlotScript::sgdLoss}) {
            if (auto s = (this->*step)(); !s) {
                return s;
            }
        }
        m_script += "set output\n";
        return writeData("plots.gp", m_script);
    }

    const std::vector<fs::path>& files() const noexcept { return m_outputs; }

private:
    void png(const std::string& name) {
        const fs::path out = m_dir / name;
        m_outputs.push_back(out);
        m_script += "set output " + q((m_work / name).string()) + "\n";
    }

    // Columns of fields drawn against time need the data sorted by time; test is.
    Result<void> writeData(const std::string& name, const std::string& body) const {
        const std::string p = (m_work / name).string();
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
    }

    /// 1. Magnitude against time (Fig. 7): the first ~3 orbits (5 h) of accepted samples.
    Result<void> magnitude() {
        std::vector<const SetResult*> drawn;
        if (m_base != nullptr) {
            drawn.push_back(m_base);
        }
        if (m_best != nullptr && m_best != m_base) {
            drawn.push_back(m_best);
        }
        std::string body;
        std::size_t rows = 0;
        // accepted rows in time order: merge train/val and test row indices
        std::vector<std::size_t> idx = m_r.trainValRows;
        idx.insert(idx.end(), m_r.testRows.begin(), m_r.testRows.end());
        std::sort(idx.begin(), idx.end());
        const double window_s = 5.0 * 3600.0;
        const double tStart = idx.empty() ? m_t0 : m_r.data[idx.front()].t_unix_s;
        for (std::size_t i : idx) {
            const Row& row = m_r.data[i];
            if (row.t_unix_s - tStart > window_s) {
                break;
            }
            const calib::Observation o = makeObservation(m_r, i, m_r.sensorSigma_nT);
            char buf[64];
            std::snprintf(buf, sizeof buf, "%.6f %.2f", (row.t_unix_s - m_t0) / 3600.0,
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
            m_script +=
                "set title 'Field magnitude: reference model and calibrated sets (first 5 h "
                "of accepted samples, like paper Fig. 7)'\n";
            m_script += "set xlabel " + q(m_xlabel) + "\nset ylabel '|B| (µT)'\n";
            m_script += "plot " + q((m_work / "mag.dat").string()) +
                        " using 1:2 with lines lw 2 lc rgb 'black' title 'reference |B_{ref}|'";
            int col = 3;
            for (const auto* s : drawn) {
                m_script += ", '' using 1:" + std::to_string(col++) + " with lines lw 1.3 title " +
                            q("calibrated, " + s->name);
            }
            m_script += "\n";
        }
        return {};
    }

    /// 2. Error against time per set on the test split (Fig. 9).
    Result<void> errorVsTime() {
        std::string body;
        const std::size_t stride = std::max<std::size_t>(1, m_test.size() / 20000);
        for (std::size_t k = 0; k < m_test.size(); k += stride) {
            char buf[48];
            std::snprintf(buf, sizeof buf, "%.6f",
                          (m_r.data[m_testRows[k]].t_unix_s - m_t0) / 3600.0);
            body += buf;
            for (const auto* s : m_errSets) {
                std::snprintf(buf, sizeof buf, " %.2f", errorOf(s->params, m_test[k]));
                body += buf;
            }
            body += "\n";
        }
        if (!m_test.empty() && !m_errSets.empty()) {
            if (auto w = writeData("err.dat", body); !w) {
                return tl::unexpected(w.error());
            }
            png("error_vs_time.png");
            m_script += "set title " +
                        q("Magnitude error |B_C| - |B_{ref}| on the " + m_splitName +
                          " split, per set (like paper Fig. 9)") +
                        "\n";
            m_script += "set xlabel " + q(m_xlabel) + "\nset ylabel 'error (nT)'\n";
            m_script += "plot ";
            for (std::size_t i = 0; i < m_errSets.size(); ++i) {
                m_script += (i == 0 ? q((m_work / "err.dat").string()) : std::string("''")) +
                            " using 1:" + std::to_string(i + 2) +
                            " with points pt 7 ps 0.35 title " +
                            q(m_errSets[i]->name + ", mean |e| " +
                              std::to_string(
                                  static_cast<int>(std::lround(m_errSets[i]->test.mean_abs_nT))) +
                              " nT") +
                            (i + 1 < m_errSets.size() ? ", " : "\n");
            }
        }
        return {};
    }

    /// 3. Error histograms (Figs. 4-6), one per set, each over its own 99.5 % range.
    Result<void> errorHistograms() {
        if (!m_test.empty()) {
            for (const auto* s : m_errSets) {
                std::vector<double> absErr;
                absErr.reserve(m_test.size());
                for (const auto& o : m_test) {
                    absErr.push_back(std::abs(errorOf(s->params, o)));
                }
                std::sort(absErr.begin(), absErr.end());
                double lim = absErr[static_cast<std::size_t>(
                    0.995 * static_cast<double>(absErr.size() - 1))];
                const double step = lim > 2000.0 ? 500.0 : (lim > 200.0 ? 50.0 : 10.0);
                lim = std::max(50.0, std::ceil(lim / step) * step);
                const double bin = lim / 40.0;
                std::string body;
                std::size_t outside = 0;
                for (const auto& o : m_test) {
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
                    m_splitName.c_str(), s->name.c_str(), s->test.mean_abs_nT, s->test.rms_nT,
                    outside, lim);
                m_script += "set title " + q(title) + "\n";
                m_script += "set xlabel '|B_C| - |B_{ref}| (nT)'\nset ylabel 'samples per bin'\n";
                m_script +=
                    "set xrange [" + std::to_string(-lim) + ":" + std::to_string(lim) + "]\n";
                m_script += "set style fill solid 0.6 border -1\nset boxwidth " +
                            std::to_string(bin) + "\nbin(x)=" + std::to_string(bin) + "*floor(x/" +
                            std::to_string(bin) + ")+" + std::to_string(bin / 2) + "\n";
                m_script +=
                    "plot " + q((m_work / dat).string()) +
                    " using (bin($1)):(1.0) smooth frequency with boxes lc rgb '#4472c4' title " +
                    q(std::to_string(m_test.size() - outside) + " samples") + "\n";
                m_script += "unset xrange\nset autoscale x\n";
            }
        }
        return {};
    }

    /// 4. Histogram of the angle between baseline- and best-calibrated vectors (Fig. 11).
    Result<void> angleHistogram() {
        if (m_base != nullptr && m_best != nullptr && m_base != m_best && !m_test.empty()) {
            std::string body;
            double amax = 0.0;
            for (const auto& o : m_test) {
                const Eigen::Vector3d a = calib::apply(m_base->params, o);
                const Eigen::Vector3d b = calib::apply(m_best->params, o);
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
            m_script += "set title " +
                        q("Angle between vectors calibrated by " + m_base->name + " and " +
                          m_best->name + " on the " + m_splitName + " split (like paper Fig. 11)") +
                        "\n";
            m_script += "set xlabel 'angular change (deg)'\nset ylabel 'samples per bin'\n";
            m_script += "set xrange [0:" + std::to_string(amax + bin) + "]\n";
            m_script += "set style fill solid 0.6 border -1\nset boxwidth " + std::to_string(bin) +
                        "\nbin(x)=" + std::to_string(bin) + "*floor(x/" + std::to_string(bin) +
                        ")+" + std::to_string(bin / 2) + "\n";
            m_script +=
                "plot " + q((m_work / "angle.dat").string()) +
                " using (bin($1)):(1.0) smooth frequency with boxes lc rgb '#c0504d' title " +
                q(std::to_string(m_test.size()) + " samples") + "\n";
            m_script += "unset xrange\nset autoscale x\n";
        }
        return {};
    }

    /// 5. SGD training and validation loss per epoch.
    Result<void> sgdLoss() {
        std::vector<const SetResult*> sgd;
        for (const auto* s : m_sets) {
            if (!s->lossTrain.empty()) {
                sgd.push_back(s);
            }
        }
        if (!sgd.empty()) {
            m_script += "set logscale y\n";
            png("sgd_loss.png");
            m_script +=
                "set title 'SGD loss 0.5·(|B_{ref}| - |B_C|)^2 per epoch (mean over the "
                "split; epoch 0 = start set)'\n";
            m_script += "set xlabel 'epoch'\nset ylabel 'loss (nT^2)'\nplot ";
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
                m_script += q((m_work / dat).string()) + " using 1:2 with lines lw 2 lc " +
                            std::to_string(i + 1) + " title " + q(sgd[i]->name + " training") +
                            ", '' using 1:3 with lines lw 2 dt 2 lc " + std::to_string(i + 1) +
                            " title " + q(sgd[i]->name + " validation") +
                            (i + 1 < sgd.size() ? ", " : "\n");
            }
            m_script += "unset logscale y\n";
        }
        return {};
    }

    const ReplayResult& m_r;
    const fs::path m_dir, m_work;
    std::string m_script;
    std::vector<fs::path> m_outputs;
    std::vector<const SetResult*> m_sets, m_errSets;
    const SetResult* m_base{nullptr};
    const SetResult* m_best{nullptr};
    std::vector<calib::Observation> m_test;
    std::span<const std::size_t> m_testRows;
    double m_t0{0.0};
    std::string m_xlabel, m_splitName;
};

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
    PlotScript plots(r, dir, work, term);
    if (auto b = plots.build(); !b) {
        return tl::unexpected(b.error());
    }
    const std::string scriptPath = (work / "plots.gp").string();
    const int rc = runGnuplot({scriptPath}, log);
    if (rc != 0) {
        return fail(ErrorCode::UNSUPPORTED,
                    rc < 0 ? std::string("gnuplot not found (install gnuplot-nox)")
                           : "gnuplot failed (" + std::to_string(rc) + "): " + readSmall(log));
    }
    for (const auto& out : plots.files()) {
        const fs::path tmp = work / out.filename();
        fs::rename(tmp, out, ec);
        if (ec) {
            return fail(ErrorCode::IO_ERROR, "cannot move " + tmp.string() + " to " + out.string() +
                                                 ": " + ec.message());
        }
    }
    return plots.files();
}

}  // namespace magcal::replay
