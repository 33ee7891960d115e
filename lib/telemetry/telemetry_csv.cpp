// SPDX-License-Identifier: MIT
/// @file telemetry_csv.cpp
/// @brief The telemetry CSV reader: chunked parsing (fast_float, lib/core's ISO 8601 parser), no
/// per-row allocation. The writer is csv_writer.cpp.

#include "telemetry/telemetry_csv.hpp"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <system_error>

#include "core/text.hpp"
#include "core/time.hpp"
#include "telemetry/number_parse.hpp"
#include "telemetry/position_groups.hpp"

namespace magcal::telemetry {

using detail::POSITION_GROUPS;

std::string_view toString(PositionFrame frame) noexcept {
    switch (frame) {
        case PositionFrame::GCRS:
            return "GCRS";
        case PositionFrame::TEME:
            return "TEME";
        case PositionFrame::ITRS:
            return "ITRS";
        case PositionFrame::GEODETIC:
            return "GEODETIC";
    }
    return "?";
}

std::string_view toString(MagUnit unit) noexcept {
    switch (unit) {
        case MagUnit::NT:
            return "nT";
        case MagUnit::UT:
            return "uT";
        case MagUnit::MG:
            return "mG";
        case MagUnit::G:
            return "G";
        case MagUnit::T:
            return "T";
    }
    return "?";
}

Result<MagUnit> parseMagUnit(std::string_view text) {
    if (text == "nT") {
        return MagUnit::NT;
    }
    if (text == "uT") {
        return MagUnit::UT;
    }
    if (text == "mG") {
        return MagUnit::MG;
    }
    if (text == "G") {
        return MagUnit::G;
    }
    if (text == "T") {
        return MagUnit::T;
    }
    return fail(ErrorCode::INVALID_ARGUMENT,
                "unknown magnetic field unit '" + std::string(text) + "' (expected nT|uT|mG|G|T)");
}

double nanoteslaPer(MagUnit unit) noexcept {
    switch (unit) {
        case MagUnit::NT:
            return 1.0;
        case MagUnit::UT:
            return 1.0e3;
        case MagUnit::MG:
            return 100.0;
        case MagUnit::G:
            return 1.0e5;
        case MagUnit::T:
            return 1.0e9;
    }
    return 1.0;
}

namespace {

/// The blanks a field may carry around its value (the line's '\n' is already off; a CRLF
/// file's '\r' is stripped too).
constexpr std::string_view FIELD_BLANKS = text::SPACE_TAB_CR;

std::string_view trimField(std::string_view s) noexcept {
    return text::trim(s, FIELD_BLANKS);
}

/// The general number parse of a field: blanks around it and one leading '+' allowed, then
/// detail::parseFloat must use the whole field.
bool parseDouble(std::string_view s, double& v) noexcept {
    s = trimField(s);
    if (s.empty()) {
        return false;
    }
    const char* b = s.data();
    const char* e = b + s.size();
    if (*b == '+') {
        ++b;
    }
    const auto r = detail::parseFloat(b, e, v);
    return r.ec == std::errc() && r.ptr == e;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Reader

namespace {

enum class Role : std::uint8_t {
    TIME_UNIX,
    TIME_ISO,
    POS0,
    POS1,
    POS2,
    MAG0,
    MAG1,
    MAG2,
    PAYLOAD,
    ECLIPSE,
    TEMP,
    HK,
    EXTRA,
};

}  // namespace

struct CsvReader::Impl {
    std::string name;
    std::FILE* file{nullptr};
    std::string text;  // in-memory source
    std::size_t textPos{0};
    std::vector<char> buf;
    std::size_t begin{0};
    std::size_t end{0};
    bool eof{false};

    ReaderOptions opts;
    Columns cols;
    std::vector<Role> roles;
    std::vector<std::uint32_t> slot;  // index into hk or extra for HK/EXTRA roles
    std::vector<std::string> headerNames;
    std::vector<double> hkValues;
    std::vector<std::string_view> extraValues;
    double magScale{1.0};
    double lastT{0.0};
    bool haveLast{false};
    std::uint64_t line{0};
    std::uint64_t bytes{0};  // bytes of the lines returned so far (with their '\n')
    std::uint64_t skipped{0};
    std::vector<std::string> messages;

    ~Impl() {
        if (file != nullptr) {
            std::fclose(file);
        }
    }

    std::string where(std::uint64_t l) const { return name + ":" + std::to_string(l) + ": "; }

    std::size_t readSource(char* dst, std::size_t n) {
        if (file != nullptr) {
            return std::fread(dst, 1, n, file);
        }
        const std::size_t k = std::min(n, text.size() - textPos);
        std::memcpy(dst, text.data() + textPos, k);
        textPos += k;
        return k;
    }

    /// The next physical line (without '\n'); 0 = end, 1 = line, -1 = error in `err`.
    int getLine(std::string_view& out, bool& newline, std::string& err) {
        for (;;) {
            const char* b = buf.data() + begin;
            const auto* nl = static_cast<const char*>(std::memchr(b, '\n', end - begin));
            if (nl != nullptr) {
                out = std::string_view(b, static_cast<std::size_t>(nl - b));
                begin += out.size() + 1;
                bytes += out.size() + 1;
                newline = true;
                ++line;
                return 1;
            }
            if (eof) {
                if (begin < end) {
                    out = std::string_view(b, end - begin);
                    begin = end;
                    bytes += out.size();
                    newline = false;
                    ++line;
                    return 1;
                }
                return 0;
            }
            if (begin > 0) {
                std::memmove(buf.data(), buf.data() + begin, end - begin);
                end -= begin;
                begin = 0;
            }
            if (end == buf.size()) {
                err = where(line + 1) + "row longer than " + std::to_string(buf.size()) + " bytes";
                return -1;
            }
            const std::size_t got = readSource(buf.data() + end, buf.size() - end);
            if (got == 0) {
                if (file != nullptr && std::ferror(file) != 0) {
                    err = where(line + 1) + "read error";
                    return -1;
                }
                eof = true;
            }
            end += got;
        }
    }

    Result<void> parseHeader() {
        std::string_view hdr;
        bool newline = false;
        std::string err;
        int got = 0;
        do {
            got = getLine(hdr, newline, err);
            if (got < 0) {
                return fail(ErrorCode::IO_ERROR, err);
            }
            if (got == 0) {
                return fail(ErrorCode::CORRUPT, name + ":1: empty file: no header row");
            }
        } while (trimField(hdr).empty());
        if (hdr.size() >= 3 && std::memcmp(hdr.data(), "\xEF\xBB\xBF", 3) == 0) {
            hdr.remove_prefix(3);  // UTF-8 byte order mark
        }
        const std::string at = where(line);
        std::size_t pos = 0;
        for (;;) {
            const std::size_t comma = hdr.find(',', pos);
            headerNames.emplace_back(trimField(
                hdr.substr(pos, comma == std::string_view::npos ? hdr.npos : comma - pos)));
            if (comma == std::string_view::npos) {
                break;
            }
            pos = comma + 1;
        }
        for (std::size_t i = 0; i < headerNames.size(); ++i) {
            if (headerNames[i].empty()) {
                return fail(ErrorCode::CORRUPT,
                            at + "empty column name at position " + std::to_string(i + 1));
            }
            for (std::size_t j = 0; j < i; ++j) {
                if (headerNames[j] == headerNames[i]) {
                    return fail(ErrorCode::CORRUPT, at + "duplicate column " + headerNames[i]);
                }
            }
        }
        bool haveTime = false;
        int groupSeen[4] = {0, 0, 0, 0};
        bool magSeen[3] = {false, false, false};
        std::string magSuffix;
        bool magSuffixSet = false;
        roles.resize(headerNames.size());
        slot.assign(headerNames.size(), 0);
        for (std::size_t i = 0; i < headerNames.size(); ++i) {
            const std::string& n = headerNames[i];
            if (n == "t_unix_s" || n == "time_utc") {
                if (haveTime) {
                    return fail(ErrorCode::CORRUPT,
                                at + "two time columns (use one of t_unix_s, time_utc)");
                }
                haveTime = true;
                cols.time = n == "t_unix_s" ? TimeColumn::UNIX_S : TimeColumn::ISO_UTC;
                roles[i] = n == "t_unix_s" ? Role::TIME_UNIX : Role::TIME_ISO;
                continue;
            }
            bool matched = false;
            for (std::size_t g = 0; g < 4 && !matched; ++g) {
                for (std::size_t k = 0; k < 3; ++k) {
                    if (n == POSITION_GROUPS[g].names[k]) {
                        groupSeen[g] |= 1 << k;
                        roles[i] = static_cast<Role>(static_cast<int>(Role::POS0) + k);
                        matched = true;
                        break;
                    }
                }
            }
            if (matched) {
                continue;
            }
            if (n.size() >= 5 && n.compare(0, 4, "mag_") == 0 &&
                (n[4] == 'x' || n[4] == 'y' || n[4] == 'z') && (n.size() == 5 || n[5] == '_')) {
                const std::size_t axis = static_cast<std::size_t>(n[4] - 'x');
                const std::string suffix = n.size() == 5 ? std::string() : n.substr(6);
                if (magSuffixSet && suffix != magSuffix) {
                    return fail(ErrorCode::CORRUPT, at + "mag columns disagree on the unit: " + n +
                                                        " vs mag_*" +
                                                        (magSuffix.empty() ? "" : "_" + magSuffix));
                }
                magSuffix = suffix;
                magSuffixSet = true;
                magSeen[axis] = true;
                roles[i] = static_cast<Role>(static_cast<int>(Role::MAG0) + axis);
                continue;
            }
            if (n == "payload_current_a") {
                roles[i] = Role::PAYLOAD;
                cols.hasPayloadCurrent = true;
            } else if (n == "eclipse") {
                roles[i] = Role::ECLIPSE;
                cols.hasEclipse = true;
            } else if (n == "temp_c") {
                roles[i] = Role::TEMP;
                cols.hasTemp = true;
            } else if (n.compare(0, 3, "hk_") == 0) {
                roles[i] = Role::HK;
                slot[i] = static_cast<std::uint32_t>(cols.hk.size());
                cols.hk.push_back(n);
            } else {
                roles[i] = Role::EXTRA;
                slot[i] = static_cast<std::uint32_t>(cols.extra.size());
                cols.extra.push_back(n);
            }
        }
        if (!haveTime) {
            return fail(ErrorCode::CORRUPT, at + "missing time column (t_unix_s or time_utc)");
        }
        int groups = 0;
        std::string seenNames;
        for (std::size_t g = 0; g < 4; ++g) {
            if (groupSeen[g] != 0) {
                ++groups;
                seenNames += (seenNames.empty() ? "" : " and ") +
                             std::string(POSITION_GROUPS[g].names[0]).substr(0, 4) + "...";
                cols.frame = POSITION_GROUPS[g].frame;
            }
        }
        if (groups > 1) {
            return fail(ErrorCode::CORRUPT, at + "mixed position frames: " + seenNames +
                                                " (a file has exactly one position group)");
        }
        if (groups == 0) {
            return fail(ErrorCode::CORRUPT,
                        at + "missing position columns (one group of eci_x_m,eci_y_m,eci_z_m | "
                             "teme_x_m,... | ecef_x_m,... | lat_deg,lon_deg,alt_m)");
        }
        for (std::size_t g = 0; g < 4; ++g) {
            for (std::size_t k = 0; k < 3 && groupSeen[g] != 0; ++k) {
                if ((groupSeen[g] & (1 << k)) == 0) {
                    return fail(ErrorCode::CORRUPT,
                                at + "missing column " + POSITION_GROUPS[g].names[k]);
                }
            }
        }
        for (std::size_t k = 0; k < 3; ++k) {
            if (!magSeen[k]) {
                return fail(ErrorCode::CORRUPT, at + "missing column mag_" +
                                                    std::string(1, static_cast<char>('x' + k)) +
                                                    (magSuffix.empty() ? "" : "_" + magSuffix));
            }
        }
        if (magSuffix.empty()) {
            cols.magUnit = opts.magUnit;
        } else {
            auto unit = parseMagUnit(magSuffix);
            if (!unit) {
                return fail(ErrorCode::CORRUPT,
                            at + unit.error().message + " in column mag_x_" + magSuffix);
            }
            cols.magUnit = *unit;
        }
        magScale = nanoteslaPer(cols.magUnit);
        hkValues.assign(cols.hk.size(), NOT_GIVEN);
        extraValues.assign(cols.extra.size(), std::string_view());
        return {};
    }

    /// The general parse of field `i` (text `f`, without its comma) into `out`, `t`, `haveT`:
    /// what the fast path in parseRow did not take, with the messages.
    bool parseField(std::size_t i, std::string_view f, Sample& out, double& t, bool& haveT,
                    std::string& err) {
        const Role role = roles[i];
        switch (role) {
            case Role::TIME_UNIX:
                if (!parseDouble(f, t) || !std::isfinite(t)) {
                    err = "bad t_unix_s '" + std::string(trimField(f)) + "'";
                    return false;
                }
                haveT = true;
                break;
            case Role::TIME_ISO: {
                // lib/core's parser, as for `magcal field --time`: offsets, and 23:59:60
                // only at the end of a day that has a leap second.
                auto iso = time::parseIso8601(trimField(f));
                if (!iso) {
                    err =
                        "bad time_utc '" + std::string(trimField(f)) + "': " + iso.error().message;
                    return false;
                }
                t = *iso;
                haveT = true;
                break;
            }
            case Role::POS0:
            case Role::POS1:
            case Role::POS2: {
                const auto k =
                    static_cast<std::size_t>(role) - static_cast<std::size_t>(Role::POS0);
                if (!parseDouble(f, out.pos[k])) {
                    err = "bad " + headerNames[i] + " '" + std::string(trimField(f)) + "'";
                    return false;
                }
                break;
            }
            case Role::MAG0:
            case Role::MAG1:
            case Role::MAG2: {
                const auto k =
                    static_cast<std::size_t>(role) - static_cast<std::size_t>(Role::MAG0);
                double v = 0.0;
                if (!parseDouble(f, v)) {
                    err = "bad " + headerNames[i] + " '" + std::string(trimField(f)) + "'";
                    return false;
                }
                out.mag_nT[k] = v * magScale;
                break;
            }
            case Role::PAYLOAD:
                out.payloadCurrent_A = NOT_GIVEN;
                if (!trimField(f).empty() && !parseDouble(f, out.payloadCurrent_A)) {
                    err = "bad payload_current_a '" + std::string(trimField(f)) + "'";
                    return false;
                }
                break;
            case Role::ECLIPSE: {
                const std::string_view v = trimField(f);
                if (v.empty()) {
                    out.eclipse = -1;
                } else if (v == "0" || v == "1") {
                    out.eclipse = v[0] - '0';
                } else {
                    err = "bad eclipse '" + std::string(v) + "' (expected 0 or 1)";
                    return false;
                }
                break;
            }
            case Role::TEMP:
                out.temp_C = NOT_GIVEN;
                if (!trimField(f).empty() && !parseDouble(f, out.temp_C)) {
                    err = "bad temp_c '" + std::string(trimField(f)) + "'";
                    return false;
                }
                break;
            case Role::HK: {
                double& v = hkValues[slot[i]];
                v = NOT_GIVEN;
                if (!trimField(f).empty() && !parseDouble(f, v)) {
                    err = "bad " + headerNames[i] + " '" + std::string(trimField(f)) + "'";
                    return false;
                }
                break;
            }
            case Role::EXTRA:
                extraValues[slot[i]] = trimField(f);
                break;
        }
        return true;
    }

    /// Parse one line into `out`; on failure set `err` (without the location prefix).
    bool parseRow(std::string_view row, bool newline, Sample& out, std::string& err) {
        const std::size_t ncols = roles.size();
        const char* p = row.data();
        const char* const e = p + row.size();
        std::size_t i = 0;
        bool haveT = false;
        double t = 0.0;
        for (;; ++i) {
            // Fast path for the numeric columns (time, position, field: 7 of a typical row's
            // 8): parseFloat straight from the row, and the field ends where the number does. Taken
            // only when that is exactly what parseDouble(trimField(field)) would accept (no leading
            // blank or '+', the number ends at the comma or the row's end); anything else goes the
            // general way below, with its messages.
            if (i < ncols && p < e && *p != ' ' && *p != '\t' && *p != '+') {
                const Role r = roles[i];
                const bool numeric = r == Role::TIME_UNIX || r == Role::POS0 || r == Role::POS1 ||
                                     r == Role::POS2 || r == Role::MAG0 || r == Role::MAG1 ||
                                     r == Role::MAG2;
                double v = 0.0;
                if (numeric) {
                    const auto [ptr, ec] = detail::parseFloat(p, e, v);
                    if (ec == std::errc() && (ptr == e || *ptr == ',') &&
                        (r != Role::TIME_UNIX || std::isfinite(v))) {
                        if (r == Role::TIME_UNIX) {
                            t = v;
                            haveT = true;
                        } else if (r == Role::POS0 || r == Role::POS1 || r == Role::POS2) {
                            out.pos[static_cast<std::size_t>(r) -
                                    static_cast<std::size_t>(Role::POS0)] = v;
                        } else {
                            out.mag_nT[static_cast<std::size_t>(r) -
                                       static_cast<std::size_t>(Role::MAG0)] = v * magScale;
                        }
                        if (ptr == e) {
                            break;
                        }
                        p = ptr + 1;
                        continue;
                    }
                }
            }
            const auto* c =
                static_cast<const char*>(std::memchr(p, ',', static_cast<std::size_t>(e - p)));
            const char* fe = c != nullptr ? c : e;
            if (i >= ncols) {
                // count the rest for the message
                std::size_t n = i + 1;
                for (const char* q = fe; q < e; ++q) {
                    n += *q == ',' ? 1 : 0;
                }
                err = std::to_string(n) + " fields, the header has " + std::to_string(ncols);
                return false;
            }
            const std::string_view f(p, static_cast<std::size_t>(fe - p));
            if (!parseField(i, f, out, t, haveT, err)) {
                return false;
            }
            if (c == nullptr) {
                break;
            }
            p = c + 1;
        }
        if (i + 1 != ncols) {
            err = std::to_string(i + 1) + " fields, the header has " + std::to_string(ncols);
            if (!newline) {
                err = "truncated row at end of file (" + err + ", no final newline)";
            }
            return false;
        }
        if (!haveT) {
            err = "no time";
            return false;
        }
        if (haveLast && !(t > lastT)) {
            char buf1[64];
            char buf2[64];
            auto r1 = std::to_chars(buf1, buf1 + sizeof buf1, t);
            auto r2 = std::to_chars(buf2, buf2 + sizeof buf2, lastT);
            err = "time not increasing: " + std::string(buf1, r1.ptr) + " s after " +
                  std::string(buf2, r2.ptr) + " s";
            return false;
        }
        if (!cols.hasPayloadCurrent) {
            out.payloadCurrent_A = NOT_GIVEN;
        }
        if (!cols.hasEclipse) {
            out.eclipse = -1;
        }
        if (!cols.hasTemp) {
            out.temp_C = NOT_GIVEN;
        }
        out.t_unix_s = t;
        lastT = t;
        haveLast = true;
        out.hk = hkValues;
        out.extra = extraValues;
        out.line = line;
        return true;
    }
};

CsvReader::CsvReader(std::unique_ptr<Impl> impl) noexcept : m_impl(std::move(impl)) {}
CsvReader::CsvReader(CsvReader&&) noexcept = default;
CsvReader& CsvReader::operator=(CsvReader&&) noexcept = default;
CsvReader::~CsvReader() = default;

Result<CsvReader> CsvReader::open(const std::filesystem::path& path, const ReaderOptions& opts) {
    auto impl = std::make_unique<Impl>();
    impl->name = path.string();
    impl->opts = opts;
    impl->file = std::fopen(path.c_str(), "rb");
    if (impl->file == nullptr) {
        return fail(ErrorCode::NOT_FOUND, path.string() + ": cannot open: " + std::strerror(errno));
    }
    impl->buf.resize(std::max<std::size_t>(opts.chunkBytes, 256));
    if (auto r = impl->parseHeader(); !r) {
        return tl::unexpected(r.error());
    }
    return CsvReader(std::move(impl));
}

Result<CsvReader> CsvReader::fromString(std::string text, const ReaderOptions& opts,
                                        std::string name) {
    auto impl = std::make_unique<Impl>();
    impl->name = std::move(name);
    impl->opts = opts;
    impl->text = std::move(text);
    impl->buf.resize(std::max<std::size_t>(opts.chunkBytes, 256));
    if (auto r = impl->parseHeader(); !r) {
        return tl::unexpected(r.error());
    }
    return CsvReader(std::move(impl));
}

const Columns& CsvReader::columns() const noexcept {
    return m_impl->cols;
}
std::uint64_t CsvReader::skippedRows() const noexcept {
    return m_impl->skipped;
}
const std::vector<std::string>& CsvReader::skippedMessages() const noexcept {
    return m_impl->messages;
}
std::uint64_t CsvReader::bytesRead() const noexcept {
    return m_impl->bytes;
}

std::uint64_t CsvReader::linesRead() const noexcept {
    return m_impl->line;
}

Result<bool> CsvReader::next(Sample& out) {
    Impl& im = *m_impl;
    std::string_view row;
    bool newline = false;
    std::string err;
    for (;;) {
        const int got = im.getLine(row, newline, err);
        if (got < 0) {
            return fail(ErrorCode::IO_ERROR, err);
        }
        if (got == 0) {
            return false;
        }
        if (!row.empty() && row.back() == '\r') {
            row.remove_suffix(1);
        }
        if (row.empty()) {
            continue;  // blank lines (e.g. a trailing one) carry no sample
        }
        if (im.parseRow(row, newline, out, err)) {
            return true;
        }
        std::string msg = im.where(im.line) + err;
        if (im.opts.strict) {
            return fail(ErrorCode::CORRUPT, std::move(msg));
        }
        ++im.skipped;
        if (im.messages.size() < im.opts.maxKeptMessages) {
            im.messages.push_back(std::move(msg));
        }
    }
}

}  // namespace magcal::telemetry
