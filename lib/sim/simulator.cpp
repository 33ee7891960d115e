// SPDX-License-Identifier: MIT
#include "sim/simulator.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/LU>

#include "geo/geodetic.hpp"

namespace magcal::sim {

namespace {
constexpr double PI = 3.14159265358979323846;
constexpr double DEG = PI / 180.0;

/// 3-2-1 Euler (roll about x, pitch about y, yaw about z), as a frame rotation
/// C = R1(roll)·R2(pitch)·R3(yaw).
Eigen::Matrix3d euler321(const Vec3& e_deg) {
    return (Eigen::AngleAxisd(-e_deg[0] * DEG, Eigen::Vector3d::UnitX()) *
            Eigen::AngleAxisd(-e_deg[1] * DEG, Eigen::Vector3d::UnitY()) *
            Eigen::AngleAxisd(-e_deg[2] * DEG, Eigen::Vector3d::UnitZ()))
        .toRotationMatrix();
}

/// splitmix64: derives independent stream seeds from one draw.
std::uint64_t splitmix(std::uint64_t& x) {
    std::uint64_t z = (x += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

/// Standard normal from a 64-bit engine with a fixed algorithm (Box–Muller), so the bytes do not
/// depend on the standard library's distribution implementation.
double gauss(std::mt19937_64& g) noexcept {
    const double u1 = (static_cast<double>(g() >> 11) + 0.5) * (1.0 / 9007199254740992.0);
    const double u2 = static_cast<double>(g() >> 11) * (1.0 / 9007199254740992.0);
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * PI * u2);
}

double uniform(std::mt19937_64& g) noexcept {
    return static_cast<double>(g() >> 11) * (1.0 / 9007199254740992.0);
}

Eigen::Vector3d toEigen(const Vec3& v) {
    return Eigen::Vector3d(v[0], v[1], v[2]);
}

/// The paper-form fields of a truth from its matrix and offset.
void fillDerived(TruthParams& tp) noexcept {
    tp.diagonal = (tp.matrix - Eigen::Matrix3d(tp.matrix.diagonal().asDiagonal())).isZero(0.0);
    tp.gain = tp.matrix.diagonal();
    tp.bias_nT = -tp.offset_nT;
    tp.biasNn_nT = tp.gain.cwiseProduct(tp.bias_nT);
}

/// Events in orbits → seconds; every gain step must keep M positive definite.
Result<void> resolveEvents(Scenario& sc, double period_s, const Eigen::Matrix3d& matrix) {
    Eigen::Matrix3d m = matrix;
    for (std::size_t i = 0; i < sc.events.size(); ++i) {
        ScenarioEvent& e = sc.events[i];
        if (e.startOrbit) {
            e.start_s = *e.startOrbit * period_s;
        }
        if (e.endOrbit) {
            e.end_s = *e.endOrbit * period_s;
        }
        if (e.rate_nT_per_orbit) {
            for (std::size_t a = 0; a < 3; ++a) {
                e.rate_nT_per_s[a] = (*e.rate_nT_per_orbit)[a] / period_s;
            }
        }
        if (e.kind == EventKind::OFFSET_DRIFT && e.end_s <= e.start_s) {
            return fail(ErrorCode::INVALID_ARGUMENT, "scenario " + sc.name + ": events[" +
                                                         std::to_string(i + 1) +
                                                         "]: the drift ends before it starts");
        }
        if (e.kind == EventKind::GAIN_STEP) {
            m.diagonal() += toEigen(e.gainDelta);
            const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(m);
            if (es.eigenvalues().minCoeff() <= 0.05) {
                return fail(ErrorCode::INVALID_ARGUMENT,
                            "scenario " + sc.name + ": events[" + std::to_string(i + 1) +
                                "]: gain_delta makes the matrix not positive definite");
            }
        }
    }
    return {};
}
}  // namespace

std::string_view toString(SimStatus s) noexcept {
    switch (s) {
        case SimStatus::OK:
            return "OK";
        case SimStatus::END:
            return "END";
        case SimStatus::FIELD_OUT_OF_RANGE:
            return "FIELD_OUT_OF_RANGE";
        case SimStatus::FRAME_FAULT:
            return "FRAME_FAULT";
    }
    return "?";
}

DipoleField::DipoleField(double poleLat_deg, double poleLon_deg, double b0_nT) noexcept
    : m_north(geomagneticNorthItrs(poleLat_deg, poleLon_deg)), m_b0_nT(b0_nT) {}

bool DipoleField::fieldItrs(double /*t_unix_s*/, const geo::GeodeticPoint& /*point*/,
                            const Eigen::Vector3d& pos_itrs_m,
                            Eigen::Vector3d& field_itrs_nT) const noexcept {
    field_itrs_nT = dipoleFieldItrs_nT(pos_itrs_m, m_north, m_b0_nT);
    return true;
}

Simulator::Simulator(const Scenario& sc, const MainField& truth, const MainField* crustal,
                     const KeplerJ2Orbit& orbit)
    : m_sc(sc), m_truthField(&truth), m_crustal(crustal), m_orbit(orbit) {}

Result<Simulator> Simulator::create(const Scenario& sc, const MainField& truth,
                                    const MainField* crustal, std::mt19937_64& rng,
                                    const geo::FrameConfig& frameConfig) {
    auto made = geo::FrameTransformer::create(frameConfig);
    if (!made) {
        return tl::unexpected(made.error());
    }
    geo::FrameTransformer frames = std::move(*made);
    const double t0 = sc.epoch_unix_s;
    auto m0 = geo::gcrsToItrsMatrixExact(t0, frameConfig);
    if (!m0) {
        return tl::unexpected(
            geo::describe(m0.error(), geo::PositionFrame::GCRS, t0, Eigen::Vector3d::Zero()));
    }
    // Orbit.
    const OrbitSpec& os = sc.orbit;
    KeplerElements el;
    if (os.source == OrbitSource::ELEMENTS) {
        el.semiMajorAxis_m = os.semiMajorAxis_km > 0.0 ? os.semiMajorAxis_km * 1e3
                                                       : EARTH_RADIUS_M + os.altitude_km * 1e3;
        el.eccentricity = os.eccentricity;
        if (el.semiMajorAxis_m * (1.0 - el.eccentricity) < EARTH_RADIUS_M + 100e3) {
            return fail(ErrorCode::INVALID_ARGUMENT,
                        "scenario " + sc.name + ": orbit perigee below 100 km altitude");
        }
        el.inclination_rad = os.inclination_deg * DEG;
        if (os.sunSynchronous) {
            auto inc = sunSynchronousInclination(el.semiMajorAxis_m, el.eccentricity);
            if (!inc) {
                return tl::unexpected(inc.error());
            }
            el.inclination_rad = *inc;
        }
        el.raan_rad = os.raan_deg * DEG;
        if (os.ltan_h) {
            const Eigen::Vector3d sun = sunPositionGcrs_m(t0);
            el.raan_rad = std::atan2(sun.y(), sun.x()) + (*os.ltan_h - 12.0) * 15.0 * DEG;
        }
        el.argPerigee_rad = os.argPerigee_deg * DEG;
        el.meanAnomaly_rad = os.meanAnomaly_deg * DEG;
    } else {
        OrbitState s{toEigen(os.position_m), toEigen(os.velocity_m_s)};
        if (os.source == OrbitSource::STATE_ECEF) {
            // v_itrs = M·v_gcrs − ω×r_itrs (polar motion is zero by default).
            const Eigen::Vector3d w(0.0, 0.0, geo::EARTH_ROTATION_RATE_RAD_S);
            const Eigen::Vector3d r_i = s.pos_gcrs_m;
            const Eigen::Vector3d v_i = s.vel_gcrs_m_s;
            s.pos_gcrs_m = m0->transpose() * r_i;
            s.vel_gcrs_m_s = m0->transpose() * (v_i + w.cross(r_i));
        }
        auto e = elementsFromState(s);
        if (!e) {
            return fail(ErrorCode::INVALID_ARGUMENT,
                        "scenario " + sc.name + ": " + e.error().message);
        }
        el = *e;
    }
    KeplerJ2Orbit orbit(el, t0, os.j2);

    Scenario scn = sc;
    if (auto ev = resolveEvents(scn, orbit.period_s(),
                                Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(
                                    sc.spacecraft.matrix.data()));
        !ev) {
        return tl::unexpected(ev.error());
    }
    const double duration = sc.duration_s > 0.0 ? sc.duration_s : sc.orbits * orbit.period_s();
    const auto count =
        static_cast<std::uint64_t>(std::floor(duration / sc.sampleInterval_s + 1e-9));
    if (count == 0) {
        return fail(ErrorCode::INVALID_ARGUMENT,
                    "scenario " + sc.name + ": duration shorter than one sample interval");
    }
    const double tEnd = t0 + static_cast<double>(count - 1) * sc.sampleInterval_s;
    if (auto m1 = geo::gcrsToItrsMatrixExact(tEnd, frameConfig); !m1) {
        return tl::unexpected(
            geo::describe(m1.error(), geo::PositionFrame::GCRS, tEnd, Eigen::Vector3d::Zero()));
    }

    Simulator sim(scn, truth, crustal, orbit);
    sim.m_count = count;
    sim.m_frames = frames;

    // Truth parameters.
    const SpacecraftSpec& sp = sc.spacecraft;
    TruthParams& tp = sim.m_truth;
    tp.matrix = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(sp.matrix.data());
    tp.offset_nT = toEigen(sp.offset_nT);
    fillDerived(tp);
    tp.payload_nT_per_A = toEigen(sp.payloadCoeff_nT_per_A);
    tp.array_nT_per_A = toEigen(sp.arrayCoeff_nT_per_A);
    tp.temp_nT_per_C = toEigen(sp.tempCoeff_nT_per_C);
    tp.sensorSigma_nT = sc.sensor.noise_nT;
    tp.quantum_nT = 1000.0 / sc.sensor.countsPerUt;
    sim.m_invMatrix = tp.matrix.inverse();
    sim.m_matrixNow = tp.matrix;

    // Attitude.
    const AttitudeSpec& as = sc.attitude;
    sim.m_dcmBody0 = euler321(as.initialEuler_deg);
    sim.m_dcmSensorBody = euler321(as.sensorEuler_deg);
    if (as.mode == AttitudeMode::TUMBLING) {
        sim.m_rate_B_rad_s = toEigen(as.rate_deg_s) * DEG;
    } else if (as.mode == AttitudeMode::SPIN) {
        const double ra = as.spinAxisRa_deg * DEG;
        const double dec = as.spinAxisDec_deg * DEG;
        const Eigen::Vector3d z(std::cos(dec) * std::cos(ra), std::cos(dec) * std::sin(ra),
                                std::sin(dec));
        Eigen::Vector3d x = Eigen::Vector3d::UnitZ().cross(z);
        x = x.norm() < 1e-9 ? Eigen::Vector3d::UnitX() : x.normalized();
        const Eigen::Vector3d y = z.cross(x);
        sim.m_dcmBody0.row(0) = x.transpose();
        sim.m_dcmBody0.row(1) = y.transpose();
        sim.m_dcmBody0.row(2) = z.transpose();
        sim.m_rate_B_rad_s = Eigen::Vector3d(0.0, 0.0, as.spinRate_deg_s * DEG);
    }

    // Environment.
    sim.m_north_itrs = geomagneticNorthItrs(sc.field.poleLat_deg, sc.field.poleLon_deg);
    sim.m_dst = DstSeries(sc.field.dst_nT, sc.field.dstSeries);

    // Random streams: one draw from the injected generator, split into independent seeds.
    std::uint64_t s = rng();
    sim.m_rngNoise.seed(splitmix(s));
    sim.m_rngAurora.seed(splitmix(s));
    sim.m_rngOutlier.seed(splitmix(s));
    sim.m_rngPayload.seed(splitmix(s));
    sim.m_aurora =
        Eigen::Vector3d(gauss(sim.m_rngAurora), gauss(sim.m_rngAurora), gauss(sim.m_rngAurora));
    sim.m_temp_C = sc.housekeeping.initialTemp_C;
    sim.m_lastT = t0;
    const PayloadSpec& ps = sc.housekeeping.payload;
    sim.m_nextRandomPayload_s = ps.randomPerDay > 0.0 ? -std::log(1.0 - uniform(sim.m_rngPayload)) *
                                                            86400.0 / ps.randomPerDay
                                                      : 1e300;
    return sim;
}

TruthParams Simulator::truthAt(double t_unix_s) const noexcept {
    TruthParams tp = m_truth;
    const double dt = t_unix_s - m_sc.epoch_unix_s;
    for (const ScenarioEvent& e : m_sc.events) {
        switch (e.kind) {
            case EventKind::OFFSET_STEP:
                if (dt >= e.start_s) {
                    tp.offset_nT += toEigen(e.offset_nT);
                }
                break;
            case EventKind::OFFSET_DRIFT:
                if (dt > e.start_s) {
                    tp.offset_nT += toEigen(e.rate_nT_per_s) * (std::min(dt, e.end_s) - e.start_s);
                }
                break;
            case EventKind::GAIN_STEP:
                if (dt >= e.start_s) {
                    tp.matrix.diagonal() += toEigen(e.gainDelta);
                }
                break;
        }
    }
    fillDerived(tp);
    return tp;
}

std::vector<EventTruth> Simulator::eventTruths() const {
    std::vector<EventTruth> out;
    const double dt = m_sc.sampleInterval_s;
    const double t0 = m_sc.epoch_unix_s;
    const double last = static_cast<double>(m_count - 1) * dt;
    for (const ScenarioEvent& e : m_sc.events) {
        EventTruth et;
        et.event = e;
        et.t_unix_s = t0 + e.start_s;
        et.firstSample = static_cast<std::uint64_t>(std::ceil(e.start_s / dt - 1e-9));
        const double k = static_cast<double>(et.firstSample);
        et.before = truthAt(et.firstSample > 0 ? t0 + (k - 1.0) * dt : t0 - 1.0);
        et.after = e.kind == EventKind::OFFSET_DRIFT ? truthAt(t0 + std::min(last, e.end_s))
                                                     : truthAt(t0 + k * dt);
        out.push_back(et);
    }
    return out;
}

Eigen::Matrix3d Simulator::dcmBodyGcrs(double t_unix_s, const OrbitState& s) const noexcept {
    const double dt = t_unix_s - m_sc.epoch_unix_s;
    switch (m_sc.attitude.mode) {
        case AttitudeMode::INERTIAL:
            return m_dcmBody0;
        case AttitudeMode::TUMBLING:
        case AttitudeMode::SPIN: {
            // Constant body rate ω: dC/dt = −[ω×]·C, so C(t) = exp(−[ω×]·t)·C0.
            const double w = m_rate_B_rad_s.norm();
            if (w == 0.0) {
                return m_dcmBody0;
            }
            return Eigen::AngleAxisd(-w * dt, m_rate_B_rad_s / w).toRotationMatrix() * m_dcmBody0;
        }
        case AttitudeMode::NADIR: {
            const Eigen::Vector3d z = -s.pos_gcrs_m.normalized();
            const Eigen::Vector3d y = -s.pos_gcrs_m.cross(s.vel_gcrs_m_s).normalized();
            const Eigen::Vector3d x = y.cross(z);
            Eigen::Matrix3d c;
            c.row(0) = x.transpose();
            c.row(1) = y.transpose();
            c.row(2) = z.transpose();
            return c;
        }
    }
    return m_dcmBody0;
}

SimStatus Simulator::next(SimSample& out) noexcept {
    if (m_k >= m_count) {
        return SimStatus::END;
    }
    const std::uint64_t k = m_k++;
    const double t = m_sc.epoch_unix_s + static_cast<double>(k) * m_sc.sampleInterval_s;
    const double dtEpoch = t - m_sc.epoch_unix_s;
    const double step = k == 0 ? 0.0 : t - m_lastT;
    m_lastT = t;
    out.index = k;
    out.t_unix_s = t;

    // Orbit and frames.
    out.orbit = m_orbit.at(t);
    auto m = m_frames.gcrsToItrsMatrix(t);
    if (!m) {
        return SimStatus::FRAME_FAULT;
    }
    out.pos_itrs_m = *m * out.orbit.pos_gcrs_m;
    auto g = geo::itrsToGeodetic(out.pos_itrs_m);
    if (!g) {
        return SimStatus::FRAME_FAULT;
    }
    out.geodetic = *g;
    switch (m_sc.output.frame) {
        case OutputFrame::ECI:
            out.pos_out = out.orbit.pos_gcrs_m;
            break;
        case OutputFrame::ECEF:
            out.pos_out = out.pos_itrs_m;
            break;
        case OutputFrame::TEME: {
            auto p = m_frames.fromItrs(geo::PositionFrame::TEME, t, out.pos_itrs_m);
            if (!p) {
                return SimStatus::FRAME_FAULT;
            }
            out.pos_out = *p;
            break;
        }
        case OutputFrame::GEODETIC:
            out.pos_out = Eigen::Vector3d(g->lat_deg, g->lon_deg, g->alt_m);
            break;
    }

    // Sun and eclipse (the Sun moves 0.04° per minute: refresh once a minute).
    if (std::abs(t - m_sunT) > 60.0) {
        m_sun_gcrs_m = sunPositionGcrs_m(t);
        m_sunT = t;
    }
    out.eclipse = inCylindricalShadow(out.orbit.pos_gcrs_m, m_sun_gcrs_m);

    // True field in ITRS.
    if (!m_truthField->fieldItrs(t, out.geodetic, out.pos_itrs_m, out.fieldMain_itrs_nT)) {
        return SimStatus::FIELD_OUT_OF_RANGE;
    }
    out.fieldCrustal_itrs_nT.setZero();
    if (m_crustal != nullptr &&
        !m_crustal->fieldItrs(t, out.geodetic, out.pos_itrs_m, out.fieldCrustal_itrs_nT)) {
        return SimStatus::FIELD_OUT_OF_RANGE;
    }
    const FieldSpec& fs = m_sc.field;
    out.dst_nT = m_dst.at(dtEpoch);
    out.fieldRing_itrs_nT = fs.ringCurrent
                                ? Eigen::Vector3d(fs.ringCoefficient * out.dst_nT * m_north_itrs)
                                : Eigen::Vector3d::Zero();
    out.mlat_deg =
        std::asin(std::clamp(out.pos_itrs_m.normalized().dot(m_north_itrs), -1.0, 1.0)) / DEG;
    // Auroral process: exact first-order Gauss–Markov update, always advanced so that the
    // random sequence does not depend on where the orbit goes.
    {
        const double phi = std::exp(-step / fs.auroralCorrelation_s);
        const double q = std::sqrt(std::max(0.0, 1.0 - phi * phi));
        for (int i = 0; i < 3; ++i) {
            m_aurora[i] = phi * m_aurora[i] + q * gauss(m_rngAurora);
        }
    }
    out.auroralWeight = fs.auroral ? auroralWeight(std::abs(out.mlat_deg), fs.auroralMinMlat_deg,
                                                   fs.auroralMaxMlat_deg, fs.auroralEdge_deg)
                                   : 0.0;
    const double storm = 1.0 + fs.auroralStormGain * std::max(0.0, -out.dst_nT) / 100.0;
    out.fieldAuroral_itrs_nT = out.auroralWeight * fs.auroralSigma_nT * storm * m_aurora;
    out.fieldTrue_itrs_nT = out.fieldMain_itrs_nT + out.fieldCrustal_itrs_nT +
                            out.fieldRing_itrs_nT + out.fieldAuroral_itrs_nT;

    // Attitude → sensor frame.
    const Eigen::Matrix3d dcmBody = dcmBodyGcrs(t, out.orbit);
    out.dcm_S_gcrs = m_dcmSensorBody * dcmBody;
    out.fieldTrue_S_nT = out.dcm_S_gcrs * (m->transpose() * out.fieldTrue_itrs_nT);

    // Housekeeping.
    const HousekeepingSpec& hk = m_sc.housekeeping;
    const PayloadSpec& ps = hk.payload;
    bool payloadOn = false;
    if (ps.period_s > 0.0 && dtEpoch >= ps.start_s) {
        payloadOn = std::fmod(dtEpoch - ps.start_s, ps.period_s) < ps.duration_s;
    }
    while (dtEpoch >= m_nextRandomPayload_s) {
        m_randomPayloadEnd_s = m_nextRandomPayload_s + ps.randomDuration_s;
        m_nextRandomPayload_s += -std::log(1.0 - uniform(m_rngPayload)) * 86400.0 / ps.randomPerDay;
    }
    payloadOn = payloadOn || dtEpoch < m_randomPayloadEnd_s;
    out.payloadCurrent_A = payloadOn ? ps.current_A : 0.0;
    out.arrayCurrent_A = out.eclipse ? 0.0 : hk.arrayCurrent_A;
    const double target = out.eclipse ? hk.eclipseTemp_C : hk.sunlitTemp_C;
    m_temp_C = target + (m_temp_C - target) * std::exp(-step / hk.thermalTimeConstant_s);
    out.temp_C = m_temp_C;

    // Spacecraft fields and sensor, with the calibration events active at t.
    const TruthParams& tp = m_truth;
    Eigen::Vector3d offset = tp.offset_nT;
    Eigen::Vector3d gainSum = Eigen::Vector3d::Zero();
    std::size_t gainSteps = 0;
    for (const ScenarioEvent& e : m_sc.events) {
        switch (e.kind) {
            case EventKind::OFFSET_STEP:
                if (dtEpoch >= e.start_s) {
                    offset += toEigen(e.offset_nT);
                }
                break;
            case EventKind::OFFSET_DRIFT:
                if (dtEpoch > e.start_s) {
                    offset += toEigen(e.rate_nT_per_s) * (std::min(dtEpoch, e.end_s) - e.start_s);
                }
                break;
            case EventKind::GAIN_STEP:
                if (dtEpoch >= e.start_s) {
                    gainSum += toEigen(e.gainDelta);
                    ++gainSteps;
                }
                break;
        }
    }
    if (gainSteps != m_gainStepsActive) {
        m_matrixNow = tp.matrix;
        m_matrixNow.diagonal() += gainSum;
        m_invMatrix = m_matrixNow.inverse();
        m_gainStepsActive = gainSteps;
    }
    out.matrixTrue = m_matrixNow;
    out.offsetTrue_nT = offset;
    out.fieldRaw_S_nT = m_invMatrix * out.fieldTrue_S_nT + offset +
                        tp.payload_nT_per_A * out.payloadCurrent_A +
                        tp.array_nT_per_A * out.arrayCurrent_A + tp.temp_nT_per_C * out.temp_C;
    const SensorSpec& ss = m_sc.sensor;
    out.outlier = uniform(m_rngOutlier) < ss.outlierFraction;
    if (out.outlier) {
        const auto axis = static_cast<int>(m_rngOutlier() % 3);
        const double sign = (m_rngOutlier() & 1U) != 0 ? 1.0 : -1.0;
        out.fieldRaw_S_nT[axis] += sign * ss.outlier_nT;
    }
    const double limit = std::floor(ss.saturation_uT * ss.countsPerUt);
    out.saturated = false;
    for (int i = 0; i < 3; ++i) {
        const double noisy = out.fieldRaw_S_nT[i] + ss.noise_nT * gauss(m_rngNoise);
        double c = std::nearbyint(noisy / tp.quantum_nT);
        if (std::abs(c) > limit) {
            c = std::copysign(limit, c);
            out.saturated = true;
        }
        out.counts[static_cast<std::size_t>(i)] = static_cast<std::int32_t>(c);
        out.fieldMeasured_S_nT[i] = c * tp.quantum_nT;
    }
    if (m_sc.output.onboardCalibration) {
        const OutputSpec& o = m_sc.output;
        for (int i = 0; i < 3; ++i) {
            const auto u = static_cast<std::size_t>(i);
            out.fieldDownlink_S_nT[i] =
                o.onboardGain[u] * (out.fieldMeasured_S_nT[i] + o.onboardBias_nT[u]);
        }
    } else {
        out.fieldDownlink_S_nT = out.fieldMeasured_S_nT;
    }
    return SimStatus::OK;
}

}  // namespace magcal::sim
