// SPDX-License-Identifier: MIT
/// @file scenario.cpp
/// @brief Scenario TOML → struct, with every key checked (type, range) and unknown keys refused.

#include "sim/scenario.hpp"

#include <cmath>
#include <set>
#include <string>

#include <toml++/toml.h>
#include <Eigen/Eigenvalues>

#include "core/time.hpp"

namespace magcal::sim {

std::string_view toString(AttitudeMode mode) noexcept {
    switch (mode) {
        case AttitudeMode::INERTIAL:
            return "inertial";
        case AttitudeMode::TUMBLING:
            return "tumbling";
        case AttitudeMode::SPIN:
            return "spin";
        case AttitudeMode::NADIR:
            return "nadir";
    }
    return "?";
}

namespace {

#define MAGCAL_TRY(expr)                                  \
    do {                                                  \
        if (auto r_ = (expr); !r_) {                      \
            return tl::unexpected(std::move(r_.error())); \
        }                                                 \
    } while (false)

std::string fmt(double v) {
    char b[32];
    std::snprintf(b, sizeof b, "%.10g", v);
    return b;
}

/// One TOML table with the keys read from it remembered, so leftovers are "unknown key" errors.
class Tab {
public:
    Tab(const toml::table* t, std::string path, std::string_view src, std::uint32_t line)
        : m_t(t), m_path(std::move(path)), m_src(src), m_line(line) {}

    tl::unexpected<Error> err(const toml::node* n, const std::string& key,
                              const std::string& msg) const {
        const auto line = n != nullptr ? n->source().begin.line : m_line;
        return tl::unexpected(
            Error{ErrorCode::INVALID_ARGUMENT,
                  std::string(m_src) + ":" + std::to_string(line) + ": " + name(key) + ": " + msg});
    }
    std::string name(const std::string& key) const {
        return m_path.empty() ? key : m_path + "." + key;
    }
    const toml::node* get(const std::string& key) {
        m_used.insert(key);
        return m_t != nullptr ? m_t->get(key) : nullptr;
    }
    bool has(const std::string& key) const { return m_t != nullptr && m_t->contains(key); }

    Result<void> num(const std::string& key, double& out, double lo, double hi,
                     const char* unit = "") {
        const toml::node* n = get(key);
        if (n == nullptr) {
            return {};
        }
        if (!n->is_number()) {
            return err(n, key, "expected a number");
        }
        const double v = n->value<double>().value_or(NAN);
        if (!std::isfinite(v) || v < lo || v > hi) {
            return err(n, key,
                       "must be in [" + fmt(lo) + ", " + fmt(hi) + "]" + unit + ", got " + fmt(v));
        }
        out = v;
        return {};
    }
    Result<void> boolean(const std::string& key, bool& out) {
        const toml::node* n = get(key);
        if (n == nullptr) {
            return {};
        }
        if (!n->is_boolean()) {
            return err(n, key, "expected true or false");
        }
        out = *n->value<bool>();
        return {};
    }
    Result<void> str(const std::string& key, std::string& out) {
        const toml::node* n = get(key);
        if (n == nullptr) {
            return {};
        }
        if (!n->is_string()) {
            return err(n, key, "expected a string");
        }
        out = *n->value<std::string>();
        return {};
    }
    /// A string that must be one of `choices` ("a|b|c"); `index` gets its position.
    Result<void> choice(const std::string& key, const std::vector<std::string>& choices,
                        int& index) {
        std::string s;
        MAGCAL_TRY(str(key, s));
        if (!has(key)) {
            return {};
        }
        for (std::size_t i = 0; i < choices.size(); ++i) {
            if (choices[i] == s) {
                index = static_cast<int>(i);
                return {};
            }
        }
        std::string all;
        for (const auto& c : choices) {
            all += (all.empty() ? "" : "|") + c;
        }
        return err(get(key), key, "unknown value \"" + s + "\" (expected " + all + ")");
    }
    Result<void> vec(const std::string& key, double* out, std::size_t n, double lo, double hi,
                     const char* unit = "") {
        const toml::node* node = get(key);
        if (node == nullptr) {
            return {};
        }
        const toml::array* a = node->as_array();
        if (a == nullptr || a->size() != n) {
            return err(node, key, "expected an array of " + std::to_string(n) + " numbers");
        }
        for (std::size_t i = 0; i < n; ++i) {
            const toml::node& e = *a->get(i);
            const double v = e.value<double>().value_or(NAN);
            if (!e.is_number() || !std::isfinite(v) || v < lo || v > hi) {
                return err(node, key,
                           "element " + std::to_string(i + 1) + " must be a number in [" + fmt(lo) +
                               ", " + fmt(hi) + "]" + unit);
            }
            out[i] = v;
        }
        return {};
    }
    Result<void> vec3(const std::string& key, Vec3& out, double lo, double hi,
                      const char* unit = "") {
        return vec(key, out.data(), 3, lo, hi, unit);
    }
    Result<Tab> sub(const std::string& key) {
        const toml::node* n = get(key);
        if (n == nullptr) {
            return Tab(nullptr, name(key), m_src, m_line);
        }
        if (!n->is_table()) {
            return err(n, key, "expected a table [" + name(key) + "]");
        }
        return Tab(n->as_table(), name(key), m_src, n->source().begin.line);
    }
    Result<void> finish() const {
        if (m_t == nullptr) {
            return {};
        }
        for (auto&& [k, v] : *m_t) {
            const std::string key(k.str());
            if (m_used.count(key) == 0) {
                return err(&v, key, "unknown key (see lib/sim/README.md for the schema)");
            }
        }
        return {};
    }
    bool present() const { return m_t != nullptr; }
    std::string_view source() const { return m_src; }

private:
    const toml::table* m_t;
    std::string m_path;
    std::string_view m_src;
    std::uint32_t m_line;
    std::set<std::string> m_used;
};

constexpr double BIG = 1e12;

Result<void> parseScenarioTable(Tab& root, Scenario& sc) {
    auto sTab = root.sub("scenario");
    MAGCAL_TRY(sTab);
    Tab& s = *sTab;
    MAGCAL_TRY(s.str("name", sc.name));
    MAGCAL_TRY(s.str("description", sc.description));
    {
        const toml::node* n = s.get("epoch");
        if (n == nullptr) {
            return s.err(nullptr, "epoch",
                         "missing (an ISO 8601 UTC time, e.g. \"2026-06-01T00:00:00Z\")");
        }
        std::string text;
        if (n->is_string()) {
            text = *n->value<std::string>();
        } else if (n->is_date_time()) {
            const auto dt = *n->value<toml::date_time>();
            char b[64];
            const int off = dt.offset ? dt.offset->minutes : 0;
            std::snprintf(b, sizeof b, "%04d-%02d-%02dT%02d:%02d:%02d.%09u%+03d:%02d",
                          static_cast<int>(dt.date.year), static_cast<int>(dt.date.month),
                          static_cast<int>(dt.date.day), static_cast<int>(dt.time.hour),
                          static_cast<int>(dt.time.minute), static_cast<int>(dt.time.second),
                          static_cast<unsigned>(dt.time.nanosecond), off / 60, std::abs(off % 60));
            text = b;
        } else {
            return s.err(n, "epoch", "expected an ISO 8601 UTC time string");
        }
        auto t = time::parseTime(text);
        if (!t) {
            return s.err(n, "epoch", t.error().message);
        }
        sc.epoch_unix_s = *t;
    }
    MAGCAL_TRY(s.num("duration_s", sc.duration_s, 0.0, 400.0 * 86400.0, " s"));
    MAGCAL_TRY(s.num("orbits", sc.orbits, 0.0, 10000.0));
    MAGCAL_TRY(s.num("sample_interval_s", sc.sampleInterval_s, 1e-3, 86400.0, " s"));
    {
        double seed = 1.0;
        MAGCAL_TRY(s.num("seed", seed, 0.0, 9007199254740992.0));
        if (seed != std::floor(seed)) {
            return s.err(s.get("seed"), "seed", "must be a non-negative integer");
        }
        sc.seed = static_cast<std::uint64_t>(seed);
    }
    if (sc.duration_s <= 0.0 && sc.orbits <= 0.0) {
        return s.err(nullptr, "duration_s", "either duration_s or orbits must be > 0");
    }
    return s.finish();
}

Result<void> parseOrbit(Tab& root, Scenario& sc) {
    auto tab = root.sub("orbit");
    MAGCAL_TRY(tab);
    Tab& o = *tab;
    OrbitSpec& spec = sc.orbit;
    int src = 0;
    MAGCAL_TRY(o.choice("source", {"elements", "eci", "ecef"}, src));
    spec.source = static_cast<OrbitSource>(src);
    MAGCAL_TRY(o.num("altitude_km", spec.altitude_km, 100.0, 50000.0, " km"));
    MAGCAL_TRY(o.num("semi_major_axis_km", spec.semiMajorAxis_km, 6478.0, 60000.0, " km"));
    MAGCAL_TRY(o.num("eccentricity", spec.eccentricity, 0.0, 0.9));
    MAGCAL_TRY(o.num("inclination_deg", spec.inclination_deg, 0.0, 180.0, " deg"));
    MAGCAL_TRY(o.boolean("sun_synchronous", spec.sunSynchronous));
    MAGCAL_TRY(o.num("raan_deg", spec.raan_deg, -360.0, 360.0, " deg"));
    if (o.has("ltan_h")) {
        double v = 0.0;
        MAGCAL_TRY(o.num("ltan_h", v, 0.0, 24.0, " h"));
        spec.ltan_h = v;
    } else {
        (void)o.get("ltan_h");
    }
    MAGCAL_TRY(o.num("arg_perigee_deg", spec.argPerigee_deg, -360.0, 360.0, " deg"));
    MAGCAL_TRY(o.num("mean_anomaly_deg", spec.meanAnomaly_deg, -360.0, 360.0, " deg"));
    MAGCAL_TRY(o.vec3("position_m", spec.position_m, -1e9, 1e9, " m"));
    MAGCAL_TRY(o.vec3("velocity_m_s", spec.velocity_m_s, -2e4, 2e4, " m/s"));
    MAGCAL_TRY(o.boolean("j2", spec.j2));
    if (spec.source != OrbitSource::ELEMENTS && !o.has("position_m")) {
        return o.err(nullptr, "position_m", "required when source is eci or ecef");
    }
    if (spec.source != OrbitSource::ELEMENTS && !o.has("velocity_m_s")) {
        return o.err(nullptr, "velocity_m_s", "required when source is eci or ecef");
    }
    if (spec.source != OrbitSource::ELEMENTS) {
        const double r = std::hypot(spec.position_m[0], spec.position_m[1], spec.position_m[2]);
        if (r < 6478e3) {
            return o.err(o.get("position_m"), "position_m",
                         "radius " + fmt(r) + " m is below 100 km altitude");
        }
    }
    return o.finish();
}

Result<void> parseAttitude(Tab& root, Scenario& sc) {
    auto tab = root.sub("attitude");
    MAGCAL_TRY(tab);
    Tab& a = *tab;
    AttitudeSpec& spec = sc.attitude;
    int mode = static_cast<int>(spec.mode);
    MAGCAL_TRY(a.choice("mode", {"inertial", "tumbling", "spin", "nadir"}, mode));
    spec.mode = static_cast<AttitudeMode>(mode);
    MAGCAL_TRY(a.vec3("rate_deg_s", spec.rate_deg_s, -360.0, 360.0, " deg/s"));
    MAGCAL_TRY(a.vec3("initial_euler_deg", spec.initialEuler_deg, -360.0, 360.0, " deg"));
    MAGCAL_TRY(a.num("spin_axis_ra_deg", spec.spinAxisRa_deg, -360.0, 360.0, " deg"));
    MAGCAL_TRY(a.num("spin_axis_dec_deg", spec.spinAxisDec_deg, -90.0, 90.0, " deg"));
    MAGCAL_TRY(a.num("spin_rate_deg_s", spec.spinRate_deg_s, -360.0, 360.0, " deg/s"));
    MAGCAL_TRY(a.vec3("sensor_euler_deg", spec.sensorEuler_deg, -360.0, 360.0, " deg"));
    return a.finish();
}

Result<void> parseField(Tab& root, Scenario& sc) {
    auto tab = root.sub("field");
    MAGCAL_TRY(tab);
    Tab& f = *tab;
    FieldSpec& spec = sc.field;
    MAGCAL_TRY(f.str("truth_model", spec.truthModel));
    if (spec.truthModel.empty()) {
        return f.err(f.get("truth_model"), "truth_model", "empty model name");
    }
    MAGCAL_TRY(f.boolean("crustal", spec.crustal));
    MAGCAL_TRY(f.num("pole_lat_deg", spec.poleLat_deg, -90.0, 90.0, " deg"));
    MAGCAL_TRY(f.num("pole_lon_deg", spec.poleLon_deg, -360.0, 360.0, " deg"));
    MAGCAL_TRY(f.num("dipole_b0_nT", spec.dipoleB0_nT, 1000.0, 100000.0, " nT"));
    {
        auto rt = f.sub("ring_current");
        MAGCAL_TRY(rt);
        Tab& r = *rt;
        MAGCAL_TRY(r.boolean("enabled", spec.ringCurrent));
        MAGCAL_TRY(r.num("coefficient", spec.ringCoefficient, -5.0, 5.0));
        MAGCAL_TRY(r.num("dst_nT", spec.dst_nT, -2000.0, 200.0, " nT"));
        if (const toml::node* n = r.get("dst_series"); n != nullptr) {
            const toml::array* arr = n->as_array();
            if (arr == nullptr || arr->empty()) {
                return r.err(n, "dst_series", "expected an array of [hours, dst_nT] pairs");
            }
            double lastH = -BIG;
            for (std::size_t i = 0; i < arr->size(); ++i) {
                const toml::array* pair = arr->get(i)->as_array();
                const auto h = pair != nullptr && pair->size() == 2 && pair->get(0)->is_number()
                                   ? pair->get(0)->value<double>()
                                   : std::nullopt;
                const auto d = pair != nullptr && pair->size() == 2 && pair->get(1)->is_number()
                                   ? pair->get(1)->value<double>()
                                   : std::nullopt;
                if (!h || !d || !std::isfinite(*h) || !std::isfinite(*d)) {
                    return r.err(n, "dst_series",
                                 "element " + std::to_string(i + 1) + " must be [hours, dst_nT]");
                }
                if (*h <= lastH) {
                    return r.err(n, "dst_series",
                                 "hours must increase (element " + std::to_string(i + 1) + ")");
                }
                if (*d < -2000.0 || *d > 200.0) {
                    return r.err(
                        n, "dst_series",
                        "Dst must be in [-2000, 200] nT (element " + std::to_string(i + 1) + ")");
                }
                lastH = *h;
                spec.dstSeries.emplace_back(*h, *d);
            }
        }
        MAGCAL_TRY(r.finish());
    }
    {
        auto at = f.sub("auroral");
        MAGCAL_TRY(at);
        Tab& a = *at;
        MAGCAL_TRY(a.boolean("enabled", spec.auroral));
        MAGCAL_TRY(a.num("sigma_nT", spec.auroralSigma_nT, 0.0, 5000.0, " nT"));
        MAGCAL_TRY(a.num("correlation_time_s", spec.auroralCorrelation_s, 1.0, 1e5, " s"));
        MAGCAL_TRY(a.num("min_mlat_deg", spec.auroralMinMlat_deg, 0.0, 90.0, " deg"));
        MAGCAL_TRY(a.num("max_mlat_deg", spec.auroralMaxMlat_deg, 0.0, 90.0, " deg"));
        MAGCAL_TRY(a.num("edge_deg", spec.auroralEdge_deg, 0.0, 30.0, " deg"));
        MAGCAL_TRY(a.num("storm_gain", spec.auroralStormGain, 0.0, 100.0));
        if (spec.auroralMaxMlat_deg < spec.auroralMinMlat_deg) {
            return a.err(a.get("max_mlat_deg"), "max_mlat_deg", "must be >= min_mlat_deg");
        }
        MAGCAL_TRY(a.finish());
    }
    return f.finish();
}

Result<void> parseSpacecraft(Tab& root, Scenario& sc) {
    auto tab = root.sub("spacecraft");
    MAGCAL_TRY(tab);
    Tab& s = *tab;
    SpacecraftSpec& spec = sc.spacecraft;
    const bool paper = s.has("gain") || s.has("bias_nT");
    const bool matrix = s.has("matrix") || s.has("offset_nT");
    if (paper && matrix) {
        return s.err(s.get("matrix"), "matrix",
                     "give either gain/bias_nT (paper form) or matrix/offset_nT, not both");
    }
    if (paper) {
        Vec3 g{1, 1, 1};
        Vec3 b{0, 0, 0};
        MAGCAL_TRY(s.vec3("gain", g, 0.05, 20.0));
        MAGCAL_TRY(s.vec3("bias_nT", b, -1e6, 1e6, " nT"));
        spec.matrix = {g[0], 0, 0, 0, g[1], 0, 0, 0, g[2]};
        spec.offset_nT = {-b[0], -b[1], -b[2]};
        spec.paperForm = true;
    } else {
        MAGCAL_TRY(s.vec("matrix", spec.matrix.data(), 9, -20.0, 20.0));
        MAGCAL_TRY(s.vec3("offset_nT", spec.offset_nT, -1e6, 1e6, " nT"));
        Eigen::Matrix3d m =
            Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(spec.matrix.data());
        if ((m - m.transpose()).cwiseAbs().maxCoeff() > 1e-12 * m.cwiseAbs().maxCoeff()) {
            return s.err(s.get("matrix"), "matrix",
                         "must be symmetric (a rotation cannot be observed from magnitudes)");
        }
        const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(m);
        if (es.eigenvalues().minCoeff() <= 0.05) {
            return s.err(s.get("matrix"), "matrix",
                         "must be positive definite (smallest eigenvalue " +
                             fmt(es.eigenvalues().minCoeff()) + " <= 0.05)");
        }
    }
    MAGCAL_TRY(s.vec3("payload_coeff_nT_per_a", spec.payloadCoeff_nT_per_A, -1e6, 1e6, " nT/A"));
    MAGCAL_TRY(s.vec3("array_coeff_nT_per_a", spec.arrayCoeff_nT_per_A, -1e6, 1e6, " nT/A"));
    MAGCAL_TRY(s.vec3("temp_coeff_nT_per_c", spec.tempCoeff_nT_per_C, -1e4, 1e4, " nT/degC"));
    return s.finish();
}

Result<void> parseHousekeeping(Tab& root, Scenario& sc) {
    auto tab = root.sub("housekeeping");
    MAGCAL_TRY(tab);
    Tab& h = *tab;
    HousekeepingSpec& spec = sc.housekeeping;
    MAGCAL_TRY(h.num("array_current_a", spec.arrayCurrent_A, 0.0, 100.0, " A"));
    MAGCAL_TRY(h.num("sunlit_temp_c", spec.sunlitTemp_C, -150.0, 150.0, " degC"));
    MAGCAL_TRY(h.num("eclipse_temp_c", spec.eclipseTemp_C, -150.0, 150.0, " degC"));
    MAGCAL_TRY(h.num("thermal_time_constant_s", spec.thermalTimeConstant_s, 1.0, 1e6, " s"));
    MAGCAL_TRY(h.num("initial_temp_c", spec.initialTemp_C, -150.0, 150.0, " degC"));
    auto pt = h.sub("payload");
    MAGCAL_TRY(pt);
    Tab& p = *pt;
    PayloadSpec& ps = spec.payload;
    MAGCAL_TRY(p.num("current_a", ps.current_A, 0.0, 100.0, " A"));
    MAGCAL_TRY(p.num("period_s", ps.period_s, 0.0, 1e7, " s"));
    MAGCAL_TRY(p.num("duration_s", ps.duration_s, 0.0, 1e7, " s"));
    MAGCAL_TRY(p.num("start_s", ps.start_s, 0.0, 1e8, " s"));
    MAGCAL_TRY(p.num("random_per_day", ps.randomPerDay, 0.0, 10000.0, " 1/day"));
    MAGCAL_TRY(p.num("random_duration_s", ps.randomDuration_s, 0.0, 1e6, " s"));
    if (ps.period_s > 0.0 && ps.duration_s > ps.period_s) {
        return p.err(p.get("duration_s"), "duration_s", "longer than period_s");
    }
    MAGCAL_TRY(p.finish());
    return h.finish();
}

Result<void> parseSensor(Tab& root, Scenario& sc) {
    auto tab = root.sub("sensor");
    MAGCAL_TRY(tab);
    Tab& s = *tab;
    SensorSpec& spec = sc.sensor;
    MAGCAL_TRY(s.num("noise_nT", spec.noise_nT, 0.0, 1e5, " nT"));
    MAGCAL_TRY(s.num("counts_per_uT", spec.countsPerUt, 0.01, 1e6, " counts/uT"));
    MAGCAL_TRY(s.num("saturation_uT", spec.saturation_uT, 1.0, 1e5, " uT"));
    MAGCAL_TRY(s.num("outlier_fraction", spec.outlierFraction, 0.0, 1.0));
    MAGCAL_TRY(s.num("outlier_nT", spec.outlier_nT, 0.0, 1e7, " nT"));
    return s.finish();
}

Result<void> parseOutput(Tab& root, Scenario& sc) {
    auto tab = root.sub("output");
    MAGCAL_TRY(tab);
    Tab& o = *tab;
    OutputSpec& spec = sc.output;
    int frame = 0;
    MAGCAL_TRY(o.choice("frame", {"eci", "ecef", "teme", "geodetic"}, frame));
    spec.frame = static_cast<OutputFrame>(frame);
    int tm = 0;
    MAGCAL_TRY(o.choice("time", {"unix", "iso"}, tm));
    spec.isoTime = tm == 1;
    int unit = 0;
    MAGCAL_TRY(o.choice("mag_unit", {"nT", "uT", "mG", "G", "T"}, unit));
    spec.magUnit =
        std::vector<std::string>{"nT", "uT", "mG", "G", "T"}[static_cast<std::size_t>(unit)];
    MAGCAL_TRY(o.boolean("payload_current", spec.payloadCurrent));
    MAGCAL_TRY(o.boolean("eclipse", spec.eclipse));
    MAGCAL_TRY(o.boolean("temp_c", spec.temp));
    MAGCAL_TRY(o.boolean("array_current", spec.arrayCurrent));
    MAGCAL_TRY(o.boolean("counts", spec.counts));
    auto ot = o.sub("onboard");
    MAGCAL_TRY(ot);
    Tab& ob = *ot;
    if (ob.present()) {
        spec.onboardCalibration = true;
        if (!ob.has("gain") || !ob.has("bias_nT")) {
            return ob.err(nullptr, ob.has("gain") ? "bias_nT" : "gain",
                          "output.onboard needs both gain and bias_nT");
        }
        MAGCAL_TRY(ob.vec3("gain", spec.onboardGain, 0.05, 20.0));
        MAGCAL_TRY(ob.vec3("bias_nT", spec.onboardBias_nT, -1e6, 1e6, " nT"));
        MAGCAL_TRY(ob.finish());
    }
    return o.finish();
}

/// `[[events]]`: calibration changes with a time and a size (lib/sim/README.md).
Result<void> parseEvents(Tab& root, Scenario& sc) {
    const toml::node* n = root.get("events");
    if (n == nullptr) {
        return {};
    }
    const toml::array* arr = n->as_array();
    if (arr == nullptr || !arr->is_array_of_tables()) {
        return root.err(n, "events", "expected an array of tables [[events]]");
    }
    for (std::size_t i = 0; i < arr->size(); ++i) {
        const toml::node* en = arr->get(i);
        Tab e(en->as_table(), "events[" + std::to_string(i + 1) + "]", root.source(),
              en->source().begin.line);
        ScenarioEvent ev;
        int kind = -1;
        MAGCAL_TRY(e.choice("type", {"offset_step", "offset_drift", "gain_step"}, kind));
        if (kind < 0) {
            return e.err(nullptr, "type", "missing (offset_step|offset_drift|gain_step)");
        }
        ev.kind = static_cast<EventKind>(kind);
        if (e.has("at_s") == e.has("at_orbit")) {
            return e.err(nullptr, "at_s", "give exactly one of at_s and at_orbit");
        }
        MAGCAL_TRY(e.num("at_s", ev.start_s, 0.0, 400.0 * 86400.0, " s"));
        if (e.has("at_orbit")) {
            double v = 0.0;
            MAGCAL_TRY(e.num("at_orbit", v, 0.0, 10000.0));
            ev.startOrbit = v;
        }
        if (ev.kind == EventKind::OFFSET_DRIFT) {
            if (e.has("until_s") && e.has("until_orbit")) {
                return e.err(e.get("until_s"), "until_s",
                             "give at most one of until_s and until_orbit");
            }
            MAGCAL_TRY(e.num("until_s", ev.end_s, 0.0, 400.0 * 86400.0, " s"));
            if (e.has("until_orbit")) {
                double v = 0.0;
                MAGCAL_TRY(e.num("until_orbit", v, 0.0, 10000.0));
                ev.endOrbit = v;
            }
            if (e.has("rate_nT_per_s") == e.has("rate_nT_per_orbit")) {
                return e.err(nullptr, "rate_nT_per_s",
                             "give exactly one of rate_nT_per_s and rate_nT_per_orbit");
            }
            MAGCAL_TRY(e.vec3("rate_nT_per_s", ev.rate_nT_per_s, -1e4, 1e4, " nT/s"));
            if (e.has("rate_nT_per_orbit")) {
                Vec3 r{0, 0, 0};
                MAGCAL_TRY(e.vec3("rate_nT_per_orbit", r, -1e6, 1e6, " nT/orbit"));
                ev.rate_nT_per_orbit = r;
            }
            if (!ev.startOrbit && !ev.endOrbit && e.has("until_s") && ev.end_s <= ev.start_s) {
                return e.err(e.get("until_s"), "until_s", "must be later than at_s");
            }
            if (ev.startOrbit && ev.endOrbit && *ev.endOrbit <= *ev.startOrbit) {
                return e.err(e.get("until_orbit"), "until_orbit", "must be later than at_orbit");
            }
        } else if (ev.kind == EventKind::OFFSET_STEP) {
            if (!e.has("offset_nT")) {
                return e.err(nullptr, "offset_nT", "missing (the step [x, y, z] in nT)");
            }
            MAGCAL_TRY(e.vec3("offset_nT", ev.offset_nT, -1e6, 1e6, " nT"));
        } else {
            if (!e.has("gain_delta")) {
                return e.err(nullptr, "gain_delta", "missing (the change of diag(M) [x, y, z])");
            }
            MAGCAL_TRY(e.vec3("gain_delta", ev.gainDelta, -1.0, 1.0));
        }
        MAGCAL_TRY(e.finish());
        sc.events.push_back(ev);
    }
    return {};
}

}  // namespace

std::string_view toString(EventKind kind) noexcept {
    switch (kind) {
        case EventKind::OFFSET_STEP:
            return "offset_step";
        case EventKind::OFFSET_DRIFT:
            return "offset_drift";
        case EventKind::GAIN_STEP:
            return "gain_step";
    }
    return "?";
}

Result<Scenario> parseScenario(std::string_view tomlText, std::string_view source) {
    toml::table doc;
    try {
        doc = toml::parse(tomlText, source);
    } catch (const toml::parse_error& e) {
        return fail(ErrorCode::CORRUPT, std::string(source) + ":" +
                                            std::to_string(e.source().begin.line) + ": " +
                                            std::string(e.description()));
    }
    Scenario sc;
    Tab root(&doc, "", source, 1);
    MAGCAL_TRY(parseScenarioTable(root, sc));
    MAGCAL_TRY(parseOrbit(root, sc));
    MAGCAL_TRY(parseAttitude(root, sc));
    MAGCAL_TRY(parseField(root, sc));
    MAGCAL_TRY(parseSpacecraft(root, sc));
    MAGCAL_TRY(parseHousekeeping(root, sc));
    MAGCAL_TRY(parseSensor(root, sc));
    MAGCAL_TRY(parseOutput(root, sc));
    MAGCAL_TRY(parseEvents(root, sc));
    MAGCAL_TRY(root.finish());
    if (sc.name.empty()) {
        sc.name = std::string(source);
    }
    return sc;
}

}  // namespace magcal::sim
