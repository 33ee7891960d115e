#pragma once
/// @file waitset.hpp
/// @brief A waitset over several readers, so one thread can wait (bounded) for any of them:
/// e.g. the daemon's input thread on adcs/orbit, adcs/housekeeping and magcal/command.

#include <dds/dds.h>

#include <chrono>
#include <cstdint>
#include <vector>

#include "core/result.hpp"
#include "dds/entity.hpp"
#include "dds/participant.hpp"
#include "dds/reader.hpp"

namespace magcal::dds {

class Waitset {
public:
    static Result<Waitset> create(const Participant& participant);

    /// Wake when `reader` has data; `token` is returned by wait() to say which one.
    Result<void> attach(const ReaderBase& reader, std::intptr_t token);

    /// Wake the waiting thread from another thread (e.g. on shutdown); wait() returns token -1.
    Result<void> trigger();

    /// Wait until an attached reader has data, trigger() was called, or `timeout` passed.
    /// @param[out] tokens the tokens of the ready readers (cleared first; capacity reused)
    /// @return the number of ready entries (0 on timeout), or an error
    Result<int> wait(std::chrono::milliseconds timeout, std::vector<std::intptr_t>& tokens);

private:
    Waitset() = default;
    Entity m_waitset;
    Entity m_guard;
    std::vector<Entity> m_conditions;
};

}  // namespace magcal::dds
