#pragma once
/// @file writer.hpp
/// @brief Typed DDS writer: `Writer<magcal_MagCalibrated>`. Publishing is allocation-free and
/// uses an iceoryx loan (zero copy) when the writer has one (SHM on, fixed-size type).

#include <dds/dds.h>
#include <dds/ddsc/dds_loan_api.h>

#include <chrono>
#include <cstring>
#include <type_traits>

#include "core/result.hpp"
#include "dds/entity.hpp"
#include "dds/participant.hpp"
#include "dds/topics.hpp"

namespace magcal::dds {

/// Untyped part of Writer<T> (implemented in writer.cpp).
class WriterBase {
public:
    [[nodiscard]] dds_entity_t handle() const noexcept { return m_writer.get(); }
    /// True when this writer delivers to local readers over shared memory.
    [[nodiscard]] bool shmAvailable() const noexcept;
    /// True when dds_loan_sample works (SHM on and a fixed-size type).
    [[nodiscard]] bool loanAvailable() const noexcept { return m_loanAvailable; }
    /// Matched readers now (publication-matched status), or a negative code.
    [[nodiscard]] int matchedReaders() const noexcept;
    /// Wait (bounded) until at least `count` readers match.
    /// @return ErrorCode::TIMEOUT naming the topic when they do not within `timeout`.
    Result<void> waitForReaders(int count, std::chrono::milliseconds timeout) const;
    [[nodiscard]] const TopicSpec& spec() const noexcept { return *m_spec; }

protected:
    WriterBase() = default;
    Result<void> init(const Participant& participant, const TopicSpec& spec, const char* name);

    const TopicSpec* m_spec{nullptr};
    Entity m_topic;
    Entity m_writer;
    bool m_loanAvailable{false};
};

/// A typed writer of one topic.
template <typename T>
class Writer : public WriterBase {
public:
    /// Create a writer with the topic's QoS profile (topics.hpp).
    /// @param[in] topicName overrides the spec's topic name (tests, other instances); nullptr =
    /// default
    static Result<Writer> create(const Participant& participant, const char* topicName = nullptr) {
        Writer w;
        if (auto r = w.init(participant, TopicOf<T>::spec(), topicName); !r) {
            return tl::unexpected(r.error());
        }
        return w;
    }

    /// Publish a copy of `sample` (network path, or SHM with a copy). No allocation for
    /// fixed-size types.
    DdsStatus write(const T& sample) noexcept { return {dds_write(m_writer.get(), &sample)}; }

    /// Publish by filling a sample in place: in a loaned SHM chunk when available (zero copy),
    /// else in a zero-initialised stack sample. `fill(T&)` must set every field it cares about;
    /// the rest are zero. Allocation-free.
    template <typename Fill>
    DdsStatus publish(Fill&& fill) noexcept {
        static_assert(std::is_trivially_copyable_v<T>, "publish() is for fixed-size types");
        if (m_loanAvailable) {
            void* chunk = nullptr;
            if (dds_loan_sample(m_writer.get(), &chunk) == DDS_RETCODE_OK && chunk != nullptr) {
                std::memset(chunk, 0, sizeof(T));
                fill(*static_cast<T*>(chunk));
                return {dds_write(m_writer.get(), chunk)};  // the write returns the chunk
            }
        }
        T sample{};
        fill(sample);
        return {dds_write(m_writer.get(), &sample)};
    }

    /// Dispose the instance with `sample`'s key (keyed topics: params).
    DdsStatus dispose(const T& sample) noexcept { return {dds_dispose(m_writer.get(), &sample)}; }

private:
    Writer() = default;
};

}  // namespace magcal::dds
