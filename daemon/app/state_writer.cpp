// SPDX-License-Identifier: Apache-2.0
#include "app/state_writer.hpp"

#include <algorithm>
#include <chrono>
#include <span>
#include <system_error>
#include <utility>

#include <pthread.h>
#include <sched.h>

#include "app/state_store.hpp"  // sealStateFile, StateStore::FORMAT_VERSION

namespace magcal::daemon {

StateWriter::StateWriter(FileSystem& fs, std::string dir, std::vector<WriteTarget> targets,
                         bool background)
    : m_fs(fs), m_dir(std::move(dir)), m_background(background) {
    for (auto& t : targets) {
        t.tmpPath = t.path + ".tmp";
        t.prevPath = t.path + ".prev";
        auto slot = std::make_unique<Slot>();
        slot->result.generation = t.generation;
        slot->target = std::move(t);
        m_slots.push_back(std::move(slot));
    }
}

StateWriter::~StateWriter() {
    if (m_thread.joinable()) {
        m_stop = true;
        wake();
        m_thread.join();  // the thread writes what is pending first
    }
}

void StateWriter::setTarget(std::size_t slot, WriteTarget target) {
    (void)waitIdle(3600.0);  // open() only: nothing is in flight then
    Slot& s = *m_slots[slot];
    target.tmpPath = target.path + ".tmp";
    target.prevPath = target.path + ".prev";
    s.target = std::move(target);
    const std::lock_guard lock(s.resultMutex);
    s.result.generation = s.target.generation;
}

void StateWriter::start() {
    if (!m_background || m_thread.joinable()) {
        return;
    }
    try {
        m_thread = std::thread(&StateWriter::run, this);
    } catch (const std::system_error&) {
        m_background = false;  // no thread (EAGAIN): write inline rather than not at all
    }
}

void StateWriter::wake() {
    // At most one post outstanding (the semaphore is binary); the I/O thread clears the flag
    // before it scans, so a payload published before a skipped post is still seen.
    if (!m_wakePending.exchange(true)) {
        m_wake.release();
    }
}

bool StateWriter::submit(std::size_t slot, std::vector<std::uint8_t>& payload, double now_s,
                         std::uint64_t ticket) {
    start();
    Slot& s = *m_slots[slot];
    Buffer& mine = s.buffers[s.ownerIdx];
    std::swap(mine.bytes, payload);
    mine.submitted_s = now_s;
    mine.ticket = ticket;
    // Publish: the owner's buffer becomes the middle one; the old middle becomes the owner's.
    const std::uint8_t prev = s.middle.exchange(static_cast<std::uint8_t>(s.ownerIdx | NEW));
    s.ownerIdx = static_cast<std::uint8_t>(prev & 0x3);
    const bool replaced = (prev & NEW) != 0;
    if (replaced) {
        ++s.coalesced;  // the older payload was never written: only the newest matters
    }
    if (!m_background) {
        (void)writeOne(slot);
    } else {
        wake();
    }
    return replaced;
}

bool StateWriter::poll(std::size_t slot, std::uint64_t seenSeq, WriteResult& out, bool wait) const {
    const Slot& s = *m_slots[slot];
    if (s.resultSeq.load() == seenSeq) {
        return false;  // the common case: no lock at all
    }
    std::unique_lock lock(s.resultMutex, std::defer_lock);
    if (wait) {
        lock.lock();
    } else if (!lock.try_lock()) {
        return false;  // being posted right now: taken at the next poll
    }
    out = s.result;  // copies the error text only when there is one
    return true;
}

bool StateWriter::busy(std::size_t slot) const noexcept {
    const Slot& s = *m_slots[slot];
    // Order matters: the I/O thread sets inFlight before it takes the middle buffer.
    return (s.middle.load() & NEW) != 0 || s.inFlight.load();
}

bool StateWriter::idle() const noexcept {
    for (std::size_t i = 0; i < m_slots.size(); ++i) {
        if (busy(i)) {
            return false;
        }
    }
    return true;
}

bool StateWriter::waitIdle(double timeout_s) {
    std::unique_lock lock(m_idleMutex);
    return m_idle.wait_for(lock, std::chrono::duration<double>(timeout_s), [&] { return idle(); });
}

void StateWriter::run() {
    // Created by a SCHED_FIFO thread, this one would inherit its policy and compete with the
    // sample loop for the CPU; file I/O belongs to the normal policy. Lowering is always
    // permitted, so the result is not checked (it also fails harmlessly under a sandbox).
    sched_param sp{};
    sp.sched_priority = 0;
    (void)pthread_setschedparam(pthread_self(), SCHED_OTHER, &sp);
    (void)pthread_setname_np(pthread_self(), "magcald-state");
    for (;;) {
        m_wake.acquire();
        m_wakePending = false;
        // Every slot with a new payload, repeatedly, so a record written very often cannot
        // starve the others and payloads that arrive meanwhile are taken too.
        bool wrote = true;
        while (wrote) {
            wrote = false;
            for (std::size_t i = 0; i < m_slots.size(); ++i) {
                wrote = writeOne(i) || wrote;
            }
        }
        if (m_stop) {
            return;  // nothing pending any more: everything handed over has been written
        }
    }
}

bool StateWriter::writeOne(std::size_t i) {
    Slot& s = *m_slots[i];
    if ((s.middle.load() & NEW) == 0) {
        return false;
    }
    s.inFlight = true;  // before the exchange: busy() never sees neither (seq_cst)
    const std::uint8_t prev = s.middle.exchange(s.workerIdx);
    s.workerIdx = static_cast<std::uint8_t>(prev & 0x3);
    Buffer& b = s.buffers[s.workerIdx];
    const Result<void> r = atomicWrite(s.target, b.bytes);
    {
        const std::lock_guard lock(s.resultMutex);
        WriteResult& out = s.result;
        out.submitted_s = b.submitted_s;
        out.generation = s.target.generation;
        if (r) {
            out.ok = true;
            out.error = Error{};
            out.consecutiveFailures = 0;
            out.durableTicket = std::max(out.durableTicket, b.ticket);
        } else {
            out.ok = false;
            out.error = r.error();
            ++out.consecutiveFailures;
        }
        ++out.seq;
        s.resultSeq.store(out.seq);
    }
    {
        // Under the idle mutex, so a waitIdle() between its check and its wait is woken.
        const std::lock_guard lock(m_idleMutex);
        s.inFlight = false;
    }
    m_idle.notify_all();
    return true;
}

Result<void> StateWriter::atomicWrite(WriteTarget& target, std::span<std::uint8_t> file) {
    // Exactly the synchronous store's sequence (format, CRC, .prev rotation, fsync discipline).
    if (auto r = m_fs.makeDirs(m_dir); !r) {
        return r;
    }
    sealStateFile(file, StateStore::FORMAT_VERSION, target.kind, target.generation + 1);
    if (auto r = m_fs.writeFileSynced(target.tmpPath, file); !r) {
        (void)m_fs.remove(target.tmpPath);
        return r;
    }
    if (target.primaryGood) {
        // Keep the last good generation; a known-bad primary is simply overwritten so that it
        // never replaces a good .prev.
        if (auto r = m_fs.rename(target.path, target.prevPath);
            !r && r.error().code != ErrorCode::NOT_FOUND) {
            return r;
        }
    }
    if (auto r = m_fs.rename(target.tmpPath, target.path); !r) {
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
