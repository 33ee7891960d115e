/// @file ingest.cpp
/// @brief The streaming read → uncalibrate → reference → screen pass (see ingest.hpp).

#include "replay/ingest.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <optional>
#include <string>
#include <system_error>
#include <thread>

#include <sys/mman.h>

#include <Eigen/LU>

#include "calib/calib.hpp"
#include "core/time.hpp"
#include "field/model_catalogue.hpp"
#include "geo/geodetic.hpp"
#include "geo/transformer.hpp"

namespace magcal::replay {

namespace {

using Clock = std::chrono::steady_clock;

double secondsBetween(Clock::time_point a, Clock::time_point b) {
    return std::chrono::duration<double>(b - a).count();
}

geo::PositionFrame toGeoFrame(telemetry::PositionFrame f) {
    switch (f) {
        case telemetry::PositionFrame::GCRS:
            return geo::PositionFrame::GCRS;
        case telemetry::PositionFrame::TEME:
            return geo::PositionFrame::TEME;
        case telemetry::PositionFrame::ITRS:
            return geo::PositionFrame::ITRS;
        case telemetry::PositionFrame::GEODETIC:
            return geo::PositionFrame::GEODETIC;
    }
    return geo::PositionFrame::GCRS;
}

calib::RejectReason reasonOf(field::FieldStatus s) {
    switch (s) {
        case field::FieldStatus::OK:
            return calib::RejectReason::ACCEPTED;
        case field::FieldStatus::TIME_BEFORE_MODEL:
        case field::FieldStatus::TIME_AFTER_MODEL:
        case field::FieldStatus::NO_MODEL_FOR_TIME:
            return calib::RejectReason::TIME_OUTSIDE_MODEL;
        case field::FieldStatus::HEIGHT_BELOW_MODEL:
        case field::FieldStatus::HEIGHT_ABOVE_MODEL:
            return calib::RejectReason::ALTITUDE_OUTSIDE_MODEL;
        case field::FieldStatus::NON_FINITE_INPUT:
        case field::FieldStatus::LATITUDE_OUT_OF_RANGE:
            return calib::RejectReason::POSITION_MISSING;
    }
    return calib::RejectReason::POSITION_MISSING;
}

calib::RejectReason reasonOf(geo::FrameFault f) {
    return f == geo::FrameFault::TIME_OUT_OF_RANGE || f == geo::FrameFault::NON_FINITE_TIME
               ? calib::RejectReason::TIME_OUTSIDE_MODEL
               : calib::RejectReason::POSITION_MISSING;
}

/// Which value of a row feeds an --hk regressor.
struct HkSource {
    enum class Kind { PAYLOAD, TEMP, ECLIPSE, HK } kind{Kind::HK};
    std::size_t index{0};
};

Result<std::vector<HkSource>> resolveHk(const std::vector<std::string>& names,
                                        const telemetry::Columns& cols, const std::string& file) {
    if (names.size() > calib::MAX_HK) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    "--hk: at most " + std::to_string(calib::MAX_HK) + " columns");
    }
    std::vector<HkSource> out;
    for (const auto& n : names) {
        HkSource s;
        if (n == "payload_current_a" && cols.hasPayloadCurrent) {
            s.kind = HkSource::Kind::PAYLOAD;
        } else if (n == "temp_c" && cols.hasTemp) {
            s.kind = HkSource::Kind::TEMP;
        } else if (n == "eclipse" && cols.hasEclipse) {
            s.kind = HkSource::Kind::ECLIPSE;
        } else {
            const auto it = std::find(cols.hk.begin(), cols.hk.end(), n);
            if (it == cols.hk.end()) {
                std::string have;
                if (cols.hasPayloadCurrent) {
                    have += " payload_current_a";
                }
                if (cols.hasTemp) {
                    have += " temp_c";
                }
                if (cols.hasEclipse) {
                    have += " eclipse";
                }
                for (const auto& h : cols.hk) {
                    have += " " + h;
                }
                return fail(ErrorCode::INVALID_ARGUMENT,
                            file + ":1: --hk column '" + n + "' is not in the header (regressors:" +
                                (have.empty() ? std::string(" none") : have) + ")");
            }
            s.index = static_cast<std::size_t>(it - cols.hk.begin());
        }
        out.push_back(s);
    }
    return out;
}

/// Asks for transparent huge pages on the reserved (still untouched) storage of a large vector:
/// first touches then fault 2 MB instead of 4 kB at a time. Page faults were ~10 % of a 1M-row
/// replay. Advice only: a failure (or THP off) changes nothing.
template <class T>
void adviseHugePages(std::vector<T>& v) {
    constexpr std::uintptr_t HUGE_PAGE = 2U << 20;
    const auto begin = reinterpret_cast<std::uintptr_t>(v.data());
    const std::uintptr_t end = begin + v.capacity() * sizeof(T);
    const std::uintptr_t a = (begin + HUGE_PAGE - 1) & ~(HUGE_PAGE - 1);
    if (end > a + HUGE_PAGE) {
        ::madvise(reinterpret_cast<void*>(a), (end - a) & ~(HUGE_PAGE - 1), MADV_HUGEPAGE);
    }
}

/// Decimal years for a run of times, recomputing the year's bounds only when a time leaves
/// them: the same arithmetic as time::decimalYear (y + (t - start) / (end - start)), without
/// the civil-calendar conversion per row.
class YearCache {
public:
    bool at(double t_unix_s, double& year) noexcept {
        if (!(t_unix_s >= m_start && t_unix_s < m_end)) {
            auto y = time::decimalYear(t_unix_s);
            if (!y) {
                return false;
            }
            const double yInt = std::floor(*y);
            auto a = time::fromDecimalYear(yInt);
            auto b = time::fromDecimalYear(yInt + 1.0);
            if (!a || !b) {
                year = *y;
                return true;
            }
            m_year = yInt;
            m_start = *a;
            m_end = *b;
        }
        year = m_year + (t_unix_s - m_start) / (m_end - m_start);
        return true;
    }

private:
    double m_year{0.0};
    double m_start{1.0};
    double m_end{0.0};  // empty range: the first call fills it
};

}  // namespace

namespace {

/// The pass's state across blocks. One object per ingest() call.
class IngestPass {
public:
    IngestPass(const ReplayOptions& opts, const IngestConfig& cfg, ReplayResult& res,
               const Progress& progress)
        : m_opts(opts),
          m_cfg(cfg),
          m_res(res),
          m_progress(progress),
          m_file(opts.file.string()),
          m_screen(screeningConfig(opts)) {}

    Result<Ingested> run() {
        if (auto o = open(); !o) {
            return tl::unexpected(o.error());
        }
        for (bool eof = false; !eof;) {
            const auto tb = Clock::now();
            const std::size_t first = m_res.data.size();
            auto k = readBlock(eof);
            if (!k) {
                return tl::unexpected(k.error());
            }
            if (m_cfg.keepLatitude) {
                m_out.lat.resize(m_res.data.size());  // filled by the reference of the block
            }
            const auto tr = Clock::now();
            m_readS += secondsBetween(tb, tr);
            if (*k == 0) {
                break;
            }
            referenceBlock(first, *k);
            const auto tf = Clock::now();
            m_refS += secondsBetween(tr, tf);
            screenBlock(first, *k);
            m_readS += secondsBetween(tf, Clock::now());
            reportProgress();
        }
        if (auto f = finish(); !f) {
            return tl::unexpected(f.error());
        }
        return std::move(m_out);
    }

private:
    static constexpr std::size_t BLOCK = 8192;

    static calib::ScreeningConfig screeningConfig(const ReplayOptions& opts) {
        calib::ScreeningConfig scfg;
        scfg.rejectPayloadCurrent = opts.payloadFilter;
        scfg.outlierK = opts.outlierK;
        return scfg;
    }

    /// Models, the reader and its header, the --hk columns, and storage reserved from the
    /// file size.
    Result<void> open() {
        std::vector<std::filesystem::path> overrides(m_opts.modelDirs.begin(),
                                                     m_opts.modelDirs.end());
        const auto dirs = field::modelSearchPath(
            overrides, field::SearchEnvironment::from(std::getenv), field::runningFromBuildTree());
        auto models = field::ModelSet::load(m_opts.fieldModel, dirs);
        if (!models) {
            return tl::unexpected(models.error());
        }
        m_models = std::move(*models);
        telemetry::ReaderOptions ropts;
        ropts.magUnit = m_cfg.magUnit;
        ropts.strict = m_opts.strict;
        auto reader = telemetry::CsvReader::open(m_opts.file, ropts);
        if (!reader) {
            return tl::unexpected(reader.error());
        }
        m_reader = std::move(*reader);
        const telemetry::Columns cols = m_reader->columns();
        auto hkSources = resolveHk(m_opts.hk, cols, m_file);
        if (!hkSources) {
            return tl::unexpected(hkSources.error());
        }
        m_hk = std::move(*hkSources);
        m_res.hkNames = m_opts.hk;
        m_frame = toGeoFrame(cols.frame);
        for (const auto& m : m_models->models()) {
            m_res.modelNames.push_back(m.info().name);
            // the figure each row's reference carries (FieldMagnitude::sigmaF_nT is the model's)
            m_res.modelSigma_nT.push_back(m_opts.refSigma_nT >= 0.0 ? m_opts.refSigma_nT
                                                                    : m.info().sigmaF_nT);
        }
        m_fileBytes = std::filesystem::file_size(m_opts.file, m_sizeErr);
        // Reserve from the file size (a row has at least ~40 bytes in practice): reserved
        // pages that are never touched cost nothing, while a vector that grows by doubling
        // copies and page-faults its memory twice over (that was ~20 % of the time on 1M
        // rows).
        const std::size_t guessRows =
            m_sizeErr ? 0 : static_cast<std::size_t>(m_fileBytes / 40 + 16);
        m_res.data.reserve(guessRows);
        adviseHugePages(m_res.data);
        m_res.hkValues.reserve(guessRows * m_hk.size());
        // Only the orbit split reads the latitude: other splits keep none (8 MB per 1M rows).
        if (m_cfg.keepLatitude) {
            m_out.lat.reserve(guessRows);
        }
        adviseHugePages(m_out.lat);
        m_out.acceptedRow.reserve(guessRows);
        adviseHugePages(m_out.acceptedRow);
        if (m_cfg.existing) {
            m_existingInverse = m_cfg.existing->matrix.inverse();
        }
        m_transformers.resize(m_cfg.threads);
        m_pos.resize(BLOCK);
        m_payload.resize(BLOCK);
        return {};
    }

    /// Reads up to BLOCK rows into m_res.data (and their positions and payload currents into
    /// the block buffers). @return the rows read; eof set at the end of the file
    Result<std::size_t> readBlock(bool& eof) {
        std::size_t k = 0;
        for (; k < BLOCK; ++k) {
            auto got = m_reader->next(m_sample);
            if (!got) {
                return tl::unexpected(got.error());
            }
            if (!*got) {
                eof = true;
                break;
            }
            const telemetry::Sample& s = m_sample;
            if (s.line > std::numeric_limits<std::uint32_t>::max()) {
                return fail(ErrorCode::INVALID_ARGUMENT,
                            m_file + ":" + std::to_string(s.line) +
                                ": more lines than the replay supports (2^32 - 1)");
            }
            Row& row = m_res.data.emplace_back();
            row.t_unix_s = s.t_unix_s;
            row.line = static_cast<std::uint32_t>(s.line);
            if (m_cfg.existing) {
                // The downlink is B_C = M(B_M - o): B_M = M^-1 B_C + o.
                const Eigen::Vector3d bc(s.mag_nT[0], s.mag_nT[1], s.mag_nT[2]);
                const Eigen::Vector3d bm = m_existingInverse * bc + m_cfg.existing->offset_nT;
                row.mag_nT = {bm.x(), bm.y(), bm.z()};
            } else {
                row.mag_nT = s.mag_nT;
            }
            m_payload[k] = std::isnan(s.payloadCurrent_A) ? 0.0 : s.payloadCurrent_A;
            m_pos[k] = s.pos;
            for (const HkSource& src : m_hk) {
                m_res.hkValues.push_back(hkValue(src, s));
            }
        }
        return k;
    }

    static double hkValue(const HkSource& src, const telemetry::Sample& s) {
        switch (src.kind) {
            case HkSource::Kind::PAYLOAD:
                return s.payloadCurrent_A;
            case HkSource::Kind::TEMP:
                return s.temp_C;
            case HkSource::Kind::ECLIPSE:
                return s.eclipse < 0 ? std::nan("") : static_cast<double>(s.eclipse);
            case HkSource::Kind::HK:
                return s.hk[src.index];
        }
        return 0.0;
    }

    /// |B_ref| of the block's rows on up to `threads` contiguous parts.
    void referenceBlock(std::size_t first, std::size_t k) {
        const unsigned parts = k < 1024 ? 1U : m_cfg.threads;
        if (parts == 1) {
            referenceRows(0, first, 0, k);
            return;
        }
        std::vector<std::thread> pool;
        pool.reserve(parts - 1);
        for (unsigned w = 1; w < parts; ++w) {
            pool.emplace_back(&IngestPass::referenceRows, this, w, first, k * w / parts,
                              k * (w + 1) / parts);
        }
        referenceRows(0, first, 0, k / parts);
        for (auto& th : pool) {
            th.join();
        }
    }

    /// |B_ref| of rows [first + b, first + e) of the block, with transformer `w`. Cartesian
    /// input (GCRS, TEME, ITRS) goes to ITRS and straight into the field sum in geocentric
    /// axes (field::ModelSet::magnitudeAtItrs): no ITRS -> geodetic -> ITRS round trip and no
    /// H, D, I, rates or NED rotation, which the replay does not use. The orbit split only
    /// needs the sign of the geodetic latitude, which is the sign of z_itrs (the ellipsoid is
    /// symmetric about the equator), so `lat` holds z_itrs for those frames.
    void referenceRows(unsigned w, std::size_t first, std::size_t b, std::size_t e) {
        geo::FrameTransformer& ft = m_transformers[w];
        const bool cartesian = m_frame != geo::PositionFrame::GEODETIC;
        const auto& modelList = m_models->models();
        field::FieldMagnitude fs;
        YearCache years;
        for (std::size_t k = b; k < e; ++k) {
            Row& row = m_res.data[first + k];
            const Eigen::Vector3d p(m_pos[k][0], m_pos[k][1], m_pos[k][2]);
            Eigen::Vector3d itrs;
            geo::GeodeticPoint point{};
            if (cartesian) {
                auto x = ft.toItrs(m_frame, row.t_unix_s, p);
                if (!x) {
                    row.reason = static_cast<std::uint8_t>(reasonOf(x.error()));
                    continue;
                }
                // The faults toGeodetic would add (same reason codes as the geodetic path).
                if (!x->allFinite() || x->norm() < geo::MIN_GEODETIC_RADIUS_M) {
                    row.reason = static_cast<std::uint8_t>(calib::RejectReason::POSITION_MISSING);
                    continue;
                }
                itrs = *x;
                if (m_cfg.keepLatitude) {
                    m_out.lat[first + k] = itrs.z();
                }
            } else {
                auto g = ft.toGeodetic(m_frame, row.t_unix_s, p);
                if (!g) {
                    row.reason = static_cast<std::uint8_t>(reasonOf(g.error()));
                    continue;
                }
                point = *g;
                if (m_cfg.keepLatitude) {
                    m_out.lat[first + k] = g->lat_deg;
                }
            }
            double year = 0.0;
            if (!years.at(row.t_unix_s, year)) {
                row.reason = static_cast<std::uint8_t>(calib::RejectReason::TIME_OUTSIDE_MODEL);
                continue;
            }
            const field::FieldStatus st =
                cartesian ? m_models->magnitudeAtItrs(year, itrs, fs)
                          : m_models->magnitudeAt(field::FieldQuery{year, point}, fs);
            if (st != field::FieldStatus::OK) {
                row.reason = static_cast<std::uint8_t>(reasonOf(st));
                continue;
            }
            row.ref_nT = fs.F_nT;
            for (std::size_t m = 0; m < modelList.size(); ++m) {
                if (&modelList[m].info() == fs.model) {
                    row.model = static_cast<std::uint8_t>(m);
                }
            }
        }
    }

    /// Screens the block's rows in time order (the robust scale is a running estimate).
    void screenBlock(std::size_t first, std::size_t k) {
        const auto nHk = static_cast<std::uint8_t>(m_hk.size());
        calib::ScreenInput in{};
        for (std::size_t j = 0; j < k; ++j) {
            const std::size_t i = first + j;
            Row& row = m_res.data[i];
            if (row.reason != 0) {
                ++m_res.rejects[row.reason];
                continue;
            }
            // makeObservation's fields written into one reused input (every other field keeps
            // its default): no 128-byte Observation to zero and copy per row.
            calib::Observation& o = in.obs;
            o.field_S_nT = row.mag_nT;
            o.refMagnitude_nT = row.ref_nT;
            o.refSigma_nT = m_res.refSigma_nT(row);
            o.sensorSigma_nT = m_opts.sensorSigma_nT;
            o.t_unix_s = row.t_unix_s;
            for (std::size_t h = 0; h < nHk; ++h) {
                o.hk[h] = m_res.hkValues[i * nHk + h];
            }
            o.hkCount = nHk;
            in.payloadCurrent_A = m_payload[j];
            const calib::RejectReason why = m_screen.check(in, m_cfg.screenSet);
            row.reason = static_cast<std::uint8_t>(why);
            ++m_res.rejects[row.reason];
            if (why == calib::RejectReason::ACCEPTED) {
                m_out.acceptedRow.push_back(i);
                m_sumRefVar += o.refSigma_nT * o.refSigma_nT;
            }
        }
    }

    void reportProgress() {
        if (!m_progress) {
            return;
        }
        const std::uint64_t done = m_reader->bytesRead();
        const auto total = m_sizeErr ? 0 : static_cast<std::uint64_t>(m_fileBytes);
        const auto rows = static_cast<std::uint64_t>(m_res.data.size());
        m_progress(
            "read+reference", rows,
            done > 0 && total >= done
                ? static_cast<std::uint64_t>(static_cast<double>(rows) *
                                             static_cast<double>(total) / static_cast<double>(done))
                : 0);
    }

    /// The counts and floors of the pass; an error when nothing can be fitted.
    Result<void> finish() {
        m_res.rows = m_res.data.size();
        m_res.skippedRows = m_reader->skippedRows();
        m_res.skippedMessages = m_reader->skippedMessages();
        m_res.readSeconds = m_readS;
        m_res.referenceSeconds = m_refS;
        if (m_res.data.empty()) {
            return fail(ErrorCode::INVALID_ARGUMENT, m_file + ": no data rows");
        }
        m_pos = {};
        m_payload = {};
        const std::size_t accepted = m_out.acceptedRow.size();
        m_res.accepted = accepted;
        m_res.sensorSigma_nT = m_opts.sensorSigma_nT;
        m_res.refSigmaRms_nT =
            accepted == 0 ? 0.0 : std::sqrt(m_sumRefVar / static_cast<double>(accepted));
        m_res.floor_nT = std::sqrt(m_res.sensorSigma_nT * m_res.sensorSigma_nT +
                                   m_res.refSigmaRms_nT * m_res.refSigmaRms_nT);
        if (accepted == 0 && m_cfg.requireAccepted) {
            std::string counts;
            for (std::size_t r = 0; r < m_res.rejects.size(); ++r) {
                if (m_res.rejects[r] > 0) {
                    counts += (counts.empty() ? "" : ", ") +
                              std::string(calib::toString(static_cast<calib::RejectReason>(r))) +
                              " " + std::to_string(m_res.rejects[r]);
                }
            }
            return fail(ErrorCode::INVALID_ARGUMENT,
                        m_file + ": no sample passed screening (" +
                            std::to_string(m_res.data.size()) + " rows rejected: " + counts +
                            "; is the data calibrated onboard and --uncalibrate missing?)");
        }
        return {};
    }

    const ReplayOptions& m_opts;
    const IngestConfig& m_cfg;
    ReplayResult& m_res;
    const Progress& m_progress;
    const std::string m_file;
    calib::Screening m_screen;
    std::optional<field::ModelSet> m_models;
    std::optional<telemetry::CsvReader> m_reader;
    std::vector<HkSource> m_hk;
    geo::PositionFrame m_frame{geo::PositionFrame::GCRS};
    Eigen::Matrix3d m_existingInverse{Eigen::Matrix3d::Identity()};
    std::vector<geo::FrameTransformer> m_transformers;
    std::vector<std::array<double, 3>> m_pos;  ///< positions of the block's rows
    std::vector<double> m_payload;             ///< payload current of the block's rows [A]
    telemetry::Sample m_sample;
    std::uintmax_t m_fileBytes{0};
    std::error_code m_sizeErr;
    Ingested m_out;
    double m_sumRefVar{0.0};
    double m_readS{0.0}, m_refS{0.0};
};

}  // namespace

Result<Ingested> ingest(const ReplayOptions& opts, const IngestConfig& cfg, ReplayResult& res,
                        const Progress& progress) {
    IngestPass pass(opts, cfg, res, progress);
    return pass.run();
}

}  // namespace magcal::replay
