// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file state_writer.hpp
/// @brief The state store's writes, off the caller's thread: one background I/O thread takes
/// encoded record payloads and does the atomic, durable write of each (temp file, fsync, `.prev`
/// rotation, rename, directory fsync) through the `FileSystem` seam.
///
/// Why: a durable write costs milliseconds (fsyncs) and magcald's control work runs on its one
/// sample thread, so an inline write stalls sampling. Here the caller only hands a payload over,
/// without a lock: per record a triple buffer (the caller's, the I/O thread's and a middle one
/// exchanged atomically, with a "new" bit), then a semaphore post to wake the thread. A lock the
/// caller had to take could be held by the lower-priority I/O thread while it is preempted (a
/// priority inversion for a SCHED_FIFO caller); without one that cannot happen, by construction
/// (the measured tails of the mutex version and this one were alike, daemon/app/README.md). A newer
/// hand-over replaces a pending one that was not taken yet (coalesced, counted): only the newest
/// content of a file matters. Results (ok or the error, the generation on disk, consecutive
/// failures) come back as values the owner polls (a try-lock: a busy result is taken next time);
/// the retry policy stays with the owner (StateStore).
///
/// With `background == false` the same write runs inline in `submit()` (the synchronous store:
/// the benchmark baseline and the byte-identity test).

#include <array>
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <semaphore>
#include <string>
#include <thread>
#include <vector>

#include "app/file_system.hpp"
#include "core/result.hpp"

namespace magcal::daemon {

/// What one record's file is and where its generations stand.
struct WriteTarget {
    std::string path;             ///< current file, e.g. "<dir>/params.bin"
    std::uint16_t kind{0};        ///< record kind in the header
    std::uint64_t generation{0};  ///< of the last good copy on disk (the next write is +1)
    bool primaryGood{false};      ///< the current file is a good copy (rotate it to .prev)
    std::string tmpPath{};        ///< path + ".tmp" (set by the writer: no allocation per write)
    std::string prevPath{};       ///< path + ".prev"
};

/// The outcome of the newest completed write of one record.
struct WriteResult {
    std::uint64_t seq{0};                  ///< completed writes so far (0: none yet)
    bool ok{true};                         ///< the last completed write succeeded
    Error error{};                         ///< why it failed (when !ok)
    std::uint64_t generation{0};           ///< of the last good copy on disk
    std::uint32_t consecutiveFailures{0};  ///< failed writes since the last success
    double submitted_s{0.0};               ///< [s] the `now_s` of the hand-over it wrote
    /// The largest `ticket` of a hand-over written and synced successfully (a write holds the
    /// whole record, so every change handed over before it is durable too).
    std::uint64_t durableTicket{0};
};

/// One writer thread for a fixed number of record files in one directory.
class StateWriter {
public:
    /// No thread and no I/O yet. `fs` must outlive the writer.
    /// @param[in] fs the file operations (tests inject failures)
    /// @param[in] dir the state directory (made with makeDirs before every write)
    /// @param[in] targets one per record; their index is the record's slot
    /// @param[in] background true: writes run on the I/O thread; false: inline in submit()
    StateWriter(FileSystem& fs, std::string dir, std::vector<WriteTarget> targets, bool background);
    /// Writes everything already handed over, then joins the thread (unbounded: a hung fsync
    /// blocks here, as it would block an inline write; flush() first for a bounded wait).
    ~StateWriter();
    StateWriter(const StateWriter&) = delete;
    StateWriter& operator=(const StateWriter&) = delete;

    /// Replace a record's target (after a load at open()); waits until that record is idle.
    void setTarget(std::size_t slot, WriteTarget target);
    /// Start the I/O thread (idempotent; submit() starts it too). Call it before the process
    /// raises its own thread to SCHED_FIFO so the thread inherits the normal policy (it also
    /// lowers itself to SCHED_OTHER, in case).
    void start();

    /// Hand `payload` over for `slot`: an unsealed state file (header room, payload, CRC room;
    /// StateStore::encode), sealed in place by the I/O thread. Swapped: on return `payload`
    /// holds a spare buffer to encode the next one into (no allocation once the buffers have
    /// grown). Takes no lock and
    /// never waits for I/O. Returns true when it replaced a pending payload that was not taken
    /// (coalesced). Owner thread only.
    /// @param[in] now_s [s] monotonic time, returned in the result (the retry schedule's origin)
    /// @param[in] ticket the owner's change count this payload holds (WriteResult::durableTicket)
    bool submit(std::size_t slot, std::vector<std::uint8_t>& payload, double now_s,
                std::uint64_t ticket = 0);

    /// The newest result of `slot` when its seq differs from `seenSeq`; false if nothing new or
    /// (unless `wait`) the I/O thread is posting one right now.
    bool poll(std::size_t slot, std::uint64_t seenSeq, WriteResult& out, bool wait = false) const;
    /// A hand-over of `slot` is pending or being written.
    bool busy(std::size_t slot) const noexcept;
    /// Payloads of `slot` replaced before they were taken (owner thread).
    std::uint64_t coalesced(std::size_t slot) const noexcept { return m_slots[slot]->coalesced; }
    /// Wait until nothing is pending or in flight, at most `timeout_s`. True when idle.
    bool waitIdle(double timeout_s);

private:
    static constexpr std::uint8_t NEW = 0x4;  ///< in `middle`: holds a payload not yet taken
    struct Buffer {
        std::vector<std::uint8_t> bytes;
        double submitted_s{0.0};
        std::uint64_t ticket{0};
    };
    struct Slot {
        std::array<Buffer, 3> buffers;
        std::uint8_t ownerIdx{0};             ///< the owner's buffer (owner thread only)
        std::uint8_t workerIdx{1};            ///< the I/O thread's buffer (I/O thread only)
        std::atomic<std::uint8_t> middle{2};  ///< index | NEW
        std::atomic<bool> inFlight{false};    ///< taken, write not finished
        std::uint64_t coalesced{0};           ///< owner thread only
        WriteTarget target;                   ///< I/O thread while busy, else owner (setTarget)
        std::atomic<std::uint64_t> resultSeq{0};
        mutable std::mutex resultMutex;  ///< guards result (never held across I/O)
        WriteResult result;
    };
    void run();
    /// Wake the I/O thread (a post only when no wake-up is outstanding).
    void wake();
    /// Take slot `i`'s newest payload if there is one and write it; true if it wrote.
    bool writeOne(std::size_t i);
    /// The atomic write itself (seals `file` first); updates `target` (generation, primaryGood)
    /// like the old inline StateStore::persist did. No allocation when it succeeds (the no-alloc
    /// tests of the sample path count every thread's allocations).
    Result<void> atomicWrite(WriteTarget& target, std::span<std::uint8_t> file);
    bool idle() const noexcept;

    FileSystem& m_fs;
    const std::string m_dir;
    bool m_background;  ///< false also when the thread could not be created (inline then)
    std::vector<std::unique_ptr<Slot>> m_slots;
    std::binary_semaphore m_wake{0};
    std::atomic<bool> m_wakePending{false};
    std::atomic<bool> m_stop{false};
    std::mutex m_idleMutex;  ///< only for waitIdle's condition variable (the I/O thread's side)
    std::condition_variable m_idle;
    std::thread m_thread;
};

}  // namespace magcal::daemon
