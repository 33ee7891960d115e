// SPDX-License-Identifier: MIT
#include "calib/params.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <Eigen/LU>

#include "core/text.hpp"

namespace magcal::calib {

const char* toString(ModelKind kind) noexcept {
    switch (kind) {
        case ModelKind::BIAS:
            return "bias";
        case ModelKind::DIAG:
            return "diag";
        case ModelKind::SYM:
            return "sym";
    }
    return "unknown";
}

const char* toString(UpdateCode code) noexcept {
    switch (code) {
        case UpdateCode::ACCEPTED:
            return "ACCEPTED";
        case UpdateCode::APPLIED:
            return "APPLIED";
        case UpdateCode::NON_FINITE:
            return "NON_FINITE";
        case UpdateCode::BAD_REFERENCE:
            return "BAD_REFERENCE";
        case UpdateCode::DEGENERATE:
            return "DEGENERATE";
    }
    return "UNKNOWN";
}

namespace {
int coreCount(ModelKind kind) noexcept {
    switch (kind) {
        case ModelKind::BIAS:
            return 3;
        case ModelKind::DIAG:
            return 6;
        case ModelKind::SYM:
            return 9;
    }
    return 0;
}
}  // namespace

int paramCount(ModelSpec spec) noexcept {
    return coreCount(spec.kind) + 3 * std::min<int>(spec.hkCount, static_cast<int>(MAX_HK));
}

std::vector<std::string> paramNames(ModelSpec spec) {
    std::vector<std::string> names;
    if (spec.kind == ModelKind::DIAG || spec.kind == ModelKind::SYM) {
        names.insert(names.end(), {"M11", "M22", "M33"});
    }
    if (spec.kind == ModelKind::SYM) {
        names.insert(names.end(), {"M12", "M13", "M23"});
    }
    names.insert(names.end(), {"o_x", "o_y", "o_z"});
    const int k = std::min<int>(spec.hkCount, static_cast<int>(MAX_HK));
    for (int i = 0; i < k; ++i) {
        for (const char* ax : {"_x", "_y", "_z"}) {
            names.push_back("c" + std::to_string(i) + ax);
        }
    }
    return names;
}

CalibrationParams fromPaper(const Eigen::Vector3d& g, const Eigen::Vector3d& b_nT) noexcept {
    CalibrationParams p;
    p.matrix = g.asDiagonal();
    p.offset_nT = -b_nT;
    return p;
}

CalibrationParams fromGd(const Eigen::Vector3d& g, const Eigen::Vector3d& b_nn_nT) noexcept {
    CalibrationParams p;
    p.matrix = g.asDiagonal();
    p.offset_nT = -b_nn_nT.cwiseQuotient(g);
    return p;
}

Result<PaperForm> toPaper(const CalibrationParams& params, double tol) {
    const Eigen::Matrix3d& m = params.matrix;
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) {
            if (i != j && std::abs(m(i, j)) > tol) {
                return fail(ErrorCode::INVALID_ARGUMENT,
                            "set has off-diagonal M" + std::to_string(i + 1) +
                                std::to_string(j + 1) + " = " + std::to_string(m(i, j)) +
                                "; the paper form g,b needs a diagonal matrix");
            }
        }
    }
    PaperForm out;
    out.g = m.diagonal();
    out.b_nT = -params.offset_nT;
    out.b_nn_nT = out.g.cwiseProduct(out.b_nT);
    return out;
}

Eigen::Vector3d apply(const CalibrationParams& params, const Observation& obs) noexcept {
    Eigen::Vector3d u(obs.field_S_nT[0], obs.field_S_nT[1], obs.field_S_nT[2]);
    u -= params.offset_nT;
    const int k = std::min<int>(std::min(params.hkCount, obs.hkCount), static_cast<int>(MAX_HK));
    for (int i = 0; i < k; ++i) {
        u -= params.hk_nT_per_unit.col(i) * obs.hk[static_cast<std::size_t>(i)];
    }
    return params.matrix * u;
}

Eigen::Vector3d apply(const CalibrationParams& params, const Eigen::Vector3d& raw_S_nT) noexcept {
    return params.matrix * (raw_S_nT - params.offset_nT);
}

namespace {

Result<std::vector<double>> parseNumbers(std::string_view key, std::string_view list,
                                         std::size_t expected) {
    std::vector<double> out;
    std::size_t pos = 0;
    while (true) {
        const std::size_t comma = list.find(',', pos);
        const std::string_view tok = magcal::text::trim(
            list.substr(pos, comma == std::string_view::npos ? list.npos : comma - pos));
        double v = 0.0;
        const auto* first = tok.data();
        const auto* last = tok.data() + tok.size();
        if (!tok.empty() && *first == '+') {
            ++first;
        }
        const auto res = std::from_chars(first, last, v);
        if (tok.empty() || res.ec != std::errc{} || res.ptr != last || !std::isfinite(v)) {
            return fail(ErrorCode::INVALID_ARGUMENT, "SET part '" + std::string(key) + "': value " +
                                                         std::to_string(out.size() + 1) + " '" +
                                                         std::string(tok) +
                                                         "' is not a finite number");
        }
        out.push_back(v);
        if (comma == std::string_view::npos) {
            break;
        }
        pos = comma + 1;
    }
    if (out.size() != expected) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    "SET part '" + std::string(key) + "' has " + std::to_string(out.size()) +
                        " values, expected " + std::to_string(expected));
    }
    return out;
}

}  // namespace

Result<CalibrationParams> parseSet(std::string_view text) {
    std::vector<double> g, b, m, o;
    bool haveG = false, haveB = false, haveM = false, haveO = false;
    std::size_t pos = 0;
    const std::string_view all = magcal::text::trim(text);
    if (all.empty()) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    "empty SET; expected 'g=GX,GY,GZ;b=BX,BY,BZ' or 'M=M11,...,M33;o=OX,OY,OZ'");
    }
    while (pos <= all.size()) {
        const std::size_t semi = all.find(';', pos);
        const std::string_view part = magcal::text::trim(
            all.substr(pos, semi == std::string_view::npos ? all.npos : semi - pos));
        if (!part.empty()) {
            const std::size_t eq = part.find('=');
            if (eq == std::string_view::npos) {
                return fail(ErrorCode::INVALID_ARGUMENT,
                            "SET part '" + std::string(part) + "' has no '='");
            }
            const std::string_view key = magcal::text::trim(part.substr(0, eq));
            const std::string_view val = part.substr(eq + 1);
            auto take = [&](std::vector<double>& dst, bool& have, std::size_t n) -> Result<void> {
                if (have) {
                    return fail(ErrorCode::INVALID_ARGUMENT,
                                "SET part '" + std::string(key) + "' given twice");
                }
                auto r = parseNumbers(key, val, n);
                if (!r) {
                    return tl::unexpected(r.error());
                }
                dst = *r;
                have = true;
                return {};
            };
            Result<void> r;
            if (key == "g") {
                r = take(g, haveG, 3);
            } else if (key == "b") {
                r = take(b, haveB, 3);
            } else if (key == "M") {
                r = take(m, haveM, 9);
            } else if (key == "o") {
                r = take(o, haveO, 3);
            } else {
                return fail(ErrorCode::INVALID_ARGUMENT, "SET part '" + std::string(part) +
                                                             "': unknown key '" + std::string(key) +
                                                             "' (expected g, b, M or o)");
            }
            if (!r) {
                return tl::unexpected(r.error());
            }
        }
        if (semi == std::string_view::npos) {
            break;
        }
        pos = semi + 1;
    }
    if ((haveG || haveB) && (haveM || haveO)) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    "SET mixes paper form (g, b) and matrix form (M, o)");
    }
    CalibrationParams p;
    if (haveG || haveB) {
        if (!haveG || !haveB) {
            return fail(ErrorCode::INVALID_ARGUMENT,
                        std::string("SET in paper form is missing '") + (haveG ? "b" : "g") + "='");
        }
        p = fromPaper(Eigen::Vector3d(g[0], g[1], g[2]), Eigen::Vector3d(b[0], b[1], b[2]));
    } else {
        if (!haveM || !haveO) {
            return fail(
                ErrorCode::INVALID_ARGUMENT,
                std::string("SET in matrix form is missing '") + (haveM ? "o" : "M") + "='");
        }
        for (int i = 0; i < 9; ++i) {
            p.matrix(i / 3, i % 3) = m[static_cast<std::size_t>(i)];
        }
        p.offset_nT = Eigen::Vector3d(o[0], o[1], o[2]);
    }
    if (std::abs(p.matrix.determinant()) < 1e-12) {
        return fail(ErrorCode::INVALID_ARGUMENT, "SET matrix is singular (det = " +
                                                     std::to_string(p.matrix.determinant()) + ")");
    }
    return p;
}

namespace {
void appendNumbers(std::string& s, const double* v, int n) {
    char buf[40];
    for (int i = 0; i < n; ++i) {
        std::snprintf(buf, sizeof buf, "%.17g", v[i]);
        if (i > 0) {
            s += ',';
        }
        s += buf;
    }
}
}  // namespace

std::string formatSet(const CalibrationParams& params, bool paperForm) {
    std::string s;
    if (paperForm) {
        auto pf = toPaper(params, 0.0);
        if (pf) {
            s = "g=";
            appendNumbers(s, pf->g.data(), 3);
            s += ";b=";
            appendNumbers(s, pf->b_nT.data(), 3);
            return s;
        }
    }
    double m[9];
    for (int i = 0; i < 9; ++i) {
        m[i] = params.matrix(i / 3, i % 3);
    }
    s = "M=";
    appendNumbers(s, m, 9);
    s += ";o=";
    appendNumbers(s, params.offset_nT.data(), 3);
    return s;
}

ParamVec pack(const CalibrationParams& params, ModelSpec spec) noexcept {
    ParamVec t(paramCount(spec));
    int i = 0;
    const Eigen::Matrix3d& m = params.matrix;
    if (spec.kind != ModelKind::BIAS) {
        t(i++) = m(0, 0);
        t(i++) = m(1, 1);
        t(i++) = m(2, 2);
    }
    if (spec.kind == ModelKind::SYM) {
        t(i++) = 0.5 * (m(0, 1) + m(1, 0));
        t(i++) = 0.5 * (m(0, 2) + m(2, 0));
        t(i++) = 0.5 * (m(1, 2) + m(2, 1));
    }
    t.segment<3>(i) = params.offset_nT;
    i += 3;
    const int k = std::min<int>(spec.hkCount, static_cast<int>(MAX_HK));
    for (int c = 0; c < k; ++c) {
        t.segment<3>(i) = params.hk_nT_per_unit.col(c);
        i += 3;
    }
    return t;
}

void unpack(const ParamVec& theta, ModelSpec spec, CalibrationParams& params) noexcept {
    int i = 0;
    Eigen::Matrix3d& m = params.matrix;
    if (spec.kind != ModelKind::BIAS) {
        m.setZero();
        m(0, 0) = theta(i++);
        m(1, 1) = theta(i++);
        m(2, 2) = theta(i++);
    }
    if (spec.kind == ModelKind::SYM) {
        m(0, 1) = m(1, 0) = theta(i++);
        m(0, 2) = m(2, 0) = theta(i++);
        m(1, 2) = m(2, 1) = theta(i++);
    }
    params.offset_nT = theta.segment<3>(i);
    i += 3;
    const int k = std::min<int>(spec.hkCount, static_cast<int>(MAX_HK));
    params.hk_nT_per_unit.setZero();
    for (int c = 0; c < k; ++c) {
        params.hk_nT_per_unit.col(c) = theta.segment<3>(i);
        i += 3;
    }
    params.hkCount = static_cast<std::uint8_t>(k);
}

CalibrationParams project(const CalibrationParams& params, ModelSpec spec) noexcept {
    CalibrationParams out = params;
    unpack(pack(params, spec), spec, out);
    return out;
}

}  // namespace magcal::calib
