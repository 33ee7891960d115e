// SPDX-License-Identifier: Apache-2.0
#include "app/state_writer.hpp"

#include <chrono>
#include <system_error>
#include <utility>

#include <pthread.h>
#include <sched.h>

#include "app/state_store.hpp"  // encodeStateFile, StateStore::FORMAT_VERSION

namespace magcal::daemon {

StateWriter::StateWriter(FileSystem& fs, std::string dir, std::vector<WriteTarget> targets,
                         bool background)
    : m_fs(fs), m_dir(std::move(dir)), m_background(background), m_slots(targets.size()) {
    for (std::size_t i = 0; i < targets.size(); ++i) {
        m_slots[i].target = std::move(targets[i]);
        m_slots[i].result.generation = m_slots[i].target.generation;
    }
}

StateWriter::~StateWriter() {
    {
        const std::lock_guard lock(m_mutex);
        m_stop = true;
    }
    m_work.notify_all();
    if (m_thread.joinable()) {
        m_thread.join();  // the thread writes what is pending first
    }
}

void StateWriter::setTarget(std::size_t slot, WriteTarget target) {
    std::unique_lock lock(m_mutex);
    m_idle.wait(lock, [&] { return !m_slots[slot].hasPending && !m_slots[slot].inFlight; });
    m_slots[slot].target = std::move(target);
    m_slots[slot].result.generation = m_slots[slot].target.generation;
}

void StateWriter::start() {
    const std::lock_guard lock(m_mutex);
    if (!m_background || m_thread.joinable()) {
        return;
    }
    try {
        m_thread = std::thread(&StateWriter::run, this);
    } catch (const std::system_error&) {
        m_background = false;  // no thread (EAGAIN): write inline rather than not at all
    }
}

bool StateWriter::submit(std::size_t slot, std::vector<std::uint8_t>& payload, double now_s) {
    start();
    std::unique_lock lock(m_mutex);
    Slot& s = m_slots[slot];
    const bool replaced = s.hasPending;
    if (replaced) {
        ++s.coalesced;  // the older payload was never written: only the newest matters
    }
    std::swap(s.pending, payload);
    s.hasPending = true;
    s.pendingSubmitted_s = now_s;
    if (!m_background) {
        writeOne(slot, lock);
        return replaced;
    }
    lock.unlock();
    m_work.notify_one();
    return replaced;
}

bool StateWriter::poll(std::size_t slot, std::uint64_t seenSeq, WriteResult& out) const {
    const std::lock_guard lock(m_mutex);
    const WriteResult& r = m_slots[slot].result;
    if (r.seq == seenSeq) {
        return false;
    }
    out = r;  // copies the error text only when there is one
    return true;
}

bool StateWriter::busy(std::size_t slot) const {
    const std::lock_guard lock(m_mutex);
    return m_slots[slot].hasPending || m_slots[slot].inFlight;
}

std::uint64_t StateWriter::coalesced(std::size_t slot) const {
    const std::lock_guard lock(m_mutex);
    return m_slots[slot].coalesced;
}

bool StateWriter::idleLocked() const {
    for (const Slot& s : m_slots) {
        if (s.hasPending || s.inFlight) {
            return false;
        }
    }
    return true;
}

bool StateWriter::waitIdle(double timeout_s) {
    std::unique_lock lock(m_mutex);
    return m_idle.wait_for(lock, std::chrono::duration<double>(timeout_s),
                           [&] { return idleLocked(); });
}

void StateWriter::run() {
    // Created by a SCHED_FIFO thread, this one would inherit its policy and compete with the
    // sample loop for the CPU; file I/O belongs to the normal policy. Lowering is always
    // permitted, so the result is not checked (it also fails harmlessly under a sandbox).
    sched_param sp{};
    sp.sched_priority = 0;
    (void)pthread_setschedparam(pthread_self(), SCHED_OTHER, &sp);
    (void)pthread_setname_np(pthread_self(), "magcald-state");

    std::unique_lock lock(m_mutex);
    for (;;) {
        m_work.wait(lock, [&] {
            if (m_stop) {
                return true;
            }
            for (const Slot& s : m_slots) {
                if (s.hasPending) {
                    return true;
                }
            }
            return false;
        });
        // Round robin, so a record written very often cannot starve the others.
        bool wrote = false;
        for (std::size_t k = 0; k < m_slots.size(); ++k) {
            const std::size_t i = (m_next + k) % m_slots.size();
            if (m_slots[i].hasPending) {
                m_next = i + 1;
                writeOne(i, lock);
                wrote = true;
                break;
            }
        }
        if (!wrote && m_stop) {
            return;  // nothing pending any more: everything handed over has been written
        }
    }
}

void StateWriter::writeOne(std::size_t i, std::unique_lock<std::mutex>& lock) {
    Slot& s = m_slots[i];
    std::swap(s.pending, m_workPayload);  // s.pending keeps the old buffer as the next spare
    s.hasPending = false;
    s.inFlight = true;
    const double submitted_s = s.pendingSubmitted_s;
    lock.unlock();
    // Only this thread touches s.target while inFlight (setTarget waits for idle).
    const Result<void> r = atomicWrite(s.target, m_workPayload);
    lock.lock();
    WriteResult& out = s.result;
    ++out.seq;
    out.submitted_s = submitted_s;
    out.generation = s.target.generation;
    if (r) {
        out.ok = true;
        out.error = Error{};
        out.consecutiveFailures = 0;
    } else {
        out.ok = false;
        out.error = r.error();
        ++out.consecutiveFailures;
    }
    s.inFlight = false;
    m_idle.notify_all();
}

Result<void> StateWriter::atomicWrite(WriteTarget& target, std::span<const std::uint8_t> payload) {
    // Exactly the synchronous store's sequence (format, CRC, .prev rotation, fsync discipline).
    if (auto r = m_fs.makeDirs(m_dir); !r) {
        return r;
    }
    m_file =
        encodeStateFile(StateStore::FORMAT_VERSION, target.kind, target.generation + 1, payload);
    const std::string& cur = target.path;
    const std::string tmp = cur + ".tmp";
    if (auto r = m_fs.writeFileSynced(tmp, m_file); !r) {
        (void)m_fs.remove(tmp);
        return r;
    }
    if (target.primaryGood) {
        // Keep the last good generation; a known-bad primary is simply overwritten so that it
        // never replaces a good .prev.
        if (auto r = m_fs.rename(cur, cur + ".prev");
            !r && r.error().code != ErrorCode::NOT_FOUND) {
            return r;
        }
    }
    if (auto r = m_fs.rename(tmp, cur); !r) {
        target.primaryGood = false;
        return r;
    }
    target.primaryGood = true;
    if (auto r = m_fs.syncDir(m_dir); !r) {
        return r;
    }
    target.generation += 1;
    return {};
}

}  // namespace magcal::daemon
