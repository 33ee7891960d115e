#pragma once
/// @file participant.hpp
/// @brief A Cyclone DDS domain participant with magcal's transport policy: shared memory
/// (iceoryx) only when RouDi is running, so participant creation never blocks on a missing
/// RouDi (platform-notes §0.3), and optional DDS Security.

#include <dds/dds.h>

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <string_view>

#include "core/result.hpp"
#include "dds/entity.hpp"

namespace magcal::dds {

/// Whether to use iceoryx shared memory for SHM-eligible topics (raw, calibrated, ...).
enum class ShmMode : std::uint8_t {
    OFF,       ///< never (forces <SharedMemory><Enable>false, whatever the XML says)
    AUTO,      ///< when RouDi answers; otherwise the network, with one warning (the default)
    REQUIRED,  ///< when RouDi answers; otherwise fail with ErrorCode::NOT_FOUND
};

/// Files of DDS Security (authentication + access control + crypto), as file paths.
/// All empty = no security. Paths are turned into `file:` URIs.
struct SecurityFiles {
    std::string identityCa;           ///< identity CA certificate (PEM)
    std::string identityCertificate;  ///< this participant's certificate (PEM)
    std::string privateKey;           ///< its private key (PEM)
    std::string permissionsCa;        ///< permissions CA certificate (PEM)
    std::string governance;           ///< signed governance (.p7s)
    std::string permissions;          ///< signed permissions (.p7s)
    [[nodiscard]] bool enabled() const noexcept { return !identityCertificate.empty(); }
};

/// How to create a participant.
struct ParticipantOptions {
    std::uint32_t domainId{0};  ///< DDS domain id
    /// Cyclone configuration: file URIs (`file:///etc/magcald/cyclonedds.xml`) and/or XML
    /// fragments, comma-separated, as CYCLONEDDS_URI takes them. Empty: $CYCLONEDDS_URI.
    std::string config;
    ShmMode shm{ShmMode::AUTO};
    SecurityFiles security;
    /// Receives warnings (e.g. the SHM fallback). Empty: printed to stderr with the sd-daemon
    /// warning prefix "<4>", so journald keeps the level.
    std::function<void(std::string_view)> onWarning;
    /// Upper bound on domain + participant creation [ms]. If RouDi vanishes (or hangs) between
    /// the liveness check and creation, iceoryx waits for it inside Cyclone with no way to
    /// cancel; create() then returns ErrorCode::TIMEOUT after this long instead of hanging.
    std::chrono::milliseconds createTimeout{10000};
};

/// True when a RouDi daemon answers on its UNIX socket (iceoryx 2.0: /tmp/roudi). A stale socket
/// file left by a killed RouDi does not count: the check connects, it does not stat.
/// Bounded: never blocks (non-blocking datagram connect).
bool roudiRunning() noexcept;

/// The configuration string actually given to dds_create_domain for these options and this
/// RouDi state (exposed for tests and `--dump-config`).
std::string effectiveConfig(const ParticipantOptions& options, bool shmEnabled);

/// A domain participant. Owns (a reference on) its domain: the first participant of a domain id
/// in this process creates the domain with its configuration; later ones share it (their
/// configuration is then ignored, and they get a warning if it differs). The domain is deleted
/// with its last participant. Thread-safe creation; the object itself is not shared.
class Participant {
public:
    /// Create a participant; never blocks on RouDi (see ShmMode), and never for longer than
    /// `options.createTimeout`: creation runs on a helper thread, and when it does not finish
    /// in time (RouDi vanished after the check, platform-notes §0.3) this returns
    /// ErrorCode::TIMEOUT naming the domain and the RouDi state. The helper stays blocked
    /// inside Cyclone/iceoryx (nothing can cancel it) and deletes what it made if it ever
    /// finishes; the process should treat the error as fatal and exit with _exit() or
    /// quick_exit() (a blocked Cyclone thread can make normal exit handlers wait), so systemd
    /// restarts it once iox-roudi.service is back.
    static Result<Participant> create(const ParticipantOptions& options);

    Participant(Participant&&) noexcept;
    Participant& operator=(Participant&&) noexcept;
    ~Participant();

    [[nodiscard]] dds_entity_t handle() const noexcept { return m_participant.get(); }
    [[nodiscard]] std::uint32_t domainId() const noexcept { return m_domainId; }
    /// True when shared memory was enabled for this participant's domain (RouDi was up).
    [[nodiscard]] bool shmEnabled() const noexcept { return m_shmEnabled; }
    [[nodiscard]] bool secured() const noexcept { return m_secured; }

private:
    Participant() = default;
    static Result<Participant> createNow(const ParticipantOptions& options, bool shm,
                                         std::string& warning);
    struct DomainRef;  // reference-counted domain handle, shared per domain id
    std::shared_ptr<DomainRef> m_domain;
    Entity m_participant;
    std::uint32_t m_domainId{0};
    bool m_shmEnabled{false};
    bool m_secured{false};
};

}  // namespace magcal::dds
