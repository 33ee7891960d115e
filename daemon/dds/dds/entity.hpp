#pragma once
/// @file entity.hpp
/// @brief RAII ownership of one Cyclone DDS entity handle, and the conversion of Cyclone return
/// codes into magcal errors (once, here).

#include <dds/dds.h>

#include <string>
#include <string_view>
#include <utility>

#include "core/result.hpp"

namespace magcal::dds {

/// A Cyclone return code (DDS_RETCODE_*), small enough for the hot path (no allocation).
struct DdsStatus {
    dds_return_t rc{DDS_RETCODE_OK};
    [[nodiscard]] constexpr bool ok() const noexcept { return rc >= 0; }
};

/// Human text of a Cyclone return code, e.g. "Not Allowed By Security".
std::string_view describe(dds_return_t rc) noexcept;

/// Map a failed Cyclone call to an Error whose message names the call and the code.
/// @param[in] rc negative Cyclone return code
/// @param[in] what the call and its subject, e.g. "dds_create_writer(magcal/params)"
Error toError(dds_return_t rc, std::string_view what);

/// Owns one entity handle; deletes it (and, as Cyclone does, its children) on destruction.
/// Move-only. A handle that Cyclone already deleted (a parent went first) is harmless.
class Entity {
public:
    Entity() noexcept = default;
    explicit Entity(dds_entity_t handle) noexcept : m_handle(handle) {}
    ~Entity() { reset(); }
    Entity(const Entity&) = delete;
    Entity& operator=(const Entity&) = delete;
    Entity(Entity&& other) noexcept : m_handle(std::exchange(other.m_handle, 0)) {}
    Entity& operator=(Entity&& other) noexcept {
        if (this != &other) {
            reset();
            m_handle = std::exchange(other.m_handle, 0);
        }
        return *this;
    }
    /// The raw handle for Cyclone calls that this wrapper does not cover.
    [[nodiscard]] dds_entity_t get() const noexcept { return m_handle; }
    [[nodiscard]] explicit operator bool() const noexcept { return m_handle > 0; }
    /// Delete the entity now.
    void reset() noexcept {
        if (m_handle > 0) {
            (void)dds_delete(m_handle);
        }
        m_handle = 0;
    }

private:
    dds_entity_t m_handle{0};
};

/// Owns a dds_qos_t.
class Qos {
public:
    Qos() : m_qos(dds_create_qos()) {}
    ~Qos() {
        if (m_qos != nullptr) {
            dds_delete_qos(m_qos);
        }
    }
    Qos(const Qos& other) : m_qos(dds_create_qos()) { (void)dds_copy_qos(m_qos, other.m_qos); }
    Qos& operator=(const Qos& other) {
        if (this != &other) {
            (void)dds_copy_qos(m_qos, other.m_qos);
        }
        return *this;
    }
    Qos(Qos&& other) noexcept : m_qos(std::exchange(other.m_qos, nullptr)) {}
    Qos& operator=(Qos&& other) noexcept {
        std::swap(m_qos, other.m_qos);
        return *this;
    }
    [[nodiscard]] dds_qos_t* get() const noexcept { return m_qos; }

private:
    dds_qos_t* m_qos;
};

}  // namespace magcal::dds
