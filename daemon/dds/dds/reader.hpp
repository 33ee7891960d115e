#pragma once
/// @file reader.hpp
/// @brief Typed DDS reader: `Reader<magcal_CalibrationParams>`. Takes use reader-loaned
/// buffers (no copy, no allocation in steady state); waiting is bounded, on a waitset.

#include <dds/dds.h>

#include <chrono>
#include <utility>

#include "core/result.hpp"
#include "dds/entity.hpp"
#include "dds/participant.hpp"
#include "dds/topics.hpp"

namespace magcal::dds {

/// Untyped part of Reader<T> (implemented in reader.cpp).
class ReaderBase {
public:
    [[nodiscard]] dds_entity_t handle() const noexcept { return m_reader.get(); }
    [[nodiscard]] bool shmAvailable() const noexcept;
    /// Matched writers now, or a negative code.
    [[nodiscard]] int matchedWriters() const noexcept;
    /// Wait (bounded) until at least `count` writers match.
    Result<void> waitForWriters(int count, std::chrono::milliseconds timeout) const;
    /// Wait (bounded) until data is available.
    /// @return true when data arrived, false on timeout; an error if the wait failed.
    Result<bool> waitForData(std::chrono::milliseconds timeout) const;
    [[nodiscard]] const TopicSpec& spec() const noexcept { return *m_spec; }

protected:
    ReaderBase() = default;
    Result<void> init(const Participant& participant, const TopicSpec& spec, const char* name);

    const TopicSpec* m_spec{nullptr};
    Entity m_topic;
    Entity m_reader;
    Entity m_waitset;
    Entity m_readCondition;
};

/// A typed reader of one topic.
template <typename T>
class Reader : public ReaderBase {
public:
    /// Create a reader with the topic's QoS profile (topics.hpp).
    /// @param[in] topicName overrides the spec's topic name; nullptr = default
    static Result<Reader> create(const Participant& participant, const char* topicName = nullptr) {
        Reader r;
        if (auto ok = r.init(participant, TopicOf<T>::spec(), topicName); !ok) {
            return tl::unexpected(ok.error());
        }
        return r;
    }

    /// Take up to `max` (≤ 64) samples and call `onSample(const T&, const dds_sample_info_t&)`
    /// for each valid one (disposals and unregistrations are skipped).
    /// @return the number of valid samples handed over, or a negative Cyclone code
    template <typename OnSample>
    int take(OnSample&& onSample, int max = 16) noexcept {
        return visit(&dds_take, std::forward<OnSample>(onSample), max);
    }

    /// Like take() but leaves the samples in the reader (marks them read).
    template <typename OnSample>
    int read(OnSample&& onSample, int max = 16) noexcept {
        return visit(&dds_read, std::forward<OnSample>(onSample), max);
    }

private:
    Reader() = default;

    /// take() and read(): `op` is dds_take or dds_read (the same signature); the samples are
    /// Cyclone's loans, returned before this returns.
    template <typename OnSample>
    int visit(decltype(&dds_take) op, OnSample&& onSample, int max) noexcept {
        constexpr int CAPACITY = 64;
        if (max > CAPACITY) {
            max = CAPACITY;
        }
        void* buffers[CAPACITY] = {};
        dds_sample_info_t infos[CAPACITY];
        const int n = op(m_reader.get(), buffers, infos, static_cast<size_t>(max),
                         static_cast<uint32_t>(max));
        if (n <= 0) {
            return n;
        }
        int valid = 0;
        for (int i = 0; i < n; ++i) {
            if (infos[i].valid_data) {
                onSample(*static_cast<const T*>(buffers[i]), infos[i]);
                ++valid;
            }
        }
        (void)dds_return_loan(m_reader.get(), buffers, n);
        return valid;
    }
};

}  // namespace magcal::dds
