/// @file writer.cpp
#include "dds/writer.hpp"

#include <dds/ddsc/dds_loan_api.h>

#include <string>

namespace magcal::dds {

namespace {
/// Wait on an entity's status condition for `mask`, until `done()` or the deadline.
template <typename Done>
Result<void> waitStatus(dds_entity_t entity, uint32_t mask, std::chrono::milliseconds timeout,
                        Done&& done, const std::string& what) {
    const dds_time_t deadline = dds_time() + DDS_MSECS(timeout.count());
    if (done()) {
        return {};
    }
    Entity ws(dds_create_waitset(dds_get_participant(entity)));
    if (!ws) {
        return tl::unexpected(toError(ws.get(), "dds_create_waitset for " + what));
    }
    (void)dds_set_status_mask(entity, mask);
    if (const dds_return_t rc = dds_waitset_attach(ws.get(), entity, entity); rc < 0) {
        return tl::unexpected(toError(rc, "dds_waitset_attach for " + what));
    }
    while (!done()) {
        if (dds_time() >= deadline) {
            (void)dds_waitset_detach(ws.get(), entity);
            return fail(ErrorCode::TIMEOUT, "timed out after " + std::to_string(timeout.count()) +
                                                " ms waiting for " + what);
        }
        (void)dds_waitset_wait_until(ws.get(), nullptr, 0, deadline);
    }
    (void)dds_waitset_detach(ws.get(), entity);
    return {};
}
}  // namespace

Result<void> WriterBase::init(const Participant& participant, const TopicSpec& spec,
                              const char* name) {
    m_spec = &spec;
    const char* topicName = name != nullptr ? name : spec.name;
    auto topic = createTopic(participant.handle(), spec, name);
    if (!topic) {
        return tl::unexpected(topic.error());
    }
    m_topic = std::move(*topic);
    const Qos qos = writerQos(spec.kind);
    m_writer = Entity(dds_create_writer(participant.handle(), m_topic.get(), qos.get(), nullptr));
    if (!m_writer) {
        return tl::unexpected(
            toError(m_writer.get(), std::string("dds_create_writer(") + topicName + ")"));
    }
    m_loanAvailable = dds_is_loan_available(m_writer.get());
    return {};
}

bool WriterBase::shmAvailable() const noexcept {
    return dds_is_shared_memory_available(m_writer.get());
}

int WriterBase::matchedReaders() const noexcept {
    dds_publication_matched_status_t st{};
    const dds_return_t rc = dds_get_publication_matched_status(m_writer.get(), &st);
    return rc < 0 ? rc : static_cast<int>(st.current_count);
}

Result<void> WriterBase::waitForReaders(int count, std::chrono::milliseconds timeout) const {
    return waitStatus(
        m_writer.get(), DDS_PUBLICATION_MATCHED_STATUS, timeout,
        [&] { return matchedReaders() >= count; },
        std::to_string(count) + " reader(s) of " + m_spec->name);
}

}  // namespace magcal::dds
