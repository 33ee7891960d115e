/// @file waitset.cpp
#include "dds/waitset.hpp"

namespace magcal::dds {

namespace {
constexpr dds_attach_t GUARD_TOKEN = -1;
}

Result<Waitset> Waitset::create(const Participant& participant) {
    Waitset w;
    w.m_waitset = Entity(dds_create_waitset(participant.handle()));
    if (!w.m_waitset) {
        return tl::unexpected(toError(w.m_waitset.get(), "dds_create_waitset"));
    }
    w.m_guard = Entity(dds_create_guardcondition(participant.handle()));
    if (!w.m_guard) {
        return tl::unexpected(toError(w.m_guard.get(), "dds_create_guardcondition"));
    }
    if (const dds_return_t rc = dds_waitset_attach(w.m_waitset.get(), w.m_guard.get(), GUARD_TOKEN);
        rc < 0) {
        return tl::unexpected(toError(rc, "dds_waitset_attach(guard)"));
    }
    return w;
}

Result<void> Waitset::attach(const ReaderBase& reader, std::intptr_t token) {
    Entity rc(dds_create_readcondition(
        reader.handle(), DDS_NOT_READ_SAMPLE_STATE | DDS_ANY_VIEW_STATE | DDS_ANY_INSTANCE_STATE));
    if (!rc) {
        return tl::unexpected(toError(rc.get(), "dds_create_readcondition"));
    }
    if (const dds_return_t r = dds_waitset_attach(m_waitset.get(), rc.get(), token); r < 0) {
        return tl::unexpected(toError(r, "dds_waitset_attach"));
    }
    m_conditions.push_back(std::move(rc));
    return {};
}

Result<void> Waitset::trigger() {
    if (const dds_return_t rc = dds_set_guardcondition(m_guard.get(), true); rc < 0) {
        return tl::unexpected(toError(rc, "dds_set_guardcondition"));
    }
    return {};
}

Result<int> Waitset::wait(std::chrono::milliseconds timeout, std::vector<std::intptr_t>& tokens) {
    tokens.clear();
    constexpr std::size_t MAX_READY = 16;
    dds_attach_t ready[MAX_READY];
    const dds_return_t n =
        dds_waitset_wait(m_waitset.get(), ready, MAX_READY, DDS_MSECS(timeout.count()));
    if (n < 0) {
        return tl::unexpected(toError(n, "dds_waitset_wait"));
    }
    const std::size_t count =
        static_cast<std::size_t>(n) < MAX_READY ? static_cast<std::size_t>(n) : MAX_READY;
    for (std::size_t i = 0; i < count; ++i) {
        if (ready[i] == GUARD_TOKEN) {
            bool was = false;
            (void)dds_take_guardcondition(m_guard.get(), &was);
        }
        tokens.push_back(static_cast<std::intptr_t>(ready[i]));
    }
    return static_cast<int>(count);
}

}  // namespace magcal::dds
