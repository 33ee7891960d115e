// SPDX-License-Identifier: Apache-2.0
#include "app/lifecycle.hpp"

namespace magcal::daemon {

Lifecycle::~Lifecycle() {
    stop();
}

void Lifecycle::add(std::string name, SetUp up, TearDown down) {
    m_stages.push_back(Stage{std::move(name), std::move(up), std::move(down)});
}

Result<void> Lifecycle::start() {
    while (m_upCount < m_stages.size()) {
        Stage& s = m_stages[m_upCount];
        if (m_observer) {
            m_observer(s.name, true);
        }
        Result<void> r = s.up ? s.up() : Result<void>{};
        if (!r) {
            Error e = r.error();
            e.message = s.name + ": " + e.message;
            stop();
            return tl::unexpected<Error>(std::move(e));
        }
        ++m_upCount;
    }
    return {};
}

void Lifecycle::stop() {
    while (m_upCount > 0) {
        Stage& s = m_stages[--m_upCount];
        if (m_observer) {
            m_observer(s.name, false);
        }
        if (s.down) {
            s.down();
        }
    }
}

std::vector<std::string> Lifecycle::up() const {
    std::vector<std::string> names;
    for (std::size_t i = 0; i < m_upCount; ++i) {
        names.push_back(m_stages[i].name);
    }
    return names;
}

}  // namespace magcal::daemon
