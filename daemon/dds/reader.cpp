/// @file reader.cpp
#include "dds/reader.hpp"

#include <dds/ddsc/dds_loan_api.h>

#include <string>

namespace magcal::dds {

Result<void> ReaderBase::init(const Participant& participant, const TopicSpec& spec,
                              const char* name) {
    m_spec = &spec;
    const char* topicName = name != nullptr ? name : spec.name;
    auto topic = createTopic(participant.handle(), spec, name);
    if (!topic) {
        return tl::unexpected(topic.error());
    }
    m_topic = std::move(*topic);
    const Qos qos = readerQos(spec.kind);
    m_reader = Entity(dds_create_reader(participant.handle(), m_topic.get(), qos.get(), nullptr));
    if (!m_reader) {
        return tl::unexpected(
            toError(m_reader.get(), std::string("dds_create_reader(") + topicName + ")"));
    }
    m_waitset = Entity(dds_create_waitset(participant.handle()));
    if (!m_waitset) {
        return tl::unexpected(toError(m_waitset.get(), "dds_create_waitset"));
    }
    m_readCondition = Entity(dds_create_readcondition(
        m_reader.get(), DDS_NOT_READ_SAMPLE_STATE | DDS_ANY_VIEW_STATE | DDS_ANY_INSTANCE_STATE));
    if (!m_readCondition) {
        return tl::unexpected(toError(m_readCondition.get(), "dds_create_readcondition"));
    }
    if (const dds_return_t rc =
            dds_waitset_attach(m_waitset.get(), m_readCondition.get(), m_reader.get());
        rc < 0) {
        return tl::unexpected(toError(rc, "dds_waitset_attach"));
    }
    return {};
}

bool ReaderBase::shmAvailable() const noexcept {
    return dds_is_shared_memory_available(m_reader.get());
}

int ReaderBase::matchedWriters() const noexcept {
    dds_subscription_matched_status_t st{};
    const dds_return_t rc = dds_get_subscription_matched_status(m_reader.get(), &st);
    return rc < 0 ? rc : static_cast<int>(st.current_count);
}

Result<void> ReaderBase::waitForWriters(int count, std::chrono::milliseconds timeout) const {
    const dds_time_t deadline = dds_time() + DDS_MSECS(timeout.count());
    if (matchedWriters() >= count) {
        return {};
    }
    Entity ws(dds_create_waitset(dds_get_participant(m_reader.get())));
    if (!ws) {
        return tl::unexpected(toError(ws.get(), "dds_create_waitset"));
    }
    // Wait on the reader's status condition with only the subscription-matched bit enabled (a
    // pending data-available bit would wake the loop at once). Read conditions ignore the mask.
    uint32_t oldMask = 0;
    (void)dds_get_status_mask(m_reader.get(), &oldMask);
    (void)dds_set_status_mask(m_reader.get(), DDS_SUBSCRIPTION_MATCHED_STATUS);
    (void)dds_waitset_attach(ws.get(), m_reader.get(), 0);
    while (matchedWriters() < count) {
        if (dds_time() >= deadline) {
            (void)dds_waitset_detach(ws.get(), m_reader.get());
            (void)dds_set_status_mask(m_reader.get(), oldMask);
            return fail(ErrorCode::TIMEOUT, "timed out after " + std::to_string(timeout.count()) +
                                                " ms waiting for " + std::to_string(count) +
                                                " writer(s) of " + m_spec->name);
        }
        (void)dds_waitset_wait_until(ws.get(), nullptr, 0, deadline);
    }
    (void)dds_waitset_detach(ws.get(), m_reader.get());
    (void)dds_set_status_mask(m_reader.get(), oldMask);
    return {};
}

Result<bool> ReaderBase::waitForData(std::chrono::milliseconds timeout) const {
    const dds_return_t rc =
        dds_waitset_wait(m_waitset.get(), nullptr, 0, DDS_MSECS(timeout.count()));
    if (rc < 0) {
        return tl::unexpected(toError(rc, std::string("dds_waitset_wait(") + m_spec->name + ")"));
    }
    return rc > 0;
}

}  // namespace magcal::dds
