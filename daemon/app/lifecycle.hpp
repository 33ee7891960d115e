// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file lifecycle.hpp
/// @brief Ordered set-up and reverse tear-down for the composition root (daemon/app/README.md
/// lists magcald's stages). Each stage is a named pair of functions; start() runs the set-ups in
/// order and, when one fails, tears down the stages already set up, newest first, and returns
/// the error prefixed with the stage name. stop() tears everything down in reverse, once.

#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "core/result.hpp"

namespace magcal::daemon {

class Lifecycle {
public:
    using SetUp = std::function<Result<void>()>;
    using TearDown = std::function<void()>;
    /// Called before each set-up ("up") and tear-down ("down"), e.g. to log.
    using Observer = std::function<void(std::string_view stage, bool up)>;

    Lifecycle() = default;
    Lifecycle(const Lifecycle&) = delete;
    Lifecycle& operator=(const Lifecycle&) = delete;
    /// Tears down whatever is still up.
    ~Lifecycle();

    /// Append a stage. `down` may be empty (nothing to undo).
    void add(std::string name, SetUp up, TearDown down);
    void setObserver(Observer observer) { m_observer = std::move(observer); }

    /// Set up every stage in order. On failure: error "<stage>: <message>", and the stages
    /// already up have been torn down in reverse.
    Result<void> start();
    /// Tear down every stage that is up, in reverse order. Idempotent.
    void stop();

    /// Names of the stages currently up, in set-up order.
    std::vector<std::string> up() const;

private:
    struct Stage {
        std::string name;
        SetUp up;
        TearDown down;
    };
    std::vector<Stage> m_stages;
    std::size_t m_upCount{0};
    Observer m_observer;
};

}  // namespace magcal::daemon
