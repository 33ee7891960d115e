#include "geo/transformer.hpp"

#include <cmath>

#include <erfa.h>

#include "geo/geodetic.hpp"

namespace magcal::geo {
namespace {

// 1960-01-01T00:00:00Z: where UTC and ERFA's leap-second table begin.
constexpr double FIRST_UTC_UNIX_S = -315619200.0;

using Mat = double[3][3];

Eigen::Matrix3d fromErfa(const Mat& r) noexcept {
    Eigen::Matrix3d m;
    m << r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2], r[2][0], r[2][1], r[2][2];
    return m;
}

// ERFA's eraRz convention: rotation of the *axes* by +angle about z.
Eigen::Matrix3d rz(double angle) noexcept {
    const double s = std::sin(angle);
    const double c = std::cos(angle);
    Eigen::Matrix3d m;
    m << c, s, 0.0, -s, c, 0.0, 0.0, 0.0, 1.0;
    return m;
}

// Applies Rz(angle) to a vector without forming the matrix.
Eigen::Vector3d rotZ(double angle, const Eigen::Vector3d& v) noexcept {
    const double s = std::sin(angle);
    const double c = std::cos(angle);
    return {c * v.x() + s * v.y(), -s * v.x() + c * v.y(), v.z()};
}

// ω⊕ × r for ω⊕ along +z.
Eigen::Vector3d omegaCross(const Eigen::Vector3d& r) noexcept {
    return {-EARTH_ROTATION_RATE_RAD_S * r.y(), EARTH_ROTATION_RATE_RAD_S * r.x(), 0.0};
}

FrameFault fromTimeFault(time::TimeFault f) noexcept {
    return f == time::TimeFault::NON_FINITE ? FrameFault::NON_FINITE_TIME
                                            : FrameFault::TIME_OUT_OF_RANGE;
}

Eigen::Matrix3d frameBiasTransposed() noexcept {
    Mat rb;
    Mat rp;
    Mat rbp;
    eraBp06(time::J2000_JD, 0.0, rb, rp, rbp);  // rb is independent of the date
    return fromErfa(rb).transpose();
}

Eigen::Matrix3d polarMotion(double xp, double yp, double sp) noexcept {
    Mat r;
    eraPom00(xp, yp, sp, r);
    return fromErfa(r);
}

tl::expected<double, FrameFault> earthRotationAngle(double t, const FrameConfig& cfg) noexcept {
    auto ut1 = time::utcToUt1(t, cfg.time);
    if (!ut1) {
        return tl::unexpected(fromTimeFault(ut1.error()));
    }
    return eraEra00(ut1->jd1, ut1->jd2);
}

tl::expected<double, FrameFault> gmst82(double t, const FrameConfig& cfg) noexcept {
    auto ut1 = time::utcToUt1(t, cfg.time);
    if (!ut1) {
        return tl::unexpected(fromTimeFault(ut1.error()));
    }
    return eraGmst82(ut1->jd1, ut1->jd2);
}

bool isCartesian(PositionFrame f) noexcept {
    return f == PositionFrame::GCRS || f == PositionFrame::EME2000 || f == PositionFrame::TEME ||
           f == PositionFrame::ITRS;
}

bool isKnown(PositionFrame f) noexcept {
    return isCartesian(f) || f == PositionFrame::GEODETIC;
}

// Exact GCRS → ITRS matrix plus the W matrix needed for velocity.
struct ExactC2t {
    Eigen::Matrix3d c2t;
    Eigen::Matrix3d pom;
};

tl::expected<ExactC2t, FrameFault> exactC2t(double t, const FrameConfig& cfg) noexcept {
    if (!std::isfinite(t)) {
        return tl::unexpected(FrameFault::NON_FINITE_TIME);
    }
    auto tt = time::utcToTt(t, cfg.time);
    if (!tt) {
        return tl::unexpected(fromTimeFault(tt.error()));
    }
    auto ut1 = time::utcToUt1(t, cfg.time);
    if (!ut1) {
        return tl::unexpected(fromTimeFault(ut1.error()));
    }
    Mat r;
    eraC2t06a(tt->jd1, tt->jd2, ut1->jd1, ut1->jd2, cfg.xp_rad, cfg.yp_rad, r);
    return ExactC2t{fromErfa(r), polarMotion(cfg.xp_rad, cfg.yp_rad, eraSp00(tt->jd1, tt->jd2))};
}

// The exact celestial(or TEME)-to-ITRS matrix for a Cartesian frame, and W.
tl::expected<ExactC2t, FrameFault> exactToItrs(PositionFrame frame, double t,
                                               const FrameConfig& cfg) noexcept {
    switch (frame) {
        case PositionFrame::GCRS:
            return exactC2t(t, cfg);
        case PositionFrame::EME2000: {
            auto m = exactC2t(t, cfg);
            if (m) {
                m->c2t = m->c2t * frameBiasTransposed();
            }
            return m;
        }
        case PositionFrame::TEME: {
            if (!std::isfinite(t)) {
                return tl::unexpected(FrameFault::NON_FINITE_TIME);
            }
            auto g = gmst82(t, cfg);
            if (!g) {
                return tl::unexpected(g.error());
            }
            const Eigen::Matrix3d pom = polarMotion(cfg.xp_rad, cfg.yp_rad, 0.0);
            return ExactC2t{pom * rz(*g), pom};
        }
        case PositionFrame::ITRS:
            if (!std::isfinite(t)) {
                return tl::unexpected(FrameFault::NON_FINITE_TIME);
            }
            return ExactC2t{Eigen::Matrix3d::Identity(), Eigen::Matrix3d::Identity()};
        case PositionFrame::GEODETIC:
            return tl::unexpected(FrameFault::NO_VELOCITY_IN_FRAME);
    }
    return tl::unexpected(FrameFault::UNKNOWN_FRAME);
}

}  // namespace

// --- exact path ------------------------------------------------------------------------------

tl::expected<Eigen::Matrix3d, FrameFault> gcrsToItrsMatrixExact(double t_unix_s,
                                                                const FrameConfig& cfg) noexcept {
    auto m = exactC2t(t_unix_s, cfg);
    if (!m) {
        return tl::unexpected(m.error());
    }
    return m->c2t;
}

tl::expected<Eigen::Matrix3d, FrameFault> temeToItrsMatrix(double t_unix_s,
                                                           const FrameConfig& cfg) noexcept {
    auto m = exactToItrs(PositionFrame::TEME, t_unix_s, cfg);
    if (!m) {
        return tl::unexpected(m.error());
    }
    return m->c2t;
}

tl::expected<Eigen::Vector3d, FrameFault> toItrsExact(PositionFrame frame, double t_unix_s,
                                                      const Eigen::Vector3d& pos,
                                                      const FrameConfig& cfg) noexcept {
    if (!isKnown(frame)) {
        return tl::unexpected(FrameFault::UNKNOWN_FRAME);
    }
    if (!std::isfinite(t_unix_s)) {
        return tl::unexpected(FrameFault::NON_FINITE_TIME);
    }
    if (frame == PositionFrame::GEODETIC) {
        return geodeticToItrs(GeodeticPoint{pos.x(), pos.y(), pos.z()});
    }
    if (!pos.allFinite()) {
        return tl::unexpected(FrameFault::NON_FINITE_POSITION);
    }
    auto m = exactToItrs(frame, t_unix_s, cfg);
    if (!m) {
        return tl::unexpected(m.error());
    }
    return Eigen::Vector3d(m->c2t * pos);
}

tl::expected<PosVel, FrameFault> toItrsExact(PositionFrame frame, double t_unix_s, const PosVel& pv,
                                             const FrameConfig& cfg) noexcept {
    if (!isKnown(frame)) {
        return tl::unexpected(FrameFault::UNKNOWN_FRAME);
    }
    if (!std::isfinite(t_unix_s)) {
        return tl::unexpected(FrameFault::NON_FINITE_TIME);
    }
    if (frame == PositionFrame::GEODETIC) {
        return tl::unexpected(FrameFault::NO_VELOCITY_IN_FRAME);
    }
    if (!pv.pos_m.allFinite()) {
        return tl::unexpected(FrameFault::NON_FINITE_POSITION);
    }
    if (!pv.vel_m_s.allFinite()) {
        return tl::unexpected(FrameFault::NON_FINITE_VELOCITY);
    }
    auto m = exactToItrs(frame, t_unix_s, cfg);
    if (!m) {
        return tl::unexpected(m.error());
    }
    PosVel out;
    out.pos_m = m->c2t * pv.pos_m;
    if (frame == PositionFrame::ITRS) {
        out.vel_m_s = pv.vel_m_s;
        return out;
    }
    const Eigen::Vector3d rTirs = m->pom.transpose() * out.pos_m;
    out.vel_m_s = m->c2t * pv.vel_m_s - m->pom * omegaCross(rTirs);
    return out;
}

// --- cached path -----------------------------------------------------------------------------

FrameTransformer::FrameTransformer() noexcept : FrameTransformer(FrameConfig{}) {}

FrameTransformer::FrameTransformer(const FrameConfig& cfg) noexcept
    : m_cfg(cfg),
      m_pomTeme(polarMotion(cfg.xp_rad, cfg.yp_rad, 0.0)),
      m_biasT(frameBiasTransposed()),
      m_leapEnd_unix_s(time::leapTableEnd_unix_s()) {}

Result<FrameTransformer> FrameTransformer::create(const FrameConfig& cfg) {
    if (auto r = validate(cfg); !r) {
        return tl::unexpected(r.error());
    }
    return FrameTransformer(cfg);
}

tl::expected<void, FrameFault> FrameTransformer::refresh(double t_unix_s) noexcept {
    if (!std::isfinite(t_unix_s)) {
        return tl::unexpected(FrameFault::NON_FINITE_TIME);
    }
    auto tt = time::utcToTt(t_unix_s, m_cfg.time);
    if (!tt) {
        return tl::unexpected(fromTimeFault(tt.error()));
    }
    Mat rc2i;
    if (m_cfg.anchorInterval_s > 0.0) {
        // TT - UTC at this sample, in seconds; the anchors use the same offset (a leap second
        // inside one anchor span shifts an anchor's TT by 1 s: ~1e-12 rad, negligible).
        auto dat = time::taiMinusUtc_s(t_unix_s, m_cfg.time);  // cannot fail once utcToTt did
        const double ttMinusUtc_s = dat.value_or(0.0) + time::TT_MINUS_TAI_S;
        const Cip cip = interpolatedCip(t_unix_s, ttMinusUtc_s);
        eraC2ixys(cip.x, cip.y, cip.s, rc2i);
    } else {
        eraC2i06a(tt->jd1, tt->jd2, rc2i);
        ++m_seriesEvaluations;
    }
    m_c2i = fromErfa(rc2i);
    m_eme2i = m_c2i * m_biasT;
    m_pom = polarMotion(m_cfg.xp_rad, m_cfg.yp_rad, eraSp00(tt->jd1, tt->jd2));
    m_cacheEpoch_unix_s = t_unix_s;
    ++m_refreshCount;
    return {};
}

FrameTransformer::Cip FrameTransformer::cipAt(double t_unix_s, double ttMinusUtc_s) noexcept {
    const double day = std::floor(t_unix_s / time::SECONDS_PER_DAY);
    const double jd1 = time::UNIX_EPOCH_JD + day;
    const double jd2 =
        (t_unix_s - day * time::SECONDS_PER_DAY + ttMinusUtc_s) / time::SECONDS_PER_DAY;
    Cip c;
    eraXys06a(jd1, jd2, &c.x, &c.y, &c.s);
    ++m_seriesEvaluations;
    return c;
}

FrameTransformer::Cip FrameTransformer::interpolatedCip(double t_unix_s,
                                                        double ttMinusUtc_s) noexcept {
    const double span = m_cfg.anchorInterval_s;
    const double a = std::floor(t_unix_s / span) * span;  // anchors on a fixed UTC grid
    if (a != m_anchorA_unix_s) {
        if (a == m_anchorA_unix_s + span) {  // moved on by one span: reuse the later anchor
            m_anchorA = m_anchorB;
        } else {
            m_anchorA = cipAt(a, ttMinusUtc_s);
        }
        m_anchorB = cipAt(a + span, ttMinusUtc_s);
        m_anchorA_unix_s = a;
    }
    const double f = (t_unix_s - a) / span;
    return Cip{m_anchorA.x + f * (m_anchorB.x - m_anchorA.x),
               m_anchorA.y + f * (m_anchorB.y - m_anchorA.y),
               m_anchorA.s + f * (m_anchorB.s - m_anchorA.s)};
}

tl::expected<void, FrameFault> FrameTransformer::ensureFresh(double t_unix_s) noexcept {
    if (!std::isfinite(t_unix_s)) {
        return tl::unexpected(FrameFault::NON_FINITE_TIME);
    }
    // The same range the leap table would enforce, checked per sample so that a sample just past
    // the table's end is refused even while the cache is still fresh.
    if (t_unix_s < FIRST_UTC_UNIX_S ||
        (!m_cfg.time.allowLeapTableExtrapolation && t_unix_s >= m_leapEnd_unix_s)) {
        return tl::unexpected(FrameFault::TIME_OUT_OF_RANGE);
    }
    // NaN epoch (never refreshed) fails the comparison and so refreshes too.
    if (!(std::fabs(t_unix_s - m_cacheEpoch_unix_s) < m_cfg.refreshInterval_s)) {
        return refresh(t_unix_s);
    }
    return {};
}

tl::expected<Eigen::Matrix3d, FrameFault> FrameTransformer::gcrsToItrsMatrix(
    double t_unix_s) noexcept {
    if (auto r = ensureFresh(t_unix_s); !r) {
        return tl::unexpected(r.error());
    }
    auto era = earthRotationAngle(t_unix_s, m_cfg);
    if (!era) {
        return tl::unexpected(era.error());
    }
    return Eigen::Matrix3d(m_pom * rz(*era) * m_c2i);
}

tl::expected<Eigen::Vector3d, FrameFault> FrameTransformer::toItrs(
    PositionFrame frame, double t_unix_s, const Eigen::Vector3d& pos) noexcept {
    if (!std::isfinite(t_unix_s)) {
        return tl::unexpected(FrameFault::NON_FINITE_TIME);
    }
    switch (frame) {
        case PositionFrame::GEODETIC:
            return geodeticToItrs(GeodeticPoint{pos.x(), pos.y(), pos.z()});
        case PositionFrame::ITRS:
            if (!pos.allFinite()) {
                return tl::unexpected(FrameFault::NON_FINITE_POSITION);
            }
            return pos;
        case PositionFrame::TEME: {
            if (!pos.allFinite()) {
                return tl::unexpected(FrameFault::NON_FINITE_POSITION);
            }
            auto g = gmst82(t_unix_s, m_cfg);
            if (!g) {
                return tl::unexpected(g.error());
            }
            return Eigen::Vector3d(m_pomTeme * rotZ(*g, pos));
        }
        case PositionFrame::GCRS:
        case PositionFrame::EME2000: {
            if (!pos.allFinite()) {
                return tl::unexpected(FrameFault::NON_FINITE_POSITION);
            }
            if (auto r = ensureFresh(t_unix_s); !r) {
                return tl::unexpected(r.error());
            }
            auto era = earthRotationAngle(t_unix_s, m_cfg);
            if (!era) {
                return tl::unexpected(era.error());
            }
            const Eigen::Matrix3d& c = frame == PositionFrame::GCRS ? m_c2i : m_eme2i;
            return Eigen::Vector3d(m_pom * rotZ(*era, c * pos));
        }
    }
    return tl::unexpected(FrameFault::UNKNOWN_FRAME);
}

tl::expected<PosVel, FrameFault> FrameTransformer::toItrs(PositionFrame frame, double t_unix_s,
                                                          const PosVel& pv) noexcept {
    if (!std::isfinite(t_unix_s)) {
        return tl::unexpected(FrameFault::NON_FINITE_TIME);
    }
    if (!isKnown(frame)) {
        return tl::unexpected(FrameFault::UNKNOWN_FRAME);
    }
    if (frame == PositionFrame::GEODETIC) {
        return tl::unexpected(FrameFault::NO_VELOCITY_IN_FRAME);
    }
    if (!pv.pos_m.allFinite()) {
        return tl::unexpected(FrameFault::NON_FINITE_POSITION);
    }
    if (!pv.vel_m_s.allFinite()) {
        return tl::unexpected(FrameFault::NON_FINITE_VELOCITY);
    }
    PosVel out;
    if (frame == PositionFrame::ITRS) {
        return pv;
    }
    double angle = 0.0;
    const Eigen::Matrix3d* c = nullptr;
    const Eigen::Matrix3d* pom = nullptr;
    if (frame == PositionFrame::TEME) {
        auto g = gmst82(t_unix_s, m_cfg);
        if (!g) {
            return tl::unexpected(g.error());
        }
        angle = *g;
        pom = &m_pomTeme;
    } else {
        if (auto r = ensureFresh(t_unix_s); !r) {
            return tl::unexpected(r.error());
        }
        auto era = earthRotationAngle(t_unix_s, m_cfg);
        if (!era) {
            return tl::unexpected(era.error());
        }
        angle = *era;
        c = frame == PositionFrame::GCRS ? &m_c2i : &m_eme2i;
        pom = &m_pom;
    }
    const Eigen::Vector3d rIn = c != nullptr ? Eigen::Vector3d(*c * pv.pos_m) : pv.pos_m;
    const Eigen::Vector3d vIn = c != nullptr ? Eigen::Vector3d(*c * pv.vel_m_s) : pv.vel_m_s;
    const Eigen::Vector3d rTirs = rotZ(angle, rIn);
    const Eigen::Vector3d vTirs = rotZ(angle, vIn) - omegaCross(rTirs);
    out.pos_m = *pom * rTirs;
    out.vel_m_s = *pom * vTirs;
    return out;
}

tl::expected<GeodeticPoint, FrameFault> FrameTransformer::toGeodetic(
    PositionFrame frame, double t_unix_s, const Eigen::Vector3d& pos) noexcept {
    if (!std::isfinite(t_unix_s)) {
        return tl::unexpected(FrameFault::NON_FINITE_TIME);
    }
    if (frame == PositionFrame::GEODETIC) {
        // Validate through the forward conversion's checks, then wrap the longitude.
        if (auto r = geodeticToItrs(GeodeticPoint{pos.x(), pos.y(), pos.z()}); !r) {
            return tl::unexpected(r.error());
        }
        double lon = std::remainder(pos.y(), 360.0);
        if (lon <= -180.0) {
            lon += 360.0;
        }
        return GeodeticPoint{pos.x(), lon, pos.z()};
    }
    auto itrs = toItrs(frame, t_unix_s, pos);
    if (!itrs) {
        return tl::unexpected(itrs.error());
    }
    return itrsToGeodetic(*itrs);
}

tl::expected<Eigen::Vector3d, FrameFault> FrameTransformer::fromItrs(
    PositionFrame frame, double t_unix_s, const Eigen::Vector3d& pos_itrs_m) noexcept {
    if (!std::isfinite(t_unix_s)) {
        return tl::unexpected(FrameFault::NON_FINITE_TIME);
    }
    if (!pos_itrs_m.allFinite()) {
        return tl::unexpected(FrameFault::NON_FINITE_POSITION);
    }
    switch (frame) {
        case PositionFrame::ITRS:
            return pos_itrs_m;
        case PositionFrame::GEODETIC: {
            auto p = itrsToGeodetic(pos_itrs_m);
            if (!p) {
                return tl::unexpected(p.error());
            }
            return Eigen::Vector3d(p->lat_deg, p->lon_deg, p->alt_m);
        }
        case PositionFrame::TEME: {
            auto g = gmst82(t_unix_s, m_cfg);
            if (!g) {
                return tl::unexpected(g.error());
            }
            return rotZ(-*g, m_pomTeme.transpose() * pos_itrs_m);
        }
        case PositionFrame::GCRS:
        case PositionFrame::EME2000: {
            if (auto r = ensureFresh(t_unix_s); !r) {
                return tl::unexpected(r.error());
            }
            auto era = earthRotationAngle(t_unix_s, m_cfg);
            if (!era) {
                return tl::unexpected(era.error());
            }
            const Eigen::Matrix3d& c = frame == PositionFrame::GCRS ? m_c2i : m_eme2i;
            return Eigen::Vector3d(c.transpose() * rotZ(-*era, m_pom.transpose() * pos_itrs_m));
        }
    }
    return tl::unexpected(FrameFault::UNKNOWN_FRAME);
}

}  // namespace magcal::geo
