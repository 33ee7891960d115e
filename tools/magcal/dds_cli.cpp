/// @file dds_cli.cpp
#include "dds_cli.hpp"

#include <cmath>
#include <csignal>
#include <cstdarg>
#include <cstdio>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "calib/params.hpp"
#include "dds/names.hpp"

namespace magcal::cli::dds {

using magcal::dds::textOf;
using magcal::dds::toString;
using nlohmann::json;

void addCommonOptions(CLI::App& sub, DdsCommonOptions& opts) {
    sub.add_option("--domain", opts.domain, "DDS domain id (default 0)")->check(CLI::Range(0, 230));
    sub.add_option("--dds-config", opts.config,
                   "Cyclone DDS configuration: file URI(s) and/or XML (default $CYCLONEDDS_URI)");
}

Result<magcal::dds::Participant> makeParticipant(const DdsCommonOptions& opts) {
    magcal::dds::ParticipantOptions o;
    o.domainId = opts.domain;
    o.config = opts.config;
    o.shm = magcal::dds::ShmMode::OFF;
    o.onWarning = [](std::string_view w) {
        std::fprintf(stderr, "magcal: warning: %.*s\n", static_cast<int>(w.size()), w.data());
    };
    return magcal::dds::Participant::create(o);
}

std::atomic<bool>& stopRequested() {
    static std::atomic<bool> flag{false};
    return flag;
}

namespace {
extern "C" void onStopSignal(int) {
    stopRequested().store(true);
}

template <std::size_t N>
json arr(const double (&a)[N]) {
    json j = json::array();
    for (double v : a) {
        j.push_back(v);
    }
    return j;
}
template <std::size_t N>
json arrU(const uint64_t (&a)[N]) {
    json j = json::array();
    for (auto v : a) {
        j.push_back(v);
    }
    return j;
}
/// The names of the set bits of a MagRaw.flags / MagCalibrated.quality_flags word.
json qualityNames(std::uint32_t flags) {
    static constexpr std::pair<std::uint32_t, const char*> NAMES[] = {
        {magcal_QUALITY_SATURATED, "saturated"},
        {magcal_QUALITY_REJECTED, "rejected"},
        {magcal_QUALITY_NO_REFERENCE, "no-reference"},
        {magcal_QUALITY_UNCALIBRATED, "uncalibrated"},
        {magcal_QUALITY_COMPARE_B, "compare-b"},
        {magcal_QUALITY_DEVICE_FAULT, "device-fault"},
        {magcal_QUALITY_HK_STALE, "hk-stale"},
        {magcal_QUALITY_SIMULATED, "simulated"}};
    json j = json::array();
    for (const auto& [bit, name] : NAMES) {
        if ((flags & bit) != 0U) {
            j.push_back(name);
        }
    }
    return j;
}
/// " [simulated]" when the word has QUALITY_SIMULATED: the text form says it on every line.
std::string simulatedTag(std::uint32_t flags) {
    return (flags & magcal_QUALITY_SIMULATED) != 0U ? " [simulated]" : "";
}
json stats(const magcal_FitStats& s) {
    return {{"n", s.n},
            {"mean_abs_nT", s.mean_abs_nT},
            {"rms_nT", s.rms_nT},
            {"max_abs_nT", s.max_abs_nT}};
}
__attribute__((format(printf, 1, 2))) std::string fmt(const char* f, ...) {
    char buf[160];
    va_list args;
    va_start(args, f);
    std::vsnprintf(buf, sizeof buf, f, args);
    va_end(args);
    return buf;
}
/// " 1σ [x, y, z] nT" from the covariance diagonal, " 1σ unknown" when it is all zero, and
/// " [uncalibrated]" when the output is the raw field.
std::string calibratedSigmaText(const magcal_MagCalibrated& s) {
    bool known = false;
    for (double c : s.covariance_S_nT2) {
        known = known || c != 0.0;
    }
    std::string t = known ? fmt(" 1σ [%.1f, %.1f, %.1f] nT", std::sqrt(s.covariance_S_nT2[0]),
                                std::sqrt(s.covariance_S_nT2[4]), std::sqrt(s.covariance_S_nT2[8]))
                          : std::string(" 1σ unknown");
    if ((s.quality_flags & magcal_QUALITY_UNCALIBRATED) != 0U) {
        t += " [uncalibrated]";
    }
    return t;
}
}  // namespace

void installStopHandlers() {
    std::signal(SIGINT, onStopSignal);
    std::signal(SIGTERM, onStopSignal);
}

json toJson(const magcal_ParamSet& s) {
    json hk = json::array();
    for (unsigned k = 0; k < magcal_HK_MAX_TERMS; ++k) {
        if (s.hk_channel[k] != magcal_HK_CHANNEL_NONE) {
            hk.push_back({{"channel", toString(s.hk_channel[k])},
                          {"coeff_S_nT_per_unit",
                           {s.hk_coeff_S_nT_per_unit[3 * k], s.hk_coeff_S_nT_per_unit[3 * k + 1],
                            s.hk_coeff_S_nT_per_unit[3 * k + 2]}}});
        }
    }
    return {{"model", toString(s.model)},
            {"matrix", arr(s.matrix)},
            {"offset_S_nT", arr(s.offset_S_nT)},
            {"hk", hk}};
}

json toJson(const magcal_MagRaw& s) {
    return {{"sensor_id", s.sensor_id},
            {"seq", s.seq},
            {"sample_time_unix_ns", s.sample_time_unix_ns},
            {"publish_time_unix_ns", s.publish_time_unix_ns},
            {"counts_S", {s.counts_S[0], s.counts_S[1], s.counts_S[2]}},
            {"field_S_nT", arr(s.field_S_nT)},
            {"gain_lsb_per_uT", s.gain_lsb_per_uT},
            {"cycle_count", s.cycle_count},
            {"flags", s.flags},
            {"quality", qualityNames(s.flags)}};
}

json toJson(const magcal_MagCalibrated& s) {
    return {{"sensor_id", s.sensor_id},
            {"seq", s.seq},
            {"sample_time_unix_ns", s.sample_time_unix_ns},
            {"field_S_nT", arr(s.field_S_nT)},
            {"covariance_S_nT2", arr(s.covariance_S_nT2)},
            {"ref_magnitude_nT", s.ref_magnitude_nT},
            {"ref_sigma_nT", s.ref_sigma_nT},
            {"residual_nT", s.residual_nT},
            {"param_version", s.param_version},
            {"quality_flags", s.quality_flags},
            {"quality", qualityNames(s.quality_flags)},
            {"reject_reason", toString(s.reject_reason)}};
}

json toJson(const magcal_CalibrationParams& s) {
    return {{"sensor_id", s.sensor_id},
            {"version", s.version},
            {"parent_version", s.parent_version},
            {"created_time_unix_ns", s.created_time_unix_ns},
            {"activated_time_unix_ns", s.activated_time_unix_ns},
            {"origin", toString(s.origin)},
            {"estimator", toString(s.estimator)},
            {"set", toJson(s.param_set)},
            {"sigma", s.sigma_valid
                          ? json{{"matrix", arr(s.sigma.matrix)},
                                 {"offset_S_nT", arr(s.sigma.offset_S_nT)},
                                 {"hk_coeff_S_nT_per_unit", arr(s.sigma.hk_coeff_S_nT_per_unit)}}
                          : json(nullptr)},
            {"condition_number", s.condition_number},
            {"weakest_direction", arr(s.weakest_direction)},
            {"train", stats(s.train)},
            {"validation", stats(s.validation)},
            {"train_start_unix_ns", s.train_start_unix_ns},
            {"train_end_unix_ns", s.train_end_unix_ns},
            {"epochs", s.epochs}};
}

json toJson(const magcal_Status& s) {
    json rejects = json::object();
    for (unsigned i = 1; i < magcal_REJECT_REASON_SLOTS; ++i) {
        if (s.reject_count[i] != 0) {
            const auto name = toString(static_cast<magcal_RejectReason>(i));
            rejects[name == "unknown" ? "slot-" + std::to_string(i) : std::string(name)] =
                s.reject_count[i];
        }
    }
    return {{"sensor_id", s.sensor_id},
            {"idl_version", s.idl_version},
            {"time_unix_ns", s.time_unix_ns},
            {"uptime_s", s.uptime_s},
            {"health", toString(s.health)},
            {"mode", toString(s.mode)},
            {"sample_rate_Hz", s.sample_rate_Hz},
            {"accept_rate_Hz", s.accept_rate_Hz},
            {"publish_rate_Hz", s.publish_rate_Hz},
            {"samples_total", s.samples_total},
            {"samples_accepted", s.samples_accepted},
            {"rejects", rejects},
            {"reject_count", arrU(s.reject_count)},
            {"device_faults", s.device_faults},
            {"bus_errors", s.bus_errors},
            {"samples_lost", s.samples_lost},
            {"residual_rms_nT", s.residual_rms_nT},
            {"validation_rms_nT", s.validation_rms_nT},
            {"step_norm", s.step_norm},
            {"condition_number", s.condition_number},
            {"active_param_version", s.active_param_version},
            {"candidate_param_version", s.candidate_param_version},
            {"compare_state", toString(s.compare_state)},
            {"compare_orbits_done", s.compare_orbits_done},
            {"compare_orbits_total", s.compare_orbits_total},
            {"last_command_id", s.last_command_id},
            {"flags", s.flags},
            {"simulated", (s.flags & magcal_STATUS_SIMULATED) != 0U},
            {"summary", std::string(textOf(s.summary))},
            {"change_detections", s.change_detections},
            {"last_change_unix_ns", s.last_change_unix_ns}};
}

json toJson(const magcal_Command& s) {
    return {{"command_id", s.command_id},
            {"sensor_id", s.sensor_id},
            {"kind", toString(s.kind)},
            {"issued_time_unix_ns", s.issued_time_unix_ns},
            {"mode", toString(s.mode)},
            {"revert_target", toString(s.revert_target)},
            {"target_version", s.target_version},
            {"set_a", toJson(s.set_a)},
            {"set_b", toJson(s.set_b)},
            {"compare_orbits", s.compare_orbits},
            {"issuer", std::string(textOf(s.issuer))}};
}

json toJson(const magcal_CommandAck& s) {
    return {{"command_id", s.command_id},     {"sensor_id", s.sensor_id},
            {"kind", toString(s.kind)},       {"accepted", s.accepted},
            {"reason", toString(s.reason)},   {"param_version", s.param_version},
            {"time_unix_ns", s.time_unix_ns}, {"message", std::string(textOf(s.message))}};
}

json toJson(const magcal_OrbitState& s) {
    return {{"seq", s.seq},
            {"epoch_unix_ns", s.epoch_unix_ns},
            {"frame", toString(s.frame)},
            {"pos_m", arr(s.pos_m)},
            {"vel_m_s", arr(s.vel_m_s)},
            {"pos_sigma_m", s.pos_sigma_m},
            {"source", toString(s.source)},
            {"valid", s.valid}};
}

json toJson(const magcal_Housekeeping& s) {
    return {{"seq", s.seq},
            {"time_unix_ns", s.time_unix_ns},
            {"payload_current_A", s.payload_current_A},
            {"payload_on", s.payload_on},
            {"array_current_A", s.array_current_A},
            {"mtq_dipole_B_Am2", arr(s.mtq_dipole_B_Am2)},
            {"sensor_temperature_C", s.sensor_temperature_C},
            {"board_temperature_C", s.board_temperature_C},
            {"eclipse", s.eclipse},
            {"aux", arr(s.aux)},
            {"valid_mask", s.valid_mask}};
}

json toJson(const magcal_SunVector& s) {
    return {{"seq", s.seq},
            {"time_unix_ns", s.time_unix_ns},
            {"sun_B", arr(s.sun_B)},
            {"sigma_rad", s.sigma_rad},
            {"valid", s.valid}};
}

json toJson(const sensor_msgs_msg_dds__MagneticField_& s) {
    return {{"header",
             {{"stamp", {{"sec", s.header.stamp.sec}, {"nanosec", s.header.stamp.nanosec}}},
              {"frame_id", s.header.frame_id != nullptr ? s.header.frame_id : ""}}},
            {"magnetic_field",
             {{"x", s.magnetic_field.x}, {"y", s.magnetic_field.y}, {"z", s.magnetic_field.z}}},
            {"magnetic_field_covariance", arr(s.magnetic_field_covariance)}};
}

std::string toText(const magcal_MagRaw& s) {
    return "sensor " + std::to_string(s.sensor_id) + " seq " + std::to_string(s.seq) +
           fmt(" raw_S_nT [%.1f, %.1f, %.1f]", s.field_S_nT[0], s.field_S_nT[1], s.field_S_nT[2]) +
           simulatedTag(s.flags);
}
std::string toText(const magcal_MagCalibrated& s) {
    return "sensor " + std::to_string(s.sensor_id) + " seq " + std::to_string(s.seq) +
           fmt(" field_S_nT [%.1f, %.1f, %.1f]", s.field_S_nT[0], s.field_S_nT[1],
               s.field_S_nT[2]) +
           fmt(" |ref| %.1f nT residual %.1f nT", s.ref_magnitude_nT, s.residual_nT) + " v" +
           std::to_string(s.param_version) + " " + std::string(toString(s.reject_reason)) +
           calibratedSigmaText(s) + simulatedTag(s.quality_flags);
}
std::string toText(const magcal_CalibrationParams& s) {
    std::ostringstream o;
    o << "sensor " << s.sensor_id << " version " << s.version << " (" << toString(s.origin) << ", "
      << toString(s.param_set.model) << ", " << toString(s.estimator) << ")";
    // One row per estimated parameter with its 1σ: "undetermined" when the data say nothing
    // usable about it (NaN σ in a set whose other σ are valid), "-" when no σ was estimated.
    struct Row {
        std::string name;
        double value, sigma;
        const char* unit;
    };
    std::vector<Row> rows;
    const bool matrix = s.param_set.model != magcal_MODEL_BIAS;
    if (matrix) {
        for (int i = 0; i < 3; ++i) {
            rows.push_back(
                {fmt("M%d%d", i + 1, i + 1), s.param_set.matrix[4 * i], s.sigma.matrix[4 * i], ""});
        }
    }
    if (s.param_set.model == magcal_MODEL_SYM) {
        for (const auto& [r, c] : {std::pair{0, 1}, std::pair{0, 2}, std::pair{1, 2}}) {
            rows.push_back({fmt("M%d%d", r + 1, c + 1), s.param_set.matrix[3 * r + c],
                            s.sigma.matrix[3 * r + c], ""});
        }
    }
    for (int i = 0; i < 3; ++i) {
        rows.push_back(
            {fmt("o_%c", "xyz"[i]), s.param_set.offset_S_nT[i], s.sigma.offset_S_nT[i], " nT"});
    }
    for (unsigned k = 0; k < magcal_HK_MAX_TERMS; ++k) {
        if (s.param_set.hk_channel[k] == magcal_HK_CHANNEL_NONE) {
            continue;
        }
        for (unsigned i = 0; i < 3; ++i) {
            rows.push_back({std::string(toString(s.param_set.hk_channel[k])) + "_" + "xyz"[i],
                            s.param_set.hk_coeff_S_nT_per_unit[3 * k + i],
                            s.sigma.hk_coeff_S_nT_per_unit[3 * k + i], " nT/unit"});
        }
    }
    bool anySigma = false;
    for (const Row& r : rows) {
        anySigma = anySigma || std::isfinite(r.sigma);
    }
    o << "\n  " << fmt("%-24s %16s %14s", "parameter", "value", "1σ");
    for (const Row& r : rows) {
        const bool matrixRow = r.unit[0] == '\0';
        const std::string value = matrixRow ? fmt("%.7f", r.value) : fmt("%.2f", r.value);
        const std::string sigma = std::isfinite(r.sigma)
                                      ? (matrixRow ? fmt("%.2e", r.sigma) : fmt("%.2f", r.sigma))
                                      : (anySigma ? "undetermined" : "-");
        o << "\n  "
          << fmt("%-24s %16s %14s%s", r.name.c_str(), value.c_str(), sigma.c_str(), r.unit);
    }
    o << "\n  "
      << fmt("train rms %.2f nT (n=%u), validation rms %.2f nT (n=%u), condition %.3g, ",
             s.train.rms_nT, s.train.n, s.validation.rms_nT, s.validation.n, s.condition_number)
      << "epochs/steps " << s.epochs;
    return o.str();
}
std::string toText(const magcal_Status& s) {
    return "sensor " + std::to_string(s.sensor_id) + " " + std::string(toString(s.health)) + " " +
           std::string(toString(s.mode)) +
           fmt(" %.1f Hz (accepted %.1f Hz) residual rms %.1f nT", s.sample_rate_Hz,
               s.accept_rate_Hz, s.residual_rms_nT) +
           " params v" + std::to_string(s.active_param_version) + " \"" +
           std::string(textOf(s.summary)) + "\"" +
           ((s.flags & magcal_STATUS_SIMULATED) != 0U ? " [simulated]" : "");
}
std::string toText(const magcal_Command& s) {
    return "command " + std::to_string(s.command_id) + " " + std::string(toString(s.kind)) +
           " sensor " + std::to_string(s.sensor_id) + " from \"" + std::string(textOf(s.issuer)) +
           "\"";
}
std::string toText(const magcal_CommandAck& s) {
    return "ack " + std::to_string(s.command_id) + " " + std::string(toString(s.kind)) + " " +
           (s.accepted ? "accepted" : "rejected") + " (" + std::string(toString(s.reason)) +
           ") params v" + std::to_string(s.param_version) + ": " + std::string(textOf(s.message));
}
std::string toText(const magcal_OrbitState& s) {
    return "orbit seq " + std::to_string(s.seq) + " " + std::string(toString(s.frame)) +
           fmt(" pos_m [%.1f, %.1f, %.1f]", s.pos_m[0], s.pos_m[1], s.pos_m[2]) +
           (s.valid ? "" : " INVALID");
}
std::string toText(const magcal_Housekeeping& s) {
    return "hk seq " + std::to_string(s.seq) +
           fmt(" payload %.3f A array %.3f A temp %.1f C", s.payload_current_A, s.array_current_A,
               s.sensor_temperature_C) +
           (s.eclipse ? " eclipse" : "");
}
std::string toText(const magcal_SunVector& s) {
    return "sun seq " + std::to_string(s.seq) +
           fmt(" sun_B [%.4f, %.4f, %.4f]", s.sun_B[0], s.sun_B[1], s.sun_B[2]) +
           (s.valid ? "" : " INVALID");
}
json toJson(const magcal_CompareLeg& s) {
    return {{"set", toJson(s.param_set)},
            {"param_version", s.param_version},
            {"start_time_unix_ns", s.start_time_unix_ns},
            {"end_time_unix_ns", s.end_time_unix_ns},
            {"orbits", s.orbits},
            {"magnitude_error", stats(s.magnitude_error)},
            {"sun_samples", s.sun_samples},
            {"sun_mag_angle_error_mean_deg", s.sun_mag_angle_error_mean_deg},
            {"sun_mag_angle_error_rms_deg", s.sun_mag_angle_error_rms_deg}};
}
json toJson(const magcal_CompareResult& s) {
    return {{"sensor_id", s.sensor_id},
            {"command_id", s.command_id},
            {"completed", s.completed},
            {"a", toJson(s.a)},
            {"b", toJson(s.b)},
            {"angle_samples", s.angle_samples},
            {"angle_change_mean_deg", s.angle_change_mean_deg},
            {"angle_change_rms_deg", s.angle_change_rms_deg},
            {"angle_change_max_deg", s.angle_change_max_deg},
            {"time_unix_ns", s.time_unix_ns},
            {"message", std::string(textOf(s.message))}};
}
std::string toText(const magcal_CompareResult& s) {
    return "compare " + std::to_string(s.command_id) + (s.completed ? " done" : " aborted") +
           fmt(": A mean |err| %.1f nT (%u orbits), B mean |err| %.1f nT (%u orbits), angle "
               "change mean %.4f deg",
               s.a.magnitude_error.mean_abs_nT, s.a.orbits, s.b.magnitude_error.mean_abs_nT,
               s.b.orbits, s.angle_change_mean_deg) +
           ": " + std::string(textOf(s.message));
}
std::string toText(const sensor_msgs_msg_dds__MagneticField_& s) {
    return std::to_string(s.header.stamp.sec) + "." + std::to_string(s.header.stamp.nanosec) + " " +
           (s.header.frame_id != nullptr ? s.header.frame_id : "") +
           fmt(" B_T [%.9g, %.9g, %.9g]", s.magnetic_field.x, s.magnetic_field.y,
               s.magnetic_field.z);
}

Result<magcal_ParamSet> parseParamSet(std::string_view text) {
    auto parsed = magcal::calib::parseSet(text);
    if (!parsed) {
        return tl::unexpected(parsed.error());
    }
    magcal_ParamSet out{};
    bool identity = true;
    bool diagonal = true;
    for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) {
            const double v = parsed->matrix(r, c);
            out.matrix[3 * r + c] = v;
            if (r != c && v != 0.0) {
                diagonal = false;
                identity = false;
            }
            if (r == c && v != 1.0) {
                identity = false;
            }
        }
        out.offset_S_nT[r] = parsed->offset_nT(r);
    }
    out.model = identity ? magcal_MODEL_BIAS : (diagonal ? magcal_MODEL_DIAG : magcal_MODEL_SYM);
    // SET strings carry no housekeeping terms; all hk channels stay HK_CHANNEL_NONE.
    return out;
}

}  // namespace magcal::cli::dds
