// SPDX-License-Identifier: Apache-2.0
#include "app/store_mapping.hpp"

#include <cmath>

namespace magcal::daemon {

policy::VersionedSet withConfiguredHk(const StoredParameterSet& s,
                                      std::span<const std::uint32_t> channels, std::string* note) {
    policy::VersionedSet v = fromStored(s);
    bool identified = !s.hk.empty();
    for (const auto& t : s.hk) {
        identified = identified && t.channel != 0;
    }
    if (!identified) {
        return v;  // no terms, or stored before sets recorded channels: terms stay in order
    }
    // Term k of the set must multiply configured channel k (SampleInput::hk order).
    calib::CalibrationParams& p = v.params;
    p.hk_nT_per_unit.setZero();
    p.hkCount = static_cast<std::uint8_t>(std::min<std::size_t>(channels.size(), calib::MAX_HK));
    std::size_t matched = 0;
    for (std::size_t k = 0; k < p.hkCount; ++k) {
        for (const auto& t : s.hk) {
            if (t.channel == channels[k]) {
                for (int i = 0; i < 3; ++i) {
                    p.hk_nT_per_unit(i, static_cast<int>(k)) =
                        t.coeff_S_nT_per_unit[static_cast<std::size_t>(i)];
                }
                ++matched;
            }
        }
    }
    bool sameOrder = s.hk.size() == channels.size();
    for (std::size_t k = 0; sameOrder && k < s.hk.size(); ++k) {
        sameOrder = s.hk[k].channel == channels[k];
    }
    if (!sameOrder && v.quality.known && v.quality.spec.hkCount > 0) {
        // σ and covariance are in the stored term order: on other channels they describe other
        // parameters. The set stays; its quality is unknown until it is judged again.
        v.quality.known = false;
        v.quality.sigma.resize(0);
        v.quality.covariance.resize(0, 0);
        v.quality.weakestDirection.resize(0);
        if (note != nullptr) {
            *note += " v" + std::to_string(s.version) + ": quality dropped with the hk re-mapping;";
        }
    }
    if (!sameOrder && note != nullptr) {
        *note += " v" + std::to_string(s.version) + ": " + std::to_string(s.hk.size()) +
                 " stored hk term(s) mapped onto the " + std::to_string(channels.size()) +
                 " configured channel(s) by channel (" + std::to_string(matched) + " kept)";
    }
    return v;
}

StoredParameterSet learnedToStored(const calib::CalibrationParams& p, std::uint64_t version,
                                   std::uint32_t sensorId, const std::string& model,
                                   const std::string& reason, double t_unix_s,
                                   std::span<const std::uint32_t> hkChannels) {
    StoredParameterSet s;
    s.version = version;
    s.sensorId = sensorId;
    s.model = model;
    for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) {
            s.matrix[static_cast<std::size_t>(3 * r + c)] = p.matrix(r, c);
        }
        s.offset_S_nT[static_cast<std::size_t>(r)] = p.offset_nT[r];
    }
    for (int k = 0; k < p.hkCount; ++k) {
        HkTerm t;
        const auto ku = static_cast<std::size_t>(k);
        t.channel = ku < hkChannels.size() ? hkChannels[ku] : 0U;
        for (int i = 0; i < 3; ++i) {
            t.coeff_S_nT_per_unit[static_cast<std::size_t>(i)] = p.hk_nT_per_unit(i, k);
        }
        s.hk.push_back(t);
    }
    s.origin = ParamOrigin::LEARNED;
    s.reason = reason;
    s.activated_unix_s = t_unix_s;
    s.validationRms_nT = std::nan("");
    return s;
}

}  // namespace magcal::daemon
