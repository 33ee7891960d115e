/// @file participant.cpp
/// @brief Participant creation: the RouDi check, the effective configuration and the shared,
/// reference-counted domain per domain id.

#include "dds/participant.hpp"

#include <fcntl.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <system_error>
#include <thread>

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
/// Guards the domain registry only (short critical sections, never across a Cyclone call that
/// can block), so destructors never wait for a creation stuck on RouDi.
std::mutex& registryMutex() {
    static std::mutex m;
    return m;
}
/// Serialises domain creation (one creator at a time); held across dds_create_domain, which
/// can block on RouDi, so it is only ever taken with a deadline. A flag under a mutex with a
/// condition variable, not std::timed_mutex: libstdc++'s try_lock_for locks with
/// pthread_mutex_clocklock, which GCC 12's ThreadSanitizer does not intercept, so it saw no
/// lock, reported the unlock as "unlock of an unlocked mutex", and saw no ordering through it
/// (google/sanitizers#1620, llvm/llvm-project#62623).
class CreationGate {
public:
    /// Hold the gate: wait at most `timeout` for another creation to release it.
    bool acquire(std::chrono::milliseconds timeout) {
        std::unique_lock<std::mutex> lock(m_mutex);
        if (!m_released.wait_for(lock, timeout, [this] { return !m_held; })) {
            return false;
        }
        m_held = true;
        return true;
    }
    void release() {
        {
            std::lock_guard<std::mutex> lock(m_mutex);
            m_held = false;
        }
        m_released.notify_one();
    }

private:
    std::mutex m_mutex;
    std::condition_variable m_released;
    bool m_held{false};
};

CreationGate& creationGate() {
    static CreationGate g;
    return g;
}

/// The gate held by this scope until release() or its end (every error return included).
class CreationHold {
public:
    explicit CreationHold(CreationGate& gate) : m_gate(gate) {}
    ~CreationHold() { release(); }
    CreationHold(const CreationHold&) = delete;
    CreationHold& operator=(const CreationHold&) = delete;
    bool acquire(std::chrono::milliseconds timeout) {
        m_held = m_gate.acquire(timeout);
        return m_held;
    }
    void release() {
        if (m_held) {
            m_held = false;
            m_gate.release();
        }
    }

private:
    CreationGate& m_gate;
    bool m_held{false};
};

/// Hand-over between Participant::create (waits with a deadline) and its helper thread.
struct PendingCreate {
    std::mutex mutex;
    std::condition_variable done;
    std::optional<Result<Participant>> result;
    std::string warning;    // from the helper; emitted by create() on the caller's thread
    bool abandoned{false};  // create() timed out; the helper disposes of a late result
};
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
    // The RTPS port mapping (base 7400, domain gain 250, unicast offset 11, participant gain 2)
    // puts id 232's unicast ports at 65411 + 2·index (room for 62 participants on a host); 230
    // leaves room for 312 and is the limit the configuration schema and `magcal doctor` share.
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

    // The check above and creation are not atomic: if RouDi dies in between, iceoryx's runtime
    // waits for it inside dds_create_domain/dds_create_participant, uncancellably. So creation
    // runs on a helper thread and we wait for it with a deadline. (Network-only creation goes
    // the same way: Cyclone's global lock is held by a stuck creator, so it could block too.)
    auto pending = std::make_shared<PendingCreate>();
    try {
        // The helper gets a copy of the options without onWarning: after a timeout the caller's
        // callback (and whatever it captured) may be gone, so warnings travel back as text.
        ParticipantOptions copy = options;
        copy.onWarning = nullptr;
        std::thread([pending, copy = std::move(copy), shm] {
            std::string warning;
            auto r = createNow(copy, shm, warning);
            std::lock_guard<std::mutex> lock(pending->mutex);
            if (!pending->abandoned) {
                pending->result.emplace(std::move(r));
                pending->warning = std::move(warning);
                pending->done.notify_one();
            }
            // else: r (a late participant, or an error) is destroyed here, on this thread.
        }).detach();
    } catch (const std::system_error& e) {
        return fail(ErrorCode::IO_ERROR,
                    std::string("cannot start the participant-creation thread: ") + e.what());
    }
    std::unique_lock<std::mutex> lock(pending->mutex);
    if (!pending->done.wait_for(lock, options.createTimeout,
                                [&] { return pending->result.has_value(); })) {
        pending->abandoned = true;
        const bool roudiNow = roudiRunning();
        return fail(ErrorCode::TIMEOUT,
                    "DDS participant creation on domain " + std::to_string(options.domainId) +
                        " did not finish within " + std::to_string(options.createTimeout.count()) +
                        " ms" +
                        (shm ? std::string(" with shared memory on: RouDi (") + ROUDI_SOCKET_PATH +
                                   ") answered the check but " +
                                   (roudiNow ? "does not serve clients (hung?)"
                                             : "is gone now (it vanished after the check)") +
                                   "; restart iox-roudi.service, then this process"
                             : std::string(" (network only; another creation is blocked in "
                                           "Cyclone/iceoryx)")));
    }
    if (!pending->warning.empty()) {
        warn(pending->warning);
    }
    return std::move(*pending->result);
}

Result<Participant> Participant::createNow(const ParticipantOptions& options, bool shm,
                                           std::string& warning) {
    const std::string config = effectiveConfig(options, shm);
    static std::map<std::uint32_t, std::weak_ptr<DomainRef>> registry;  // registryMutex()
    Participant p;
    p.m_domainId = options.domainId;
    // The creator's deadline also bounds the wait for another, possibly stuck, creator.
    CreationHold creating(creationGate());
    if (!creating.acquire(options.createTimeout)) {
        return fail(ErrorCode::TIMEOUT, "another DDS participant creation is still blocked");
    }
    {
        std::lock_guard<std::mutex> lock(registryMutex());
        p.m_domain = registry[options.domainId].lock();
    }
    if (p.m_domain) {
        if (p.m_domain->config != config) {
            warning = ("domain " + std::to_string(options.domainId) +
                       " already exists in this process; the new configuration is ignored");
        }
    } else {
        auto ref = std::make_shared<DomainRef>();
        const dds_entity_t d = dds_create_domain(options.domainId, config.c_str());
        if (d < 0 && d != DDS_RETCODE_PRECONDITION_NOT_MET) {
            return tl::unexpected(toError(
                d, "dds_create_domain(" + std::to_string(options.domainId) + ", " +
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
        std::lock_guard<std::mutex> lock(registryMutex());
        registry[options.domainId] = ref;
    }
    creating.release();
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
