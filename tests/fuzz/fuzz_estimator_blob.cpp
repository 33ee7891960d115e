/// @file fuzz_estimator_blob.cpp
/// @brief The estimator blobs of estimators.bin (daemon/app/estimator_state.*): decodeSgdBlob,
/// decodeRlsBlob and decodeEkfBlob over any payload, for every schema version this build knows (and
/// the ones around them), every model kind and hk count, and the channels the daemon would
/// configure. A blob that decodes must encode to bytes that decode again to the same state
/// (compared as bytes, so NaN payloads compare too).

#include <array>
#include <string>
#include <vector>

#include "app/estimator_state.hpp"
#include "harness.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    using namespace magcal;
    using namespace magcal::daemon;
    fuzz::Input in(data, size);
    const std::uint8_t which = in.byte();
    const std::uint8_t model = in.byte();
    const std::uint8_t channelSeed = in.byte();

    calib::ModelSpec spec;
    spec.kind = static_cast<calib::ModelKind>(model % 3U);
    spec.hkCount = static_cast<std::uint8_t>((model >> 2U) % (calib::MAX_HK + 1U));
    // The configured channels: idl HkChannel values (1.. for the named ones), varied a little.
    std::array<std::uint32_t, calib::MAX_HK> channels{};
    for (std::size_t k = 0; k < channels.size(); ++k) {
        channels[k] = static_cast<std::uint32_t>(1U + (k + channelSeed) % 12U);
    }
    const std::span<const std::uint32_t> expected(channels.data(), spec.hkCount);

    EstimatorBlob blob;
    // which: bit 0 rls, bit 7 ekf (else sgd); bit 1 swaps the name (a mismatch); bits 2..6 the
    // schema.
    const bool ekf = (which & 0x80U) != 0;
    const bool rls = !ekf && (which & 1U) != 0;
    const bool swap = (which & 2U) != 0;
    blob.name = ekf ? (swap ? "sgd" : "ekf") : swap ? (rls ? "sgd" : "rls") : (rls ? "rls" : "sgd");
    blob.schemaVersion = ((which >> 2U) & 0x1FU) % 5U;  // 0..4: below, at and above every schema
    const std::string_view payload = in.rest();
    blob.data.assign(payload.begin(), payload.end());

    if (ekf) {
        auto c = decodeEkfBlob(blob, spec, expected);
        if (!c) {
            FUZZ_CHECK(fuzz::namesSource(c.error().message, "ekf"), c.error().message);
            return 0;
        }
        FUZZ_CHECK(c->state.theta.allFinite() && c->state.covariance.allFinite(),
                   "ekf: a non-finite state was accepted");
        const EstimatorBlob again = encodeEkfBlob(*c);
        auto d = decodeEkfBlob(again, spec, expected);
        FUZZ_CHECK(d.has_value(), "an encoded ekf state does not decode: " + d.error().message);
        FUZZ_CHECK(encodeEkfBlob(*d) == again, "ekf: encode -> decode -> encode differs");
        return 0;
    }

    if (!rls) {
        auto c = decodeSgdBlob(blob, spec, expected);
        if (!c) {
            FUZZ_CHECK(fuzz::namesSource(c.error().message, "sgd"), c.error().message);
            return 0;
        }
        const EstimatorBlob again = encodeSgdBlob(*c);
        auto d = decodeSgdBlob(again, spec, expected);
        FUZZ_CHECK(d.has_value(), "an encoded sgd state does not decode: " + d.error().message);
        FUZZ_CHECK(encodeSgdBlob(*d) == again, "sgd: encode -> decode -> encode differs");
        return 0;
    }
    auto c = decodeRlsBlob(blob, spec, expected);
    if (!c) {
        FUZZ_CHECK(fuzz::namesSource(c.error().message, "rls"), c.error().message);
    } else {
        const EstimatorBlob again = encodeRlsBlob(*c);
        auto d = decodeRlsBlob(again, spec, expected);
        FUZZ_CHECK(d.has_value(), "an encoded rls state does not decode: " + d.error().message);
        FUZZ_CHECK(encodeRlsBlob(*d) == again, "rls: encode -> decode -> encode differs");
    }
    // The hk-free overload the daemon uses for schema 1.
    if (auto plain = decodeRlsBlob(blob, spec.kind)) {
        FUZZ_CHECK(plain->model.hkCount == 0, "the hk-free decode returned hk terms");
    }
    return 0;
}
