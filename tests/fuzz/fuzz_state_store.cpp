/// @file fuzz_state_store.cpp
/// @brief The state store's loader (daemon/app/state_store.*) over any file contents, on an
/// in-memory file system: params.bin, estimators.bin or commands.bin (or all three), as the
/// primary file or only as `.prev`, framed with a correct header and CRC for every format
/// version (so the fuzzer reaches the payload decoder) or raw (the framing checks).
/// Invariants: open() never fails or throws and summary() says something; whatever the store
/// restored it can write, it reads back what it wrote (PRIMARY, not UNDECODABLE), and a second
/// write of that state produces the same payload (the encoding is stable after a migration).

#include <map>
#include <string>
#include <vector>

#include "app/state_store.hpp"
#include "harness.hpp"
#include "memory_file_system.hpp"

namespace {

using namespace magcal;
using namespace magcal::daemon;
using fuzz::MemoryFileSystem;

constexpr const char* DIR = "/state";

StoreOptions options() {
    StoreOptions o;
    o.dir = DIR;
    o.backgroundWrites = false;  // inline: deterministic, no thread per input
    return o;
}

std::string pathOf(RecordId id) {
    return std::string(DIR) + "/" + std::string(StateStore::fileName(id));
}

/// The payload of the record's primary file as the store wrote it.
std::vector<std::uint8_t> payloadOf(MemoryFileSystem& fs, RecordId id) {
    const auto& file = fs.files[pathOf(id)];
    std::span<const std::uint8_t> payload;
    std::uint64_t generation = 0;
    const FileFault f = checkStateFile(file, static_cast<std::uint16_t>(static_cast<int>(id) + 1),
                                       payload, generation);
    FUZZ_CHECK(f == FileFault::NONE,
               "the store wrote a file it cannot check: " + std::string(toString(f)));
    return {payload.begin(), payload.end()};
}

/// Persist what `store` restored for `id` (as the daemon does on its next write).
void rewrite(StateStore& store, RecordId id, double now_s) {
    switch (id) {
        case RecordId::PARAMS: {
            StateStore::PolicySnapshot snap;
            snap.active = store.active();
            snap.history = store.history();
            snap.candidate = store.candidate();
            snap.ground = store.ground();
            snap.mode = store.policyMode();
            (void)store.setLearned(store.learned(), now_s);
            (void)store.replacePolicyState(std::move(snap), now_s);
            break;
        }
        case RecordId::ESTIMATORS:
            (void)store.saveEstimators(store.estimators(), now_s);
            break;
        case RecordId::COMMANDS: {
            CommandRecord r;
            r.commandId = 0xF00DU;
            r.kind = "save";
            r.accepted = true;
            r.message = "fuzz";
            (void)store.recordCommand(r, now_s);
            break;
        }
    }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    fuzz::Input in(data, size);
    const std::uint8_t mode = in.byte();
    const std::uint8_t version = in.byte();
    const std::uint64_t generation = in.u32();
    const std::string_view body = in.rest();
    const std::vector<std::uint8_t> bytes(body.begin(), body.end());

    const unsigned which = mode & 3U;  // 0..2 one record, 3 all three
    const bool raw = (mode & 4U) != 0;
    const bool onlyPrev = (mode & 8U) != 0;
    // 0 .. FORMAT_VERSION + 1: every version this build reads and one on each side.
    const auto formatVersion =
        static_cast<std::uint16_t>(version % (StateStore::FORMAT_VERSION + 2U));

    MemoryFileSystem fs;
    for (unsigned i = 0; i < RECORD_COUNT; ++i) {
        if (which != 3U && which != i) {
            continue;
        }
        const auto id = static_cast<RecordId>(i);
        const auto kind = static_cast<std::uint16_t>(i + 1);
        fs.files[pathOf(id) + (onlyPrev ? ".prev" : "")] =
            raw ? bytes : encodeStateFile(formatVersion, kind, generation, bytes);
    }

    {
        StateStore store(fs, options());
        (void)store.open();
        FUZZ_CHECK(!store.summary().empty(), "an empty state summary");
        for (unsigned i = 0; i < RECORD_COUNT; ++i) {
            rewrite(store, static_cast<RecordId>(i), 1.0);
        }
        FUZZ_CHECK(!store.storageFailing(), "a write to the memory file system failed");
    }
    std::vector<std::uint8_t> first[RECORD_COUNT];
    for (unsigned i = 0; i < RECORD_COUNT; ++i) {
        first[i] = payloadOf(fs, static_cast<RecordId>(i));
    }
    StateStore again(fs, options());
    (void)again.open();
    for (unsigned i = 0; i < RECORD_COUNT; ++i) {
        const auto id = static_cast<RecordId>(i);
        FUZZ_CHECK(again.status(id).outcome == LoadOutcome::PRIMARY,
                   std::string(StateStore::fileName(id)) +
                       ": the store does not read back what it wrote (" +
                       std::string(toString(again.status(id).primaryFault)) + ")");
    }
    for (unsigned i = 0; i < RECORD_COUNT; ++i) {
        const auto id = static_cast<RecordId>(i);
        if (id == RecordId::COMMANDS) {
            continue;  // a second recordCommand adds a record by design
        }
        rewrite(again, id, 2.0);
        FUZZ_CHECK(payloadOf(fs, id) == first[i],
                   std::string(StateStore::fileName(id)) +
                       ": writing the restored state twice gives different payloads");
    }
    return 0;
}
