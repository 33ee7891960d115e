// SPDX-License-Identifier: Apache-2.0
#pragma once
/// @file state_writer.hpp
/// @brief The state store's writes, off the caller's thread: one background I/O thread takes
/// encoded record payloads and does the atomic, durable write of each (temp file, fsync, `.prev`
/// rotation, rename, directory fsync) through the `FileSystem` seam.
///
/// Why: a durable write costs milliseconds (fsyncs; ~6 ms per record on this machine) and
/// magcald's control work runs on its one sample thread, so an inline write stalls sampling.
/// Here the caller only hands a payload over: a swap of byte vectors under a mutex that the I/O
/// thread never holds across I/O. Per record there is one pending slot; a newer hand-over
/// replaces a pending one that was not taken yet (coalesced, counted): only the newest content
/// of a file matters. Results (ok or the error, the generation on disk, consecutive failures)
/// come back as values the owner polls; the retry policy stays with the owner (StateStore).
///
/// With `background == false` the same write runs inline in `submit()` (the synchronous store:
/// the benchmark baseline and the byte-identity test).

#include <condition_variable>
#include <cstdint>
#include <mutex>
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
};

/// The outcome of the newest completed write of one record.
struct WriteResult {
    std::uint64_t seq{0};                  ///< completed writes so far (0: none yet)
    bool ok{true};                         ///< the last completed write succeeded
    Error error{};                         ///< why it failed (when !ok)
    std::uint64_t generation{0};           ///< of the last good copy on disk
    std::uint32_t consecutiveFailures{0};  ///< failed writes since the last success
    double submitted_s{0.0};               ///< [s] the `now_s` of the hand-over it wrote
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

    /// Hand `payload` over for `slot` (swapped: on return `payload` holds a spare buffer to
    /// encode the next one into; no allocation once the buffers have grown). Never waits for
    /// I/O. Returns true when it replaced a pending payload that was not written (coalesced).
    /// @param[in] now_s [s] monotonic time, returned in the result (the retry schedule's origin)
    bool submit(std::size_t slot, std::vector<std::uint8_t>& payload, double now_s);

    /// The newest result of `slot` when its seq differs from `seenSeq`; false if nothing new.
    bool poll(std::size_t slot, std::uint64_t seenSeq, WriteResult& out) const;
    /// A hand-over of `slot` is pending or being written.
    bool busy(std::size_t slot) const;
    /// Payloads of `slot` replaced before they were written.
    std::uint64_t coalesced(std::size_t slot) const;
    /// Wait until nothing is pending or in flight, at most `timeout_s`. True when idle.
    bool waitIdle(double timeout_s);

private:
    struct Slot {
        WriteTarget target;
        std::vector<std::uint8_t> pending;  ///< the newest handed-over payload (hasPending)
        bool hasPending{false};
        bool inFlight{false};
        double pendingSubmitted_s{0.0};
        std::uint64_t coalesced{0};
        WriteResult result;
    };
    void run();
    /// Take slot `i`'s pending payload and write it (I/O without the lock). Lock held on entry
    /// and on return.
    void writeOne(std::size_t i, std::unique_lock<std::mutex>& lock);
    /// The atomic write itself; updates `target` (generation, primaryGood) like the old inline
    /// StateStore::persist did.
    Result<void> atomicWrite(WriteTarget& target, std::span<const std::uint8_t> payload);
    bool idleLocked() const;

    FileSystem& m_fs;
    const std::string m_dir;
    bool m_background;  ///< false also when the thread could not be created (inline then)
    mutable std::mutex m_mutex;
    std::condition_variable m_work;  ///< to the I/O thread: a payload is pending, or stop
    std::condition_variable m_idle;  ///< from the I/O thread: a write completed
    std::vector<Slot> m_slots;
    bool m_stop{false};
    std::size_t m_next{0};                    ///< round-robin start of the slot scan
    std::vector<std::uint8_t> m_workPayload;  ///< the I/O thread's payload (swapped in)
    std::vector<std::uint8_t> m_file;         ///< the I/O thread's framed file (header + CRC)
    std::thread m_thread;
};

}  // namespace magcal::daemon
