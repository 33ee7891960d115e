/// @file one_pass_sum.cpp
/// @brief OnePassSum: a GeographicLib magnetic model's geocentric field from one
/// `SphericalEngine::Value<true, norm, 2>` pass (see one_pass_sum.hpp for why).

#include "field/one_pass_sum.hpp"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <exception>
#include <fstream>
#include <map>
#include <string_view>
#include <utility>

#include <GeographicLib/SphericalEngine.hpp>

#include "core/text.hpp"

namespace magcal::field {

namespace fs = std::filesystem;
using GeographicLib::SphericalEngine;

namespace {

/// One coefficient set as stored in the .cof file: degree N, order M, C and S (S without m = 0).
struct CoefficientSet {
    int degree{0};
    int order{-1};
    std::vector<double> C, S;
};

/// GeographicLib's column-major index of (n, m) for storage degree N (coeff::index).
constexpr int indexOf(int N, int n, int m) noexcept {
    return m * N - m * (m - 1) / 2 + n;
}

/// Adds w·src into dst, both in the column-major layout of their own degree (dst's ≥ src's).
void accumulate(const CoefficientSet& src, double w, int dstDegree, std::vector<double>& dstC,
                std::vector<double>& dstS) {
    for (int m = 0; m <= src.order; ++m) {
        for (int n = m; n <= src.degree; ++n) {
            const auto di = static_cast<std::size_t>(indexOf(dstDegree, n, m));
            const auto si = static_cast<std::size_t>(indexOf(src.degree, n, m));
            dstC[di] += w * src.C[si];
            if (m > 0) {
                dstS[di - static_cast<std::size_t>(dstDegree + 1)] +=
                    w * src.S[si - static_cast<std::size_t>(src.degree + 1)];
            }
        }
    }
}

std::string fmtCoefficient(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.6g", v);
    return buf;
}

/// A little-endian int32 from 4 bytes.
std::int32_t int32At(const unsigned char* b) noexcept {
    const std::uint32_t u =
        static_cast<std::uint32_t>(b[0]) | static_cast<std::uint32_t>(b[1]) << 8 |
        static_cast<std::uint32_t>(b[2]) << 16 | static_cast<std::uint32_t>(b[3]) << 24;
    return static_cast<std::int32_t>(u);
}

}  // namespace

Result<void> checkModelFiles(const fs::path& metaPath, const fs::path& cofPath) {
    std::error_code ec;
    const std::uintmax_t metaBytes = fs::file_size(metaPath, ec);
    if (ec) {
        return fail(ErrorCode::NOT_FOUND, "cannot read " + metaPath.string() + ": " + ec.message());
    }
    if (metaBytes > MAX_WMM_METADATA_BYTES) {
        return fail(ErrorCode::CORRUPT, metaPath.string() + " is " + std::to_string(metaBytes) +
                                            " bytes, above the " +
                                            std::to_string(MAX_WMM_METADATA_BYTES) +
                                            "-byte limit of a model's metadata");
    }
    const std::uintmax_t cofBytes = fs::file_size(cofPath, ec);
    if (ec) {
        return fail(ErrorCode::NOT_FOUND, "cannot read " + cofPath.string() + ": " + ec.message());
    }
    if (cofBytes > MAX_WMM_COF_BYTES) {
        return fail(ErrorCode::CORRUPT,
                    cofPath.string() + " is " + std::to_string(cofBytes) + " bytes, above the " +
                        std::to_string(MAX_WMM_COF_BYTES) + "-byte limit of a coefficient file");
    }
    // NumModels and NumConstants as GeographicLib will read them (defaults 1 and 0).
    constexpr long long MAX_META_COUNT = 1000;
    long long numModels = 1, numConstants = 0;
    {
        std::ifstream meta(metaPath);
        std::string line;
        while (std::getline(meta, line)) {
            std::string_view l = text::trim(line, text::SPACE_TAB_CR);
            const auto sp = l.find_first_of(" \t");
            if (l.empty() || l.front() == '#' || sp == std::string_view::npos) {
                continue;
            }
            const std::string_view key = l.substr(0, sp);
            const std::string_view value = text::trim(l.substr(sp), text::SPACE_TAB_CR);
            long long* target = key == "NumModels"      ? &numModels
                                : key == "NumConstants" ? &numConstants
                                                        : nullptr;
            if (target != nullptr) {
                const auto [p, err] =
                    std::from_chars(value.data(), value.data() + value.size(), *target);
                // Bounded before any arithmetic: NumModels + NumConstants + 1 of 2^63 − 1
                // overflowed (found by fuzzing); the model load accepts at most 1000 models.
                if (err != std::errc{} || *target < 0 || *target > MAX_META_COUNT) {
                    return fail(ErrorCode::CORRUPT, metaPath.string() + ": " + std::string(key) +
                                                        " '" + std::string(value) +
                                                        "' is not a count from 0 to " +
                                                        std::to_string(MAX_META_COUNT));
                }
            }
        }
    }
    std::ifstream cof(cofPath, std::ios::binary);
    std::vector<unsigned char> bytes(static_cast<std::size_t>(cofBytes));
    if (!cof || !cof.read(reinterpret_cast<char*>(bytes.data()),
                          static_cast<std::streamsize>(bytes.size()))) {
        return fail(ErrorCode::NOT_FOUND, "cannot read " + cofPath.string());
    }
    constexpr std::size_t ID_BYTES = 8;
    std::size_t at = ID_BYTES;
    long long sets = 0;
    while (bytes.size() >= at + 8) {
        const long long N = int32At(&bytes[at]);
        const long long M = int32At(&bytes[at + 4]);
        at += 8;
        // 65535 keeps the sizes below in range; the size cap allows degree ~4000 anyway.
        if (!((N >= M && M >= 0) || (N == -1 && M == -1)) || N > 65535) {
            return fail(ErrorCode::CORRUPT, cofPath.string() + ": set " + std::to_string(sets) +
                                                " has degree " + std::to_string(N) + " and order " +
                                                std::to_string(M));
        }
        // GeographicLib's Csize(N, M) and Ssize(N, M): (M+1)(2N-M+2)/2 and Csize - (N+1).
        const long long cCount = (M + 1) * (2 * N - M + 2) / 2;
        const long long sCount = cCount - (N + 1);
        const auto need = static_cast<std::size_t>(8 * (cCount + sCount));
        if (need > bytes.size() - at) {
            return fail(ErrorCode::CORRUPT, cofPath.string() + ": set " + std::to_string(sets) +
                                                " (degree " + std::to_string(N) + ", order " +
                                                std::to_string(M) + ") needs " +
                                                std::to_string(need) + " bytes, " +
                                                std::to_string(bytes.size() - at) + " are left");
        }
        // Every value finite and within the importer's bound: a coefficient near 1e308 nT
        // loads, then overflows the sums to inf or NaN at every point.
        for (std::size_t k = 0; k < need; k += 8) {
            double v = 0.0;
            std::uint64_t u = 0;
            for (std::size_t b = 0; b < 8; ++b) {
                u |= static_cast<std::uint64_t>(bytes[at + k + b]) << (8 * b);
            }
            std::memcpy(&v, &u, sizeof v);
            if (!(std::fabs(v) <= MAX_COEFFICIENT_nT)) {
                return fail(ErrorCode::CORRUPT,
                            cofPath.string() + ": set " + std::to_string(sets) + " holds " +
                                fmtCoefficient(v) + ", not a finite value within " +
                                fmtCoefficient(MAX_COEFFICIENT_nT) + " nT (or nT/yr)");
            }
        }
        at += need;
        ++sets;
    }
    if (numModels + numConstants + 1 > sets) {
        return fail(ErrorCode::CORRUPT,
                    metaPath.string() + ": NumModels " + std::to_string(numModels) +
                        " and NumConstants " + std::to_string(numConstants) + " need " +
                        std::to_string(numModels + numConstants + 1) + " coefficient sets, " +
                        cofPath.string() + " holds " + std::to_string(sets));
    }
    return {};
}

struct OnePassSum::Impl {
    /// One interval between epochs: base and rate sets of degree `degree`, order `order`.
    struct Interval {
        std::vector<double> baseC, baseS, rateC, rateS;
        int degree{0};
        int order{0};
    };
    std::vector<Interval> intervals;
    /// coeffs[i] = {base, rate} of intervals[i]; they point into the vectors above, which are
    /// never resized after load.
    std::vector<std::array<SphericalEngine::coeff, 2>> coeffs;
    double epoch_year{0.0};
    double deltaEpoch_year{1.0};
    double radius_m{0.0};
    bool fullNormalization{false};
};

OnePassSum::OnePassSum(std::unique_ptr<Impl> impl) noexcept : m_impl(std::move(impl)) {}
OnePassSum::OnePassSum(OnePassSum&&) noexcept = default;
OnePassSum& OnePassSum::operator=(OnePassSum&&) noexcept = default;
OnePassSum::~OnePassSum() = default;

Result<OnePassSum> OnePassSum::load(const fs::path& dir, const std::string& name) {
    const fs::path metaPath = dir / (name + ".wmm");
    const fs::path cofPath = dir / (name + ".wmm.cof");
    if (auto sizes = checkModelFiles(metaPath, cofPath); !sizes) {
        return tl::unexpected(sizes.error());
    }
    std::ifstream meta(metaPath);
    if (!meta) {
        return fail(ErrorCode::NOT_FOUND, "cannot open " + metaPath.string());
    }
    // The keys the sum needs, with GeographicLib's defaults (magnetic.html, "format").
    std::map<std::string, std::string, std::less<>> keys{{"NumModels", "1"},
                                                         {"NumConstants", "0"},
                                                         {"DeltaEpoch", "1"},
                                                         {"Normalization", "schmidt"},
                                                         {"ByteOrder", "little"}};
    std::string line;
    while (std::getline(meta, line)) {
        std::string_view l = text::trim(line, text::SPACE_TAB_CR);
        if (l.empty() || l.front() == '#') {
            continue;
        }
        const auto sp = l.find_first_of(" \t");
        if (sp == std::string_view::npos) {
            continue;  // the format line ("WMMF-2") or a key without value
        }
        keys[std::string(l.substr(0, sp))] =
            std::string(text::trim(l.substr(sp), text::SPACE_TAB_CR));
    }
    auto number = [&](const char* key, double& out) -> Result<void> {
        const auto it = keys.find(key);
        if (it == keys.end()) {
            return fail(ErrorCode::CORRUPT, metaPath.string() + ": key " + key + " is missing");
        }
        const std::string& v = it->second;
        const auto [p, ec] = std::from_chars(v.data(), v.data() + v.size(), out);
        if (ec != std::errc{} || p != v.data() + v.size() || !std::isfinite(out)) {
            return fail(ErrorCode::CORRUPT,
                        metaPath.string() + ": " + key + " '" + v + "' is not a finite number");
        }
        return {};
    };
    auto impl = std::make_unique<Impl>();
    double numModels = 0.0, numConstants = 0.0;
    for (auto r : {number("Radius", impl->radius_m), number("Epoch", impl->epoch_year),
                   number("DeltaEpoch", impl->deltaEpoch_year), number("NumModels", numModels),
                   number("NumConstants", numConstants)}) {
        if (!r) {
            return tl::unexpected<Error>(std::move(r).error());
        }
    }
    if (!(impl->radius_m > 0.0) || !(impl->deltaEpoch_year > 0.0) || numModels < 1.0 ||
        numModels > 1000.0 || numModels != std::floor(numModels) ||
        !(numConstants == 0.0 || numConstants == 1.0)) {
        return fail(ErrorCode::CORRUPT, metaPath.string() +
                                            ": Radius, DeltaEpoch, NumModels or NumConstants "
                                            "out of range");
    }
    const std::string& norm = keys["Normalization"];
    if (norm != "schmidt" && norm != "full") {
        return fail(ErrorCode::CORRUPT,
                    metaPath.string() + ": Normalization '" + norm + "' is not schmidt or full");
    }
    impl->fullNormalization = norm == "full";
    if (keys["ByteOrder"] != "little") {
        return fail(ErrorCode::CORRUPT, metaPath.string() + ": ByteOrder '" + keys["ByteOrder"] +
                                            "' (only little is supported)");
    }
    const auto id = keys.find("ID");
    if (id == keys.end() || id->second.size() != 8) {
        return fail(ErrorCode::CORRUPT, metaPath.string() + ": ID must be 8 characters");
    }

    std::ifstream cof(cofPath, std::ios::binary);
    if (!cof) {
        return fail(ErrorCode::NOT_FOUND, "cannot open " + cofPath.string());
    }
    std::array<char, 8> fileId{};
    cof.read(fileId.data(), fileId.size());
    if (!cof || std::string_view(fileId.data(), fileId.size()) != id->second) {
        return fail(ErrorCode::CORRUPT,
                    cofPath.string() + ": ID does not match " + id->second + " of the metadata");
    }
    const int models = static_cast<int>(numModels);
    const int sets = models + 1 + static_cast<int>(numConstants);
    std::vector<CoefficientSet> set(static_cast<std::size_t>(sets));
    try {
        for (auto& s : set) {
            SphericalEngine::coeff::readcoeffs(cof, s.degree, s.order, s.C, s.S);
            if (s.order > s.degree || s.degree < 0) {
                return fail(ErrorCode::CORRUPT, cofPath.string() + ": bad degree/order");
            }
        }
    } catch (const std::exception& e) {
        return fail(ErrorCode::CORRUPT, cofPath.string() + ": " + e.what());
    }
    const CoefficientSet* constant = numConstants > 0.0 ? &set.back() : nullptr;

    // Interval n covers [Epoch + n·ΔEpoch, Epoch + (n+1)·ΔEpoch) (the last one also beyond):
    // base = C_n (+ constants), rate = (C_{n+1} − C_n)/ΔEpoch, or the secular variation set
    // C_{models} on the last interval, exactly as MagneticModel::FieldGeocentric combines them.
    impl->intervals.resize(static_cast<std::size_t>(models));
    for (int n = 0; n < models; ++n) {
        const CoefficientSet& c0 = set[static_cast<std::size_t>(n)];
        const CoefficientSet& c1 = set[static_cast<std::size_t>(n + 1)];
        const bool interpolate = n + 1 < models;
        auto& iv = impl->intervals[static_cast<std::size_t>(n)];
        iv.degree = std::max({c0.degree, c1.degree, constant ? constant->degree : 0});
        iv.order = std::max({c0.order, c1.order, constant ? constant->order : 0});
        const auto sizeC = static_cast<std::size_t>(indexOf(iv.degree, iv.degree, iv.order) + 1);
        const auto sizeS = sizeC - static_cast<std::size_t>(iv.degree + 1);
        iv.baseC.assign(sizeC, 0.0);
        iv.baseS.assign(std::max<std::size_t>(sizeS, 1), 0.0);
        iv.rateC.assign(sizeC, 0.0);
        iv.rateS.assign(std::max<std::size_t>(sizeS, 1), 0.0);
        accumulate(c0, 1.0, iv.degree, iv.baseC, iv.baseS);
        if (constant != nullptr) {
            accumulate(*constant, 1.0, iv.degree, iv.baseC, iv.baseS);
        }
        if (interpolate) {
            accumulate(c1, 1.0 / impl->deltaEpoch_year, iv.degree, iv.rateC, iv.rateS);
            accumulate(c0, -1.0 / impl->deltaEpoch_year, iv.degree, iv.rateC, iv.rateS);
        } else {
            accumulate(c1, 1.0, iv.degree, iv.rateC, iv.rateS);
        }
    }
    try {
        impl->coeffs.reserve(impl->intervals.size());
        for (const auto& iv : impl->intervals) {
            impl->coeffs.push_back(
                {SphericalEngine::coeff(iv.baseC, iv.baseS, iv.degree, iv.degree, iv.order),
                 SphericalEngine::coeff(iv.rateC, iv.rateS, iv.degree, iv.degree, iv.order)});
        }
    } catch (const std::exception& e) {
        return fail(ErrorCode::CORRUPT, cofPath.string() + ": " + e.what());
    }
    return OnePassSum(std::move(impl));
}

void OnePassSum::fieldGeocentric(double t_year, double x_m, double y_m, double z_m, double& bx_nT,
                                 double& by_nT, double& bz_nT) const noexcept {
    const Impl& m = *m_impl;
    double t = t_year - m.epoch_year;
    const int last = static_cast<int>(m.intervals.size()) - 1;
    const int n = std::max(std::min(static_cast<int>(std::floor(t / m.deltaEpoch_year)), last), 0);
    t -= n * m.deltaEpoch_year;
    const double f[2] = {1.0, t};
    const auto* c = m.coeffs[static_cast<std::size_t>(n)].data();
    double gx = 0.0, gy = 0.0, gz = 0.0;
    if (m.fullNormalization) {
        SphericalEngine::Value<true, SphericalEngine::FULL, 2>(c, f, x_m, y_m, z_m, m.radius_m, gx,
                                                               gy, gz);
    } else {
        SphericalEngine::Value<true, SphericalEngine::SCHMIDT, 2>(c, f, x_m, y_m, z_m, m.radius_m,
                                                                  gx, gy, gz);
    }
    // B = −∇V with V = a·Σ(...): GeographicLib's sums return ∇ of the bare sum (MagneticModel
    // scales by −a).
    bx_nT = -m.radius_m * gx;
    by_nT = -m.radius_m * gy;
    bz_nT = -m.radius_m * gz;
}

}  // namespace magcal::field
