/// @file field_csv.cpp
/// @brief `magcal field --csv`: a simple streaming reader for the telemetry CSV format
/// (design.md), one row at a time, writing each row back with the reference field appended.
///
/// Not the full telemetry library (lib/telemetry): no quoted cells; a row is split on commas.
/// Columns: `t_unix_s` or `time_utc`, and exactly one position group. Every other column is
/// carried through unchanged. Appended: ref_model, ref_lat_deg, ref_lon_deg, ref_alt_m,
/// ref_north_nT, ref_east_nT, ref_down_nT, ref_H_nT, ref_F_nT, ref_I_deg, ref_D_deg,
/// ref_sigma_F_nT, ref_status (OK, OK;time_extrapolated, or the reason there is no value).

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "command_registry.hpp"
#include "core/time.hpp"
#include "core/units.hpp"
#include "field_common.hpp"
#include "geo/transformer.hpp"

namespace magcal::cli::field_cmd {

namespace {

constexpr const char* APPENDED =
    "ref_model,ref_lat_deg,ref_lon_deg,ref_alt_m,ref_north_nT,ref_east_nT,ref_down_nT,ref_H_nT,"
    "ref_F_nT,ref_I_deg,ref_D_deg,ref_sigma_F_nT,ref_status";
constexpr int EMPTY_APPENDED_CELLS = 12;  // every appended column except ref_status
constexpr int MAX_ROW_MESSAGES = 20;

std::vector<std::string_view> splitCells(std::string_view line) {
    std::vector<std::string_view> cells;
    std::size_t start = 0;
    while (true) {
        const std::size_t comma = line.find(',', start);
        std::string_view cell = line.substr(
            start, comma == std::string_view::npos ? std::string_view::npos : comma - start);
        while (!cell.empty() && (cell.front() == ' ' || cell.front() == '\t')) {
            cell.remove_prefix(1);
        }
        while (!cell.empty() && (cell.back() == ' ' || cell.back() == '\t')) {
            cell.remove_suffix(1);
        }
        cells.push_back(cell);
        if (comma == std::string_view::npos) {
            break;
        }
        start = comma + 1;
    }
    return cells;
}

struct Group {
    const char* names[3];
    geo::PositionFrame frame;
};

constexpr std::array<Group, 4> GROUPS{{
    {{"eci_x_m", "eci_y_m", "eci_z_m"}, geo::PositionFrame::GCRS},
    {{"teme_x_m", "teme_y_m", "teme_z_m"}, geo::PositionFrame::TEME},
    {{"ecef_x_m", "ecef_y_m", "ecef_z_m"}, geo::PositionFrame::ITRS},
    {{"lat_deg", "lon_deg", "alt_m"}, geo::PositionFrame::GEODETIC},
}};

std::string statusText(std::uint8_t warnings) {
    std::string s = "OK";
    if ((warnings & field::WARN_TIME_EXTRAPOLATED) != 0) {
        s += ";time_extrapolated";
    }
    if ((warnings & field::WARN_HEIGHT_EXTRAPOLATED) != 0) {
        s += ";height_extrapolated";
    }
    return s;
}

enum class LineRead : std::uint8_t { LINE, END, TOO_LONG };

/// std::getline with a cap: a file without line ends (2 GB of zero bytes) is refused after
/// `maxBytes` instead of being read whole into one string.
LineRead readLine(std::istream& in, std::string& line, std::size_t maxBytes) {
    line.clear();
    std::streambuf* buf = in.rdbuf();
    for (;;) {
        const int c = buf->sbumpc();
        if (c == std::char_traits<char>::eof()) {
            return line.empty() ? LineRead::END : LineRead::LINE;
        }
        if (c == '\n') {
            return LineRead::LINE;
        }
        if (line.size() >= maxBytes) {
            return LineRead::TOO_LONG;
        }
        line.push_back(static_cast<char>(c));
    }
}

}  // namespace

int runCsv(const FieldOptions& opts, const field::ModelSet& models) {
    std::ifstream file;
    std::istream* in = &std::cin;
    const std::string inName = opts.csv == "-" ? std::string("<stdin>") : opts.csv;
    if (opts.csv != "-") {
        std::error_code ec;
        if (std::filesystem::is_directory(opts.csv, ec)) {
            reportError(Error{ErrorCode::INVALID_ARGUMENT,
                              "--csv: " + opts.csv + " is a directory, not a telemetry CSV"});
            return EXIT_BAD_INPUT;
        }
        file.open(opts.csv, std::ios::binary);
        if (!file) {
            reportError(Error{ErrorCode::NOT_FOUND, "--csv: cannot open " + opts.csv});
            return EXIT_BAD_INPUT;
        }
        in = &file;
    }
    std::FILE* out = stdout;
    if (!opts.out.empty()) {
        out = std::fopen(opts.out.c_str(), "w");
        if (out == nullptr) {
            reportError(Error{ErrorCode::IO_ERROR, "--out: cannot create " + opts.out});
            return EXIT_BAD_INPUT;
        }
    }
    struct Closer {
        std::FILE* f;
        ~Closer() {
            if (f != stdout) {
                std::fclose(f);
            }
        }
    } closer{out};

    std::string line;
    std::size_t lineNo = 0;
    bool tooLong = false;
    // Reads the next line into `line`; false at the end or on a line above the cap (tooLong).
    auto next = [&] {
        const LineRead r = readLine(*in, line, MAX_CSV_LINE_BYTES);
        if (r == LineRead::END) {
            return false;
        }
        ++lineNo;
        tooLong = r == LineRead::TOO_LONG;
        return !tooLong;
    };
    auto reportTooLong = [&] {
        reportError(Error{ErrorCode::INVALID_ARGUMENT,
                          inName + ":" + std::to_string(lineNo) + ": line longer than " +
                              std::to_string(MAX_CSV_LINE_BYTES) +
                              " bytes, the limit of a CSV row (not a telemetry CSV?)"});
        return EXIT_BAD_INPUT;
    };
    // Header.
    while (next()) {
        if (!line.empty() && line.back() == '\r') {
            line.pop_back();
        }
        if (!line.empty()) {
            break;
        }
    }
    if (tooLong) {
        return reportTooLong();
    }
    if (line.empty()) {
        reportError(Error{ErrorCode::INVALID_ARGUMENT, inName + ": no header row"});
        return EXIT_BAD_INPUT;
    }
    const std::string header = line;
    const auto names = splitCells(header);
    std::map<std::string, std::size_t, std::less<>> col;
    for (std::size_t i = 0; i < names.size(); ++i) {
        col.emplace(std::string(names[i]), i);
    }
    std::optional<std::size_t> tUnix, tIso;
    if (auto it = col.find("t_unix_s"); it != col.end()) {
        tUnix = it->second;
    } else if (auto iso = col.find("time_utc"); iso != col.end()) {
        tIso = iso->second;
    } else {
        reportError(
            Error{ErrorCode::INVALID_ARGUMENT, inName + ":" + std::to_string(lineNo) +
                                                   ": no time column (need t_unix_s or time_utc)"});
        return EXIT_BAD_INPUT;
    }
    const Group* group = nullptr;
    std::array<std::size_t, 3> posCol{};
    for (const auto& g : GROUPS) {
        const bool all = col.count(g.names[0]) && col.count(g.names[1]) && col.count(g.names[2]);
        if (!all) {
            continue;
        }
        if (group != nullptr) {
            reportError(Error{ErrorCode::INVALID_ARGUMENT,
                              inName + ":" + std::to_string(lineNo) +
                                  ": more than one position column group (" + group->names[0] +
                                  ".. and " + g.names[0] + "..); keep one"});
            return EXIT_BAD_INPUT;
        }
        group = &g;
        for (int k = 0; k < 3; ++k) {
            posCol[static_cast<std::size_t>(k)] = col.find(g.names[k])->second;
        }
    }
    if (group == nullptr) {
        reportError(Error{ErrorCode::INVALID_ARGUMENT,
                          inName + ":" + std::to_string(lineNo) +
                              ": no position columns (need eci_x_m,eci_y_m,eci_z_m or "
                              "teme_*_m or ecef_*_m or lat_deg,lon_deg,alt_m)"});
        return EXIT_BAD_INPUT;
    }
    auto transformer = geo::FrameTransformer::create(frameConfig(opts));
    if (!transformer) {
        reportError(transformer.error());
        return EXIT_BAD_INPUT;
    }
    const field::ExtrapolationPolicy policy{opts.allowExtrapolation, opts.allowExtrapolation};
    std::fprintf(out, "%s,%s\n", header.c_str(), APPENDED);

    long rows = 0, ok = 0, skipped = 0, noReference = 0, messages = 0;
    auto rowProblem = [&](const std::string& msg) {
        if (opts.strict) {
            reportError(Error{ErrorCode::INVALID_ARGUMENT, msg});
            return;
        }
        if (messages++ < MAX_ROW_MESSAGES) {
            std::fprintf(stderr, "magcal field: %s\n", msg.c_str());
        }
    };
    while (next()) {
        if (!line.empty() && line.back() == '\r') {
            line.pop_back();
        }
        if (line.empty()) {
            continue;
        }
        ++rows;
        const std::string where = inName + ":" + std::to_string(lineNo) + ": ";
        const auto cells = splitCells(line);
        if (cells.size() != names.size()) {
            rowProblem(where + "expected " + std::to_string(names.size()) + " columns, got " +
                       std::to_string(cells.size()) + (opts.strict ? "" : "; row skipped"));
            if (opts.strict) {
                return EXIT_BAD_INPUT;
            }
            ++skipped;
            continue;
        }
        Result<double> t =
            tUnix ? parseNumber(cells[*tUnix], "t_unix_s") : time::parseTime(cells[*tIso]);
        std::optional<Error> bad;
        if (!t) {
            bad = t.error();
        }
        Eigen::Vector3d pos;
        for (int k = 0; k < 3 && !bad; ++k) {
            auto v = parseNumber(cells[posCol[static_cast<std::size_t>(k)]], group->names[k]);
            if (!v) {
                bad = v.error();
            } else {
                pos[k] = *v;
            }
        }
        if (!bad && group->frame == geo::PositionFrame::GEODETIC) {
            if (auto ll = checkLatLon(pos[0], pos[1], "lat_deg/lon_deg"); !ll) {
                bad = ll.error();
            }
        }
        if (bad) {
            rowProblem(where + bad->message + (opts.strict ? "" : "; row skipped"));
            if (opts.strict) {
                return EXIT_BAD_INPUT;
            }
            ++skipped;
            continue;
        }
        // From here the row is well formed; a sample without a reference keeps its row.
        std::string status;
        field::FieldSample s;
        geo::GeodeticPoint point{};
        auto year = time::decimalYear(*t);
        auto geodetic = transformer->toGeodetic(group->frame, *t, pos);
        if (!year) {
            status = std::string(time::toString(year.error()));
            rowProblem(where + time::describe(year.error(), *t).message);
        } else if (!geodetic) {
            status = std::string(geo::toString(geodetic.error()));
            rowProblem(where + geo::describe(geodetic.error(), group->frame, *t, pos).message);
        } else {
            point = *geodetic;
            const field::FieldQuery q{*year, point};
            const field::FieldStatus st = models.at(q, s, policy);
            if (st != field::FieldStatus::OK) {
                status = std::string(field::toString(st));
                rowProblem(where + models.describe(st, q).message);
            } else {
                status = statusText(s.warnings);
            }
        }
        if (status.rfind("OK", 0) != 0) {
            if (opts.strict) {
                return EXIT_BAD_INPUT;
            }
            ++noReference;
            std::fprintf(out, "%s,%s%s\n", line.c_str(),
                         std::string(EMPTY_APPENDED_CELLS, ',').c_str(), status.c_str());
            continue;
        }
        ++ok;
        std::fprintf(out, "%s,%s,%.9f,%.9f,%.3f,%.4f,%.4f,%.4f,%.4f,%.4f,%.6f,%.6f,%.1f,%s\n",
                     line.c_str(), s.model->name.c_str(), point.lat_deg, point.lon_deg, point.alt_m,
                     s.field_ned_nT[0], s.field_ned_nT[1], s.field_ned_nT[2], s.H_nT, s.F_nT,
                     s.I_rad * units::DEG_PER_RAD, s.D_rad * units::DEG_PER_RAD, s.sigmaF_nT,
                     status.c_str());
    }
    if (tooLong) {
        return reportTooLong();
    }
    if (in->bad()) {
        reportError(Error{ErrorCode::IO_ERROR,
                          inName + ":" + std::to_string(lineNo) + ": read error after this line"});
        return EXIT_BAD_INPUT;
    }
    if (skipped + noReference > 0) {
        std::fprintf(stderr,
                     "magcal field: %s: %ld rows, %ld with a reference, %ld without (ref_status "
                     "says why), %ld malformed and skipped\n",
                     inName.c_str(), rows, ok, noReference, skipped);
    }
    return EXIT_OK;
}

}  // namespace magcal::cli::field_cmd
