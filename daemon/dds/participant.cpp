/// @file participant.cpp
/// @brief Participant creation: the RouDi check, the effective configuration and the shared,
/// reference-counted domain per domain id.

#include "dds/participant.hpp"

#include <fcntl.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <mutex>
#include <string>

namespace magcal::dds {

namespace {

/// iceoryx 2.0.3 RouDi listens on a UNIX datagram socket named after the RouDi runtime, "roudi",
/// in IOX_UDS_SOCKET_PATH_PREFIX = "/tmp/" (platform-notes §0.9; observed: /tmp/roudi while
/// iox-roudi runs, removed on a clean exit, left behind after SIGKILL).
constexpr const char* ROUDI_SOCKET_PATH = "/tmp/roudi";

std::string fileUri(const std::string& path) {
    if (path.rfind("file:", 0) == 0 || path.rfind("data:", 0) == 0) {
        return path;
    }
    return "file:" + path;
}

std::string securityFragment(const SecurityFiles& s) {
    const std::string permissionsCa = s.permissionsCa.empty() ? s.identityCa : s.permissionsCa;
    return "<CycloneDDS><Domain id=\"any\"><Security>"
           "<Authentication>"
           "<Library path=\"dds_security_auth\" initFunction=\"init_authentication\" "
           "finalizeFunction=\"finalize_authentication\"/>"
           "<IdentityCA>" +
           fileUri(s.identityCa) + "</IdentityCA><IdentityCertificate>" +
           fileUri(s.identityCertificate) + "</IdentityCertificate><PrivateKey>" +
           fileUri(s.privateKey) +
           "</PrivateKey></Authentication>"
           "<AccessControl>"
           "<Library path=\"dds_security_ac\" initFunction=\"init_access_control\" "
           "finalizeFunction=\"finalize_access_control\"/>"
           "<PermissionsCA>" +
           fileUri(permissionsCa) + "</PermissionsCA><Governance>" + fileUri(s.governance) +
           "</Governance><Permissions>" + fileUri(s.permissions) +
           "</Permissions></AccessControl>"
           "<Cryptographic>"
           "<Library path=\"dds_security_crypto\" initFunction=\"init_crypto\" "
           "finalizeFunction=\"finalize_crypto\"/>"
           "</Cryptographic></Security></Domain></CycloneDDS>";
}

void defaultWarning(std::string_view text) {
    std::fprintf(stderr, "<4>magcal_dds: %.*s\n", static_cast<int>(text.size()), text.data());
}

}  // namespace

bool roudiRunning() noexcept {
    const int fd = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    if (fd < 0) {
        return false;
    }
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    std::strncpy(addr.sun_path, ROUDI_SOCKET_PATH, sizeof(addr.sun_path) - 1);
    // A datagram connect to a path nobody is bound to fails at once with ECONNREFUSED; a missing
    // path gives ENOENT. Only a live RouDi makes it succeed.
    const int rc = ::connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr));
    ::close(fd);
    return rc == 0;
}

std::string effectiveConfig(const ParticipantOptions& options, bool shmEnabled) {
    std::string config = options.config;
    if (config.empty()) {
        if (const char* env = std::getenv("CYCLONEDDS_URI"); env != nullptr) {
            config = env;
        }
    }
    // Later items override earlier ones, so our decision on SharedMemory wins over any file.
    if (!config.empty()) {
        config += ',';
    }
    config += "<CycloneDDS><Domain id=\"any\"><SharedMemory><Enable>";
    config += shmEnabled ? "true" : "false";
    config += "</Enable></SharedMemory></Domain></CycloneDDS>";
    if (options.security.enabled()) {
        config += ',';
        config += securityFragment(options.security);
    }
    return config;
}

struct Participant::DomainRef {
    Entity domain;  // empty when the domain was created outside this registry
    std::string config;
    bool shm{false};
    bool secured{false};
};

namespace {
std::mutex& registryMutex() {
    static std::mutex m;
    return m;
}
}  // namespace

Participant::Participant(Participant&&) noexcept = default;
Participant& Participant::operator=(Participant&&) noexcept = default;

Participant::~Participant() {
    // Participant first, then (if last) the domain.
    m_participant.reset();
    std::lock_guard<std::mutex> lock(registryMutex());
    m_domain.reset();
}

Result<Participant> Participant::create(const ParticipantOptions& options) {
    const auto warn = options.onWarning ? options.onWarning : defaultWarning;
    if (options.domainId > 230) {
        return fail(ErrorCode::INVALID_ARGUMENT, "DDS domain id " +
                                                     std::to_string(options.domainId) +
                                                     " out of range 0..230 (RTPS port mapping)");
    }
    bool shm = false;
    if (options.shm != ShmMode::OFF) {
        shm = roudiRunning();
        if (!shm && options.shm == ShmMode::REQUIRED) {
            return fail(ErrorCode::NOT_FOUND,
                        std::string("shared memory required but RouDi is not running (no live ") +
                            ROUDI_SOCKET_PATH + "); start iox-roudi.service");
        }
        if (!shm) {
            warn(std::string("RouDi is not running (no live ") + ROUDI_SOCKET_PATH +
                 "): shared memory disabled, domain " + std::to_string(options.domainId) +
                 " uses the network only");
        }
    }

    Participant p;
    p.m_domainId = options.domainId;
    {
        static std::map<std::uint32_t, std::weak_ptr<DomainRef>> registry;
        std::lock_guard<std::mutex> lock(registryMutex());
        auto& slot = registry[options.domainId];
        p.m_domain = slot.lock();
        const std::string config = effectiveConfig(options, shm);
        if (p.m_domain) {
            if (p.m_domain->config != config) {
                warn("domain " + std::to_string(options.domainId) +
                     " already exists in this process; the new configuration is ignored");
            }
        } else {
            auto ref = std::make_shared<DomainRef>();
            const dds_entity_t d = dds_create_domain(options.domainId, config.c_str());
            if (d < 0 && d != DDS_RETCODE_PRECONDITION_NOT_MET) {
                return tl::unexpected(toError(
                    d,
                    "dds_create_domain(" + std::to_string(options.domainId) + ", " +
                        (options.config.empty() ? std::string("$CYCLONEDDS_URI") : options.config) +
                        ")"));
            }
            if (d > 0) {
                ref->domain = Entity(d);
            }
            ref->config = config;
            ref->shm = shm;
            ref->secured = options.security.enabled();
            p.m_domain = ref;
            slot = ref;
        }
    }
    const dds_entity_t pp = dds_create_participant(options.domainId, nullptr, nullptr);
    if (pp < 0) {
        return tl::unexpected(toError(pp, "dds_create_participant(domain " +
                                              std::to_string(options.domainId) +
                                              (options.security.enabled() ? ", secured)" : ")")));
    }
    p.m_participant = Entity(pp);
    p.m_shmEnabled = p.m_domain->shm;
    p.m_secured = p.m_domain->secured;
    return p;
}

}  // namespace magcal::dds
