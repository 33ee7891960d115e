/// @file coefficient_import.cpp
/// @brief NOAA .COF / IAGA .SHC parsing and GeographicLib .wmm / .wmm.cof serialisation.

#include "field/coefficient_import.hpp"

#include <algorithm>
#include <bit>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <map>
#include <optional>
#include <utility>

#include "field/reference_field.hpp"

namespace magcal::field {

namespace {

/// A line of text with its 1-based number.
struct Line {
    std::size_t number;
    std::string_view text;
};

std::vector<Line> splitLines(std::string_view text) {
    std::vector<Line> lines;
    std::size_t number = 0;
    while (!text.empty()) {
        const std::size_t eol = text.find('\n');
        std::string_view line = text.substr(0, eol);
        if (!line.empty() && line.back() == '\r') {
            line.remove_suffix(1);
        }
        lines.push_back({++number, line});
        if (eol == std::string_view::npos) {
            break;
        }
        text.remove_prefix(eol + 1);
    }
    return lines;
}

std::vector<std::string_view> tokens(std::string_view line) {
    std::vector<std::string_view> out;
    std::size_t i = 0;
    while (i < line.size()) {
        while (i < line.size() && (line[i] == ' ' || line[i] == '\t' || line[i] == '\v' ||
                                   line[i] == '\f' || line[i] == '\r')) {
            ++i;
        }
        const std::size_t start = i;
        while (i < line.size() && !(line[i] == ' ' || line[i] == '\t' || line[i] == '\v' ||
                                    line[i] == '\f' || line[i] == '\r')) {
            ++i;
        }
        if (i > start) {
            out.push_back(line.substr(start, i - start));
        }
    }
    return out;
}

bool isBlank(std::string_view line) {
    return tokens(line).empty();
}

std::optional<double> toDouble(std::string_view s) {
    if (!s.empty() && s.front() == '+') {
        s.remove_prefix(1);
    }
    double v = 0.0;
    const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
    if (ec != std::errc() || ptr != s.data() + s.size() || !std::isfinite(v)) {
        return std::nullopt;
    }
    return v;
}

std::optional<int> toInt(std::string_view s) {
    if (!s.empty() && s.front() == '+') {
        s.remove_prefix(1);
    }
    int v = 0;
    const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
    if (ec != std::errc() || ptr != s.data() + s.size()) {
        return std::nullopt;
    }
    return v;
}

std::string fmt(double v) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.10g", v);
    return buf;
}

tl::unexpected<Error> corrupt(std::string_view file, std::size_t line, const std::string& what) {
    return tl::unexpected<Error>(
        Error{ErrorCode::CORRUPT, std::string(file) + ":" + std::to_string(line) + ": " + what});
}

/// Index of C(n, m) / S(n, m) in GeographicLib's m-major storage for degree N.
std::size_t cIndex(int N, int n, int m) {
    const auto uN = static_cast<std::size_t>(N);
    const auto um = static_cast<std::size_t>(m);
    return um * (uN + 1) - um * (um - 1) / 2 + static_cast<std::size_t>(n - m);
}
std::size_t sIndex(int N, int n, int m) {
    const auto uN = static_cast<std::size_t>(N);
    const auto k = static_cast<std::size_t>(m - 1);
    return k * (uN + 1) - k * (k + 1) / 2 + static_cast<std::size_t>(n - m);
}
std::size_t cCount(int N) {
    const auto u = static_cast<std::size_t>(N);
    return (u + 1) * (u + 2) / 2;
}
std::size_t sCount(int N) {
    const auto u = static_cast<std::size_t>(N);
    return u * (u + 1) / 2;
}

/// (n, m) → (g, h) for one epoch or the SV.
using CoefMap = std::map<std::pair<int, int>, std::pair<double, double>>;

CoefficientSet buildSet(const CoefMap& coefs, int degree) {
    CoefficientSet set;
    set.degree = degree;
    set.C.assign(cCount(degree), 0.0);
    set.S.assign(sCount(degree), 0.0);
    for (const auto& [nm, gh] : coefs) {
        const auto [n, m] = nm;
        if (n > degree) {
            continue;
        }
        set.C[cIndex(degree, n, m)] = gh.first;
        if (m > 0) {
            set.S[sIndex(degree, n, m)] = gh.second;
        }
    }
    return set;
}

int largestNonzeroDegree(const CoefMap& coefs) {
    int degree = 0;
    for (const auto& [nm, gh] : coefs) {
        if (gh.first != 0.0 || gh.second != 0.0) {
            degree = std::max(degree, nm.first);
        }
    }
    return degree;
}

std::string lower(std::string_view s) {
    std::string out(s);
    for (char& c : out) {
        if (c >= 'A' && c <= 'Z') {
            c = static_cast<char>(c - 'A' + 'a');
        }
    }
    return out;
}
std::string upper(std::string_view s) {
    std::string out(s);
    for (char& c : out) {
        if (c >= 'a' && c <= 'z') {
            c = static_cast<char>(c - 'a' + 'A');
        }
    }
    return out;
}

std::string_view fileStem(std::string_view fileName) {
    const std::size_t slash = fileName.find_last_of('/');
    if (slash != std::string_view::npos) {
        fileName.remove_prefix(slash + 1);
    }
    const std::size_t dot = fileName.find_last_of('.');
    return dot == std::string_view::npos || dot == 0 ? fileName : fileName.substr(0, dot);
}

std::string_view baseName(std::string_view fileName) {
    const std::size_t slash = fileName.find_last_of('/');
    return slash == std::string_view::npos ? fileName : fileName.substr(slash + 1);
}

/// An exact decimal: value = mantissa · 10^-scale.
struct Decimal {
    long long mantissa{0};
    int scale{0};
};

/// Parses `[-+]digits[.digits]` exactly; nullopt for anything else (exponents, too many digits).
std::optional<Decimal> toDecimal(std::string_view s) {
    bool negative = false;
    if (!s.empty() && (s.front() == '-' || s.front() == '+')) {
        negative = s.front() == '-';
        s.remove_prefix(1);
    }
    Decimal d;
    bool point = false;
    int digits = 0;
    for (char c : s) {
        if (c == '.' && !point) {
            point = true;
        } else if (c >= '0' && c <= '9') {
            if (++digits > 17) {
                return std::nullopt;
            }
            d.mantissa = d.mantissa * 10 + (c - '0');
            if (point) {
                ++d.scale;
            }
        } else {
            return std::nullopt;
        }
    }
    if (digits == 0) {
        return std::nullopt;
    }
    if (negative) {
        d.mantissa = -d.mantissa;
    }
    return d;
}

long long pow10(int k) {
    long long p = 1;
    for (int i = 0; i < k; ++i) {
        p *= 10;
    }
    return p;
}

/// Nearest double to a decimal.
double toNearestDouble(const Decimal& d) {
    const bool negative = d.mantissa < 0;
    std::string digits = std::to_string(negative ? -d.mantissa : d.mantissa);
    if (d.scale > 0) {
        const auto scale = static_cast<std::size_t>(d.scale);
        if (digits.size() <= scale) {
            digits = std::string(scale - digits.size() + 1, '0') + digits;
        }
        // Built by concatenation: GCC 12 gives a false -Wrestrict for insert() at -O3.
        digits =
            digits.substr(0, digits.size() - scale) + "." + digits.substr(digits.size() - scale);
    }
    double v = 0.0;
    std::from_chars(digits.data(), digits.data() + digits.size(), v);
    return negative ? -v : v;
}

/// (b − a) / dt, exactly in decimal when dt is a whole number dividing 1000; else in double.
double decimalRate(std::string_view aText, std::string_view bText, double dt) {
    const auto a = toDecimal(aText);
    const auto b = toDecimal(bText);
    const double dtRound = std::round(dt);
    if (a && b && dtRound == dt && dtRound >= 1.0 && dtRound <= 1000.0) {
        const auto div = static_cast<long long>(dtRound);
        for (int j = 0; j <= 3; ++j) {
            if (pow10(j) % div == 0) {
                // 17 digits each fit a long long, but aligning the scales or the division's
                // factor may not: then the double arithmetic below.
                const int scale = std::max(a->scale, b->scale);
                long long bs = 0, as = 0, diff = 0, q = 0;
                if (scale + j <= 18 &&
                    !__builtin_mul_overflow(b->mantissa, pow10(scale - b->scale), &bs) &&
                    !__builtin_mul_overflow(a->mantissa, pow10(scale - a->scale), &as) &&
                    !__builtin_sub_overflow(bs, as, &diff) &&
                    !__builtin_mul_overflow(diff, pow10(j) / div, &q) &&
                    q != std::numeric_limits<long long>::min()) {
                    return toNearestDouble(Decimal{q, scale + j});
                }
                break;
            }
        }
    }
    return (*toDouble(bText) - *toDouble(aText)) / dt;
}

/// "11/13/2024" → "2024-11-13"; empty when the text is not a date.
std::string usDateToIso(std::string_view s) {
    const auto p1 = s.find('/');
    const auto p2 = s.rfind('/');
    if (p1 == std::string_view::npos || p2 == p1) {
        return {};
    }
    const auto mm = toInt(s.substr(0, p1));
    const auto dd = toInt(s.substr(p1 + 1, p2 - p1 - 1));
    const auto yy = toInt(s.substr(p2 + 1));
    if (!mm || !dd || !yy || *mm < 1 || *mm > 12 || *dd < 1 || *dd > 31 || *yy < 1000 ||
        *yy > 9999) {
        return {};
    }
    char buf[16];
    std::snprintf(buf, sizeof buf, "%04d-%02d-%02d", *yy, *mm, *dd);
    return buf;
}

}  // namespace

Result<ImportedModel> parseWmmCof(std::string_view text, std::string_view fileName) {
    const auto lines = splitLines(text);
    std::size_t i = 0;
    while (i < lines.size() && isBlank(lines[i].text)) {
        ++i;
    }
    if (i == lines.size()) {
        return corrupt(fileName, 1, "empty file: expected the header 'EPOCH MODEL MM/DD/YYYY'");
    }
    const auto header = tokens(lines[i].text);
    const auto epoch = header.size() >= 2 ? toDouble(header[0]) : std::nullopt;
    if (!epoch || *epoch < 1000.0 || *epoch > 9999.0) {
        return corrupt(fileName, lines[i].number,
                       "expected the header 'EPOCH MODEL MM/DD/YYYY', got '" +
                           std::string(lines[i].text) + "'");
    }
    ImportedModel model;
    model.sourceFile = std::string(baseName(fileName));
    model.sourceHeader = std::string(lines[i].text);
    model.epoch_year = *epoch;
    model.deltaEpoch_year = 5.0;
    model.minTime_year = *epoch;
    model.maxTime_year = *epoch + 5.0;
    model.minHeight_m = -1000.0;
    model.maxHeight_m = 850000.0;
    model.numModels = 1;
    model.url = "https://www.ncei.noaa.gov/products/world-magnetic-model";
    model.publisher = "National Oceanic and Atmospheric Administration";
    if (header.size() >= 3) {
        model.releaseDate = usDateToIso(header[2]);
    }

    // Model token "WMM-2025", "WMM-2015v2", "WMMHR-2025" → name, ID and description.
    // A token without a dash splits after its third character ("WMM2025"); a shorter one is
    // all prefix.
    const std::string token(header[1]);
    const std::size_t dash = token.find('-');
    const std::size_t cut =
        dash == std::string::npos ? std::min<std::size_t>(3, token.size()) : dash;
    std::string prefix = upper(token.substr(0, cut));
    std::string rest =
        token.substr(std::min(token.size(), dash == std::string::npos ? cut : cut + 1));
    std::string name = lower(prefix + rest);
    std::erase_if(name, [](char c) {
        return !(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.');
    });
    model.name = name;
    std::string year = rest.substr(0, std::min<std::size_t>(4, rest.size()));
    char version = 'A';
    if (const std::size_t v = lower(rest).find('v'); v != std::string::npos) {
        const auto vn = toInt(rest.substr(v + 1));
        if (vn && *vn >= 1 && *vn <= 26) {
            version = static_cast<char>('A' + *vn - 1);
        }
    }
    std::string id = prefix + year + version;
    if (id.size() > 8 && year.size() == 4) {
        id = prefix + year.substr(2) + version;
    }
    if (id.size() > 8) {
        id = id.substr(0, 7) + version;
    }
    if (id.size() < 8) {
        id = id.substr(0, id.size() - 1) + std::string(8 - id.size(), '-') + version;
    }
    model.id = id;
    std::string release = rest;  // "2015v2" -> "2015, version 2"
    if (const std::size_t v = lower(rest).find('v'); v != std::string::npos && v > 0) {
        release = rest.substr(0, v) + ", version " + rest.substr(v + 1);
    }
    if (prefix == "WMMHR") {
        model.description = "World Magnetic Model High Resolution " + release;
        model.url = "https://www.ncei.noaa.gov/products/world-magnetic-model-high-resolution";
    } else if (prefix == "WMM") {
        model.description = "World Magnetic Model " + release;
    } else {
        model.description = token;
    }

    CoefMap main;
    CoefMap sv;
    int degree = 0;
    bool ended = false;
    for (++i; i < lines.size(); ++i) {
        const auto& line = lines[i];
        if (isBlank(line.text)) {
            continue;
        }
        const auto tk = tokens(line.text);
        if (tk.size() == 1 && tk[0].size() >= 4 &&
            tk[0].find_first_not_of('9') == std::string_view::npos) {
            ended = true;
            break;
        }
        if (tk.size() != 6) {
            return corrupt(
                fileName, line.number,
                "expected 'n m g h dg dh' (6 fields), got '" + std::string(line.text) + "'");
        }
        const auto n = toInt(tk[0]);
        const auto m = toInt(tk[1]);
        if (!n || !m || *n < 1 || *n > 2000 || *m < 0 || *m > *n) {
            return corrupt(fileName, line.number,
                           "bad degree/order '" + std::string(tk[0]) + " " + std::string(tk[1]) +
                               "' (need 1 <= n <= 2000, 0 <= m <= n)");
        }
        double v[4];
        for (std::size_t k = 0; k < 4; ++k) {
            const auto d = toDouble(tk[k + 2]);
            if (!d) {
                return corrupt(fileName, line.number,
                               "bad number '" + std::string(tk[k + 2]) + "' in field " +
                                   std::to_string(k + 3));
            }
            v[k] = *d;
        }
        for (std::size_t k = 0; k < 4; ++k) {
            const double limit = k < 2 ? MAX_COEFFICIENT_nT : MAX_SECULAR_VARIATION_nT_per_yr;
            if (!(std::fabs(v[k]) <= limit)) {
                return corrupt(fileName, line.number,
                               std::string(k < 2 ? "coefficient " : "secular variation ") +
                                   std::string(tk[k + 2]) + (k < 2 ? " nT" : " nT/yr") +
                                   " in field " + std::to_string(k + 3) + " exceeds " + fmt(limit) +
                                   " in magnitude");
            }
        }
        if (*m == 0 && (v[1] != 0.0 || v[3] != 0.0)) {
            return corrupt(fileName, line.number,
                           "h or dh is nonzero for m = 0 ('" + std::string(line.text) + "')");
        }
        const auto key = std::make_pair(*n, *m);
        if (main.count(key) != 0) {
            return corrupt(
                fileName, line.number,
                "duplicate coefficient n=" + std::to_string(*n) + " m=" + std::to_string(*m));
        }
        main[key] = {v[0], v[1]};
        sv[key] = {v[2], v[3]};
        degree = std::max(degree, *n);
    }
    if (!ended) {
        return corrupt(fileName, lines.empty() ? 1 : lines.back().number,
                       "missing the closing line of 9s (file truncated?)");
    }
    if (degree == 0) {
        return corrupt(fileName, lines[i].number, "no coefficients before the closing line");
    }
    for (int n = 1; n <= degree; ++n) {
        for (int m = 0; m <= n; ++m) {
            if (main.count({n, m}) == 0) {
                return corrupt(fileName, lines[i].number,
                               "coefficient n=" + std::to_string(n) + " m=" + std::to_string(m) +
                                   " is missing (degree " + std::to_string(degree) + ")");
            }
        }
    }
    model.sets.push_back(buildSet(main, degree));
    model.sets.push_back(buildSet(sv, degree));
    return model;
}

Result<ImportedModel> parseIagaShc(std::string_view text, std::string_view fileName) {
    const auto lines = splitLines(text);
    std::size_t i = 0;
    std::string firstComment;
    auto skip = [&] {
        while (i < lines.size() &&
               (isBlank(lines[i].text) || tokens(lines[i].text).front().front() == '#')) {
            if (firstComment.empty() && !isBlank(lines[i].text)) {
                std::string_view c = lines[i].text;
                c.remove_prefix(c.find('#') + 1);
                while (!c.empty() && (c.front() == ' ' || c.front() == '\t')) {
                    c.remove_prefix(1);
                }
                while (!c.empty() && (c.back() == ' ' || c.back() == '\t')) {
                    c.remove_suffix(1);
                }
                firstComment = std::string(c);
            }
            ++i;
        }
    };
    skip();
    if (i == lines.size()) {
        return corrupt(fileName, 1, "no header line 'NMIN NMAX NTIMES ORDER STEPS TSTART TEND'");
    }
    const auto hdr = tokens(lines[i].text);
    const auto nmax = hdr.size() >= 3 ? toInt(hdr[1]) : std::nullopt;
    const auto ntimes = hdr.size() >= 3 ? toInt(hdr[2]) : std::nullopt;
    if (hdr.size() < 3 || !toInt(hdr[0]) || !nmax || !ntimes || *nmax < 1 || *nmax > 2000 ||
        *ntimes < 2 || *ntimes > 1000) {
        return corrupt(fileName, lines[i].number,
                       "expected 'NMIN NMAX NTIMES ORDER STEPS TSTART TEND', got '" +
                           std::string(lines[i].text) + "'");
    }
    const std::size_t nt = static_cast<std::size_t>(*ntimes);
    ++i;
    skip();
    if (i == lines.size()) {
        return corrupt(fileName, lines.back().number, "missing the line of epochs");
    }
    const auto epochTokens = tokens(lines[i].text);
    std::vector<double> epochs;
    for (auto t : epochTokens) {
        const auto d = toDouble(t);
        if (!d || *d < 1000.0 || *d > 9999.0) {
            return corrupt(fileName, lines[i].number,
                           "bad epoch '" + std::string(t) + "' (a year in [1000, 9999])");
        }
        epochs.push_back(*d);
    }
    if (epochs.size() != nt) {
        return corrupt(
            fileName, lines[i].number,
            "expected " + std::to_string(nt) + " epochs, got " + std::to_string(epochs.size()));
    }
    const double step = epochs[1] - epochs[0];
    for (std::size_t k = 1; k < nt; ++k) {
        const double d = epochs[k] - epochs[k - 1];
        if (!(d > 0.0) || (k + 1 < nt && std::fabs(d - step) > 1e-9)) {
            return corrupt(fileName, lines[i].number,
                           "epochs must increase with a constant step (GeographicLib's "
                           "DeltaEpoch); " +
                               fmt(epochs[k - 1]) + " -> " + fmt(epochs[k]));
        }
    }
    ++i;
    // Texts per (n, m): g and h columns.
    std::map<std::pair<int, int>,
             std::pair<std::vector<std::string_view>, std::vector<std::string_view>>>
        rows;
    for (; i < lines.size(); ++i) {
        const auto& line = lines[i];
        if (isBlank(line.text) || tokens(line.text).front().front() == '#') {
            continue;
        }
        const auto tk = tokens(line.text);
        if (tk.size() != nt + 2) {
            return corrupt(fileName, line.number,
                           "expected 'n m' and " + std::to_string(nt) + " values, got " +
                               std::to_string(tk.size()) + " fields");
        }
        const auto n = toInt(tk[0]);
        const auto m = toInt(tk[1]);
        if (!n || !m || *n < 1 || *n > *nmax || std::abs(*m) > *n) {
            return corrupt(
                fileName, line.number,
                "bad degree/order '" + std::string(tk[0]) + " " + std::string(tk[1]) + "'");
        }
        for (std::size_t k = 2; k < tk.size(); ++k) {
            const auto v = toDouble(tk[k]);
            if (!v) {
                return corrupt(fileName, line.number, "bad number '" + std::string(tk[k]) + "'");
            }
            if (!(std::fabs(*v) <= MAX_COEFFICIENT_nT)) {
                return corrupt(fileName, line.number,
                               "coefficient " + std::string(tk[k]) + " nT exceeds " +
                                   fmt(MAX_COEFFICIENT_nT) + " in magnitude");
            }
        }
        std::vector<std::string_view> values(tk.begin() + 2, tk.end());
        auto& entry = rows[{*n, std::abs(*m)}];
        const bool isH = *m < 0 || (*m > 0 && !entry.first.empty());
        auto& slot = isH ? entry.second : entry.first;
        if (!slot.empty() || (*m == 0 && !entry.first.empty())) {
            return corrupt(
                fileName, line.number,
                "duplicate coefficient n=" + std::to_string(*n) + " m=" + std::to_string(*m));
        }
        slot = std::move(values);
    }
    for (int n = 1; n <= *nmax; ++n) {
        for (int m = 0; m <= n; ++m) {
            const auto it = rows.find({n, m});
            if (it == rows.end() || it->second.first.empty() ||
                (m > 0 && it->second.second.empty())) {
                return corrupt(fileName, lines.back().number,
                               std::string("coefficient ") + (m > 0 ? "g/h" : "g") + " n=" +
                                   std::to_string(n) + " m=" + std::to_string(m) + " is missing");
            }
        }
    }

    ImportedModel model;
    const std::string stem(fileStem(fileName));
    model.name = lower(stem);
    std::string id = upper(stem).substr(0, 7);
    while (id.size() < 7) {
        id += '-';
    }
    model.id = id + 'A';
    model.sourceFile = std::string(baseName(fileName));
    model.sourceHeader = firstComment;
    model.url = "https://www.ncei.noaa.gov/products/international-geomagnetic-reference-field";
    model.publisher =
        "International Association of Geomagnetism and Aeronomy (IAGA) Working Group V-MOD";
    if (model.name.rfind("igrf", 0) == 0 && model.name.size() > 4) {
        const std::string gen = model.name.substr(4);
        const auto g = toInt(gen);
        const char* suffix = "th";
        if (g && (*g % 100 < 11 || *g % 100 > 13)) {
            suffix = *g % 10 == 1 ? "st" : *g % 10 == 2 ? "nd" : *g % 10 == 3 ? "rd" : "th";
        }
        model.description =
            "International Geomagnetic Reference Field " + gen + suffix + " Generation";
    } else {
        model.description = firstComment.empty() ? model.name : firstComment;
    }
    model.numModels = static_cast<int>(nt) - 1;
    model.epoch_year = epochs.front();
    model.deltaEpoch_year = nt > 2 ? step : epochs[1] - epochs[0];
    model.minTime_year = epochs.front();
    model.maxTime_year = epochs.back();
    model.minHeight_m = -1000.0;
    model.maxHeight_m = 600000.0;
    for (std::size_t k = 0; k + 1 < nt; ++k) {
        CoefMap coefs;
        for (const auto& [nm, gh] : rows) {
            coefs[nm] = {*toDouble(gh.first[k]), gh.second.empty() ? 0.0 : *toDouble(gh.second[k])};
        }
        model.sets.push_back(buildSet(coefs, largestNonzeroDegree(coefs)));
    }
    const double dt = epochs[nt - 1] - epochs[nt - 2];
    CoefMap sv;
    for (const auto& [nm, gh] : rows) {
        const double g = decimalRate(gh.first[nt - 2], gh.first[nt - 1], dt);
        const double h =
            gh.second.empty() ? 0.0 : decimalRate(gh.second[nt - 2], gh.second[nt - 1], dt);
        if (!(std::fabs(g) <= MAX_SECULAR_VARIATION_nT_per_yr &&
              std::fabs(h) <= MAX_SECULAR_VARIATION_nT_per_yr)) {
            return corrupt(fileName, lines.back().number,
                           "secular variation of n=" + std::to_string(nm.first) +
                               " m=" + std::to_string(nm.second) + " (" + fmt(g) + ", " + fmt(h) +
                               " nT/yr over the last " + fmt(dt) + " yr) exceeds " +
                               fmt(MAX_SECULAR_VARIATION_nT_per_yr) + " in magnitude");
        }
        sv[nm] = {g, h};
    }
    model.sets.push_back(buildSet(sv, largestNonzeroDegree(sv)));
    return model;
}

Result<ImportedModel> parseCoefficientFile(std::string_view text, std::string_view fileName) {
    const std::string ext =
        lower(fileName.substr(std::min(fileName.size(), fileName.find_last_of('.'))));
    if (ext == ".shc") {
        return parseIagaShc(text, fileName);
    }
    if (ext == ".cof") {
        return parseWmmCof(text, fileName);
    }
    // Unknown extension: an SHC file starts with '#' comments.
    const std::size_t first = text.find_first_not_of(" \t\r\n");
    if (first != std::string_view::npos && text[first] == '#') {
        return parseIagaShc(text, fileName);
    }
    return parseWmmCof(text, fileName);
}

Result<void> validate(const ImportedModel& model) {
    auto bad = [&](const std::string& what) {
        return tl::unexpected<Error>(
            Error{ErrorCode::INVALID_ARGUMENT, "model '" + model.name + "': " + what});
    };
    if (!isValidModelName(model.name)) {
        return bad("invalid name (use letters, digits, '_', '-', '.')");
    }
    if (model.id.size() != 8 ||
        !std::all_of(model.id.begin(), model.id.end(), [](char c) { return c > ' ' && c < 127; })) {
        return bad("ID '" + model.id + "' must be exactly 8 printable characters");
    }
    if (model.numModels < 1 || model.sets.size() != static_cast<std::size_t>(model.numModels) + 1) {
        return bad("has " + std::to_string(model.sets.size()) + " coefficient sets for " +
                   std::to_string(model.numModels) + " models (need models + 1)");
    }
    for (const auto& s : model.sets) {
        if (s.degree < 0 || s.C.size() != cCount(s.degree) || s.S.size() != sCount(s.degree)) {
            return bad("a coefficient set does not match its degree " + std::to_string(s.degree));
        }
        const bool isSv = &s == &model.sets.back();
        const double limit = isSv ? MAX_SECULAR_VARIATION_nT_per_yr : MAX_COEFFICIENT_nT;
        for (const auto* values : {&s.C, &s.S}) {
            for (double v : *values) {
                if (!std::isfinite(v)) {
                    return bad("non-finite coefficient");
                }
                if (!(std::fabs(v) <= limit)) {
                    return bad((isSv ? "secular variation " : "coefficient ") + fmt(v) +
                               " exceeds " + fmt(limit) + " in magnitude");
                }
            }
        }
    }
    if (!(model.minTime_year < model.maxTime_year) || !(model.deltaEpoch_year > 0.0) ||
        !(model.minHeight_m < model.maxHeight_m)) {
        return bad("times or heights are not ordered");
    }
    return {};
}

std::string toWmmMetadata(const ImportedModel& model, std::string_view conversionDate) {
    std::string out;
    auto key = [&out](std::string_view k, const std::string& v) {
        if (v.empty()) {
            return;
        }
        out += k;
        out.append(k.size() < 16 ? 16 - k.size() : 1, ' ');
        out += v;
        out += '\n';
    };
    out += "WMMF-2\n";
    out += "# A World Magnetic Model (Format 2) file.  For documentation on the\n";
    out += "# format of this file see\n";
    out += "# https://geographiclib.sourceforge.io/C++/doc/magnetic.html#magneticformat\n";
    key("Name", model.name);
    key("Description", model.description);
    key("URL", model.url);
    key("Publisher", model.publisher);
    key("ReleaseDate", model.releaseDate);
    key("ConversionDate", std::string(conversionDate));
    key("DataVersion", "1");
    key("Radius", "6371200");
    key("NumModels", std::to_string(model.numModels));
    key("NumConstants", "0");
    key("Epoch", fmt(model.epoch_year));
    key("DeltaEpoch", fmt(model.deltaEpoch_year));
    key("MinTime", fmt(model.minTime_year));
    key("MaxTime", fmt(model.maxTime_year));
    key("MinHeight", fmt(model.minHeight_m));
    key("MaxHeight", fmt(model.maxHeight_m));
    key("Normalization", "schmidt");
    key("Type", "linear");
    key("ByteOrder", "little");
    out += "\n# The coefficients are stored in a file obtained by appending \".cof\" to\n";
    out += "# the name of this file.  They were converted by `magcal field import-cof`,\n";
    out += "# without change of value (Schmidt semi-normalised Gauss coefficients\n";
    out += "# g -> C, h -> S, in nT and nT/yr), from " + model.sourceFile + "\n";
    if (!model.sourceHeader.empty()) {
        out += "# whose header is\n#   " + model.sourceHeader + "\n";
    }
    out += "# Degrees of the " + std::to_string(model.sets.size()) + " sets (last is SV):";
    for (const auto& s : model.sets) {
        out += ' ';  // not " " + to_string(): GCC 12 -O3 warns falsely (-Wrestrict)
        out += std::to_string(s.degree);
    }
    out += "\n";
    key("ID", model.id);
    return out;
}

std::string toWmmCof(const ImportedModel& model) {
    std::string out;
    out += model.id;
    auto putInt = [&out](std::int32_t v) {
        const auto u = static_cast<std::uint32_t>(v);
        for (int b = 0; b < 4; ++b) {
            out += static_cast<char>((u >> (8 * b)) & 0xFFU);
        }
    };
    auto putDouble = [&out](double v) {
        const auto u = std::bit_cast<std::uint64_t>(v);
        for (int b = 0; b < 8; ++b) {
            out += static_cast<char>((u >> (8 * b)) & 0xFFU);
        }
    };
    for (const auto& s : model.sets) {
        putInt(s.degree);
        putInt(s.degree);
        for (double v : s.C) {
            putDouble(v);
        }
        for (double v : s.S) {
            putDouble(v);
        }
    }
    return out;
}

}  // namespace magcal::field
