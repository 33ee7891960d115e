// SPDX-License-Identifier: Apache-2.0
#include "app/state_store.hpp"

#include <atomic>
#include <bit>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <ostream>
#include <random>
#include <thread>

#include <gtest/gtest.h>

#include "app/bytes.hpp"
#include "app/crc32.hpp"
#include "state_fixtures.hpp"
#include "temp_dir.hpp"

namespace magcal::daemon {
namespace {

namespace fs = std::filesystem;

struct TempDir : magcal::test::TempDir {  // tests/support
    TempDir() : magcal::test::TempDir("state_store") {}
};

/// Wraps the real file system and injects failures into chosen operations.
class FaultyFileSystem final : public FileSystem {
public:
    enum class Op { WRITE, RENAME, SYNC_DIR, MKDIR };

    void failNext(Op op, int times, ErrorCode code, std::string why) {
        const std::lock_guard lock(m_mutex);
        m_op = op;
        m_times = times;
        m_code = code;
        m_why = std::move(why);
    }
    int writes() const { return m_writes; }
    /// The thread of the last writeFileSynced call (the I/O thread with background writes).
    std::thread::id lastWriter() const {
        const std::lock_guard lock(m_mutex);
        return m_lastWriter;
    }

    Result<std::vector<std::uint8_t>> readFile(const std::string& path) override {
        return m_real.readFile(path);
    }
    Result<void> writeFileSynced(const std::string& path,
                                 std::span<const std::uint8_t> bytes) override {
        ++m_writes;
        {
            const std::lock_guard lock(m_mutex);
            m_lastWriter = std::this_thread::get_id();
        }
        if (auto e = injected(Op::WRITE, path)) {
            // A real ENOSPC leaves a partial file behind: model that too.
            (void)m_real.writeFileSynced(path, bytes.first(bytes.size() / 2));
            return *e;
        }
        return m_real.writeFileSynced(path, bytes);
    }
    Result<void> rename(const std::string& from, const std::string& to) override {
        if (auto e = injected(Op::RENAME, to)) {
            return *e;
        }
        return m_real.rename(from, to);
    }
    Result<void> syncDir(const std::string& dir) override {
        if (auto e = injected(Op::SYNC_DIR, dir)) {
            return *e;
        }
        return m_real.syncDir(dir);
    }
    Result<void> makeDirs(const std::string& dir) override {
        if (auto e = injected(Op::MKDIR, dir)) {
            return *e;
        }
        return m_real.makeDirs(dir);
    }
    Result<void> remove(const std::string& path) override { return m_real.remove(path); }

private:
    std::optional<tl::unexpected<Error>> injected(Op op, const std::string& path) {
        const std::lock_guard lock(m_mutex);
        if (op != m_op || m_times == 0) {
            return std::nullopt;
        }
        if (m_times > 0) {
            --m_times;
        }
        return fail(m_code, m_why + ": " + path);
    }

    PosixFileSystem m_real;
    mutable std::mutex m_mutex;  // the I/O thread calls in while the test configures
    Op m_op{Op::WRITE};
    int m_times{0};  // -1: forever
    ErrorCode m_code{ErrorCode::IO_ERROR};
    std::string m_why;
    std::atomic<int> m_writes{0};
    std::thread::id m_lastWriter{};
};

StoredParameterSet makeSet(std::uint64_t version, double gain, double offset_nT) {
    return test::storedSet(version, gain, offset_nT);
}

using test::sameSet;

std::vector<std::uint8_t> readAll(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void writeAll(const fs::path& p, const std::vector<std::uint8_t>& bytes) {
    std::ofstream out(p, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(bytes.data()),
              static_cast<std::streamsize>(bytes.size()));
}

/// Write two generations of params so that params.bin and params.bin.prev both exist (waiting
/// for the first write: a second hand-over while it is pending would coalesce with it).
void writeTwoGenerations(const std::string& dir) {
    PosixFileSystem posix;
    StateStore store(posix, {.dir = dir});
    store.open();
    ASSERT_TRUE(store.activate(makeSet(1, 1.0, 100.0), 0.0).has_value());
    ASSERT_TRUE(store.waitForWrites(10.0));
    ASSERT_TRUE(store.activate(makeSet(2, 1.2, 200.0), 0.0).has_value());
}

TEST(Crc32, MatchesTheStandardCheckValue) {
    const std::string s = "123456789";
    EXPECT_EQ(crc32({reinterpret_cast<const std::uint8_t*>(s.data()), s.size()}), 0xCBF43926U);
    EXPECT_EQ(crc32({}), 0U);
}

TEST(ByteCodec, RoundTripsEveryTypeAndFailsOnShortInput) {
    ByteWriter w;
    w.u8(0xAB);
    w.u16(0xBEEF);
    w.u32(0xDEADBEEF);
    w.u64(0x0123456789ABCDEFULL);
    w.i64(-42);
    w.f64(-0.1);
    w.boolean(true);
    w.str("héllo");
    w.bytes(std::vector<std::uint8_t>{1, 2, 3});
    const auto bytes = w.take();
    ByteReader r(bytes);
    EXPECT_EQ(r.u8(), 0xAB);
    EXPECT_EQ(r.u16(), 0xBEEF);
    EXPECT_EQ(r.u32(), 0xDEADBEEFU);
    EXPECT_EQ(r.u64(), 0x0123456789ABCDEFULL);
    EXPECT_EQ(r.i64(), -42);
    EXPECT_EQ(r.f64(), -0.1);
    EXPECT_TRUE(r.boolean());
    EXPECT_EQ(r.str(), "héllo");
    EXPECT_EQ(r.bytes(), (std::vector<std::uint8_t>{1, 2, 3}));
    EXPECT_TRUE(r.finished());

    ByteReader shortReader(std::span<const std::uint8_t>(bytes).first(10));
    (void)shortReader.u64();
    (void)shortReader.u64();  // runs out
    EXPECT_FALSE(shortReader.ok());
    EXPECT_EQ(shortReader.u32(), 0U);

    // A huge length prefix fails instead of allocating.
    ByteWriter liar;
    liar.u32(0xFFFFFFFFU);
    ByteReader lr(liar.data());
    EXPECT_TRUE(lr.str().empty());
    EXPECT_FALSE(lr.ok());
}

TEST(StateStore, FirstStartIsFreshAndClean) {
    TempDir dir;
    PosixFileSystem posix;
    StateStore store(posix, {.dir = dir.str() + "/sub/dir"});
    EXPECT_TRUE(store.open());
    EXPECT_FALSE(store.active().has_value());
    EXPECT_EQ(store.status(RecordId::PARAMS).outcome, LoadOutcome::FRESH);
    EXPECT_FALSE(store.corruptionDetected());
    EXPECT_TRUE(fs::is_directory(dir.path() / "sub" / "dir"));
    EXPECT_EQ(store.summary(), "state ok");
}

TEST(StateStore, RoundTripsEveryRecordAcrossARestart) {
    TempDir dir;
    PosixFileSystem posix;
    const StoreOptions opt{.dir = dir.str(), .historyLen = 3, .commandHistoryLen = 4};
    {
        StateStore store(posix, opt);
        ASSERT_TRUE(store.open());
        for (std::uint64_t v = 1; v <= 5; ++v) {
            ASSERT_TRUE(store
                            .activate(makeSet(v, 1.0 + 0.01 * static_cast<double>(v),
                                              10.0 * static_cast<double>(v)),
                                      1.0)
                            .has_value());
        }
        ASSERT_TRUE(store.setCandidate(makeSet(6, 0.8, -5.0), 1.0).has_value());
        std::vector<std::uint8_t> blob(1000);
        std::mt19937_64 rng(42);
        for (auto& b : blob) {
            b = static_cast<std::uint8_t>(rng());
        }
        ASSERT_TRUE(store.saveEstimators({{"sgd", 3, blob}, {"rls", 1, {}}}, 1.0).has_value());
        for (std::uint64_t id = 100; id < 106; ++id) {
            ASSERT_TRUE(store
                            .recordCommand({id, "activate", id % 2 == 0, 3,
                                            "ok " + std::to_string(id), id * 10, 1797206400.0},
                                           1.0)
                            .has_value());
        }
    }
    StateStore again(posix, opt);
    ASSERT_TRUE(again.open());
    ASSERT_TRUE(again.active().has_value());
    EXPECT_TRUE(sameSet(*again.active(), makeSet(5, 1.05, 50.0)));
    ASSERT_TRUE(again.candidate().has_value());
    EXPECT_EQ(again.candidate()->version, 6U);
    ASSERT_EQ(again.history().size(), 3U);  // bounded, newest first
    EXPECT_EQ(again.history()[0].version, 4U);
    EXPECT_EQ(again.history()[2].version, 2U);
    ASSERT_EQ(again.estimators().size(), 2U);
    EXPECT_EQ(again.estimators()[0].name, "sgd");
    EXPECT_EQ(again.estimators()[0].schemaVersion, 3U);
    EXPECT_EQ(again.estimators()[0].data.size(), 1000U);
    EXPECT_TRUE(again.estimators()[1].data.empty());
    ASSERT_EQ(again.commands().size(), 4U);  // the oldest two dropped
    EXPECT_EQ(again.findCommand(100), nullptr);
    ASSERT_NE(again.findCommand(105), nullptr);
    EXPECT_EQ(again.findCommand(105)->message, "ok 105");
    EXPECT_EQ(again.findCommand(104)->paramVersion, 1040U);
    EXPECT_TRUE(again.findCommand(104)->accepted);
    // Six hand-overs, but a pending one replaced by a newer one is not written (coalesced):
    // between 1 and 6 generations on disk, the newest content in any case.
    EXPECT_GE(again.status(RecordId::PARAMS).generation, 1U);
    EXPECT_LE(again.status(RecordId::PARAMS).generation, 6U);
}

TEST(StateStore, RevertRestoresAHistoricSetAndKeepsTheCurrentOne) {
    TempDir dir;
    PosixFileSystem posix;
    StateStore store(posix, {.dir = dir.str()});
    store.open();
    ASSERT_TRUE(store.activate(makeSet(1, 1.0, 1.0), 0).has_value());
    ASSERT_TRUE(store.activate(makeSet(2, 1.1, 2.0), 0).has_value());
    ASSERT_TRUE(store.revertTo(0, 0).has_value());
    EXPECT_EQ(store.active()->version, 1U);
    ASSERT_EQ(store.history().size(), 1U);
    EXPECT_EQ(store.history()[0].version, 2U);
    EXPECT_FALSE(store.revertTo(5, 0).has_value());
}

TEST(StateStore, WritesAreAtomicWithAPreviousGeneration) {
    TempDir dir;
    writeTwoGenerations(dir.str());
    EXPECT_TRUE(fs::exists(dir.path() / "params.bin"));
    EXPECT_TRUE(fs::exists(dir.path() / "params.bin.prev"));
    EXPECT_FALSE(fs::exists(dir.path() / "params.bin.tmp"));
    // The file has the documented header.
    const auto bytes = readAll(dir.path() / "params.bin");
    ASSERT_GT(bytes.size(), 36U);
    EXPECT_EQ(std::string(bytes.begin(), bytes.begin() + 8), "MAGCALST");
    std::span<const std::uint8_t> payload;
    std::uint64_t gen = 0;
    EXPECT_EQ(checkStateFile(bytes, 1, payload, gen), FileFault::NONE);
    EXPECT_EQ(gen, 2U);
    EXPECT_EQ(checkStateFile(readAll(dir.path() / "params.bin.prev"), 1, payload, gen),
              FileFault::NONE);
    EXPECT_EQ(gen, 1U);
}

struct CorruptionCase {
    const char* name;
    FileFault expected;
    void (*corrupt)(std::vector<std::uint8_t>&);
};

class StateStoreCorruption : public ::testing::TestWithParam<CorruptionCase> {};

TEST_P(StateStoreCorruption, FallsBackToThePreviousGenerationAndFlagsIt) {
    TempDir dir;
    writeTwoGenerations(dir.str());
    auto bytes = readAll(dir.path() / "params.bin");
    GetParam().corrupt(bytes);
    writeAll(dir.path() / "params.bin", bytes);

    PosixFileSystem posix;
    StateStore store(posix, {.dir = dir.str()});
    EXPECT_FALSE(store.open());
    const auto& st = store.status(RecordId::PARAMS);
    EXPECT_EQ(st.primaryFault, GetParam().expected) << toString(st.primaryFault);
    EXPECT_EQ(st.outcome, LoadOutcome::FELL_BACK);
    EXPECT_TRUE(store.corruptionDetected());
    ASSERT_TRUE(store.active().has_value());
    EXPECT_EQ(store.active()->version, 1U);  // the last good copy, not nothing
    EXPECT_NE(store.summary().find("params.bin fell back"), std::string::npos) << store.summary();

    // The next write must not rotate the corrupt primary over the good .prev.
    ASSERT_TRUE(store.activate(makeSet(3, 1.3, 300.0), 0.0).has_value());
    ASSERT_TRUE(store.waitForWrites(10.0));
    std::span<const std::uint8_t> payload;
    std::uint64_t gen = 0;
    EXPECT_EQ(checkStateFile(readAll(dir.path() / "params.bin.prev"), 1, payload, gen),
              FileFault::NONE);
    StateStore after(posix, {.dir = dir.str()});
    EXPECT_TRUE(after.open());
    EXPECT_EQ(after.active()->version, 3U);
    EXPECT_EQ(after.history()[0].version, 1U);
}

std::vector<std::uint8_t> reseal(std::vector<std::uint8_t> b) {
    // Recompute the CRC so only the semantic change remains.
    const std::size_t body = b.size() - 4;
    const std::uint32_t c = crc32(std::span(b).first(body));
    for (int i = 0; i < 4; ++i) {
        b[body + static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(c >> (8 * i));
    }
    return b;
}

INSTANTIATE_TEST_SUITE_P(
    EveryKind, StateStoreCorruption,
    ::testing::Values(CorruptionCase{"TruncatedHalf", FileFault::TRUNCATED,
                                     [](std::vector<std::uint8_t>& b) { b.resize(b.size() / 2); }},
                      CorruptionCase{"TruncatedToHeader", FileFault::TRUNCATED,
                                     [](std::vector<std::uint8_t>& b) { b.resize(20); }},
                      CorruptionCase{"Empty", FileFault::TRUNCATED,
                                     [](std::vector<std::uint8_t>& b) { b.clear(); }},
                      CorruptionCase{"BitFlipInPayload", FileFault::BAD_CHECKSUM,
                                     [](std::vector<std::uint8_t>& b) { b[b.size() / 2] ^= 0x10; }},
                      CorruptionCase{"BitFlipInCrc", FileFault::BAD_CHECKSUM,
                                     [](std::vector<std::uint8_t>& b) { b.back() ^= 0x01; }},
                      CorruptionCase{"BitFlipInLength", FileFault::TRUNCATED,
                                     [](std::vector<std::uint8_t>& b) { b[28] ^= 0x01; }},
                      CorruptionCase{"TrailingGarbage", FileFault::BAD_CHECKSUM,
                                     [](std::vector<std::uint8_t>& b) { b.push_back(0); }},
                      CorruptionCase{"BadMagic", FileFault::BAD_MAGIC,
                                     [](std::vector<std::uint8_t>& b) { b[0] = 'X'; }},
                      CorruptionCase{"WrongVersion", FileFault::WRONG_VERSION,
                                     [](std::vector<std::uint8_t>& b) {
                                         b[8] = 99;
                                         b = reseal(b);
                                     }},
                      CorruptionCase{"WrongKind", FileFault::WRONG_KIND,
                                     [](std::vector<std::uint8_t>& b) {
                                         b[10] = 3;
                                         b = reseal(b);
                                     }},
                      CorruptionCase{"UndecodablePayload", FileFault::UNDECODABLE,
                                     [](std::vector<std::uint8_t>& b) {
                                         b[32] = 7;  // the "has active" boolean must be 0 or 1
                                         b = reseal(b);
                                     }}),
    [](const auto& p) { return std::string(p.param.name); });

TEST(StateStore, BothCopiesCorruptGivesNoGoodCopyAndAFlag) {
    TempDir dir;
    writeTwoGenerations(dir.str());
    writeAll(dir.path() / "params.bin", {1, 2, 3});
    writeAll(dir.path() / "params.bin.prev", {4, 5, 6});
    PosixFileSystem posix;
    StateStore store(posix, {.dir = dir.str()});
    EXPECT_FALSE(store.open());
    EXPECT_EQ(store.status(RecordId::PARAMS).outcome, LoadOutcome::NO_GOOD_COPY);
    EXPECT_TRUE(store.corruptionDetected());
    EXPECT_FALSE(store.active().has_value());  // the caller uses the configured set
    // Saving recovers; neither corrupt file is kept as .prev over a good one.
    ASSERT_TRUE(store.activate(makeSet(9, 1.0, 0.0), 0.0).has_value());
    ASSERT_TRUE(store.waitForWrites(10.0));
    StateStore after(posix, {.dir = dir.str()});
    EXPECT_TRUE(after.open());
    EXPECT_EQ(after.active()->version, 9U);
}

TEST(StateStore, MissingPrimaryWithPrevFallsBack) {
    // A crash between "rename current to .prev" and "rename temp to current".
    TempDir dir;
    writeTwoGenerations(dir.str());
    fs::remove(dir.path() / "params.bin");
    writeAll(dir.path() / "params.bin.tmp", {0xde, 0xad});  // torn temp file
    PosixFileSystem posix;
    StateStore store(posix, {.dir = dir.str()});
    store.open();
    EXPECT_EQ(store.status(RecordId::PARAMS).outcome, LoadOutcome::FELL_BACK);
    EXPECT_EQ(store.active()->version, 1U);
    EXPECT_FALSE(fs::exists(dir.path() / "params.bin.tmp"));  // cleaned up
}

TEST(StateStore, EstimatorAndCommandRecordsAlsoFallBack) {
    TempDir dir;
    PosixFileSystem posix;
    {
        StateStore store(posix, {.dir = dir.str()});
        store.open();
        ASSERT_TRUE(store.saveEstimators({{"sgd", 1, {1, 2, 3}}}, 0).has_value());
        ASSERT_TRUE(store.recordCommand({1, "save", true, 0, "", 0, 0}, 0).has_value());
        ASSERT_TRUE(store.waitForWrites(10.0));  // two generations each, not one coalesced
        ASSERT_TRUE(store.saveEstimators({{"sgd", 1, {4, 5, 6}}}, 0).has_value());
        ASSERT_TRUE(store.recordCommand({2, "save", true, 0, "", 0, 0}, 0).has_value());
    }
    for (const char* name : {"estimators.bin", "commands.bin"}) {
        auto b = readAll(dir.path() / name);
        b[b.size() - 6] ^= 0x80;
        writeAll(dir.path() / name, b);
    }
    StateStore store(posix, {.dir = dir.str()});
    EXPECT_FALSE(store.open());
    EXPECT_EQ(store.status(RecordId::ESTIMATORS).outcome, LoadOutcome::FELL_BACK);
    EXPECT_EQ(store.estimators()[0].data, (std::vector<std::uint8_t>{1, 2, 3}));
    EXPECT_EQ(store.status(RecordId::COMMANDS).outcome, LoadOutcome::FELL_BACK);
    EXPECT_NE(store.findCommand(1), nullptr);
    EXPECT_EQ(store.findCommand(2), nullptr);
    EXPECT_EQ(store.status(RecordId::PARAMS).outcome, LoadOutcome::FRESH);
}

// The next three tests pin the inline (synchronous) mode's failure semantics, which the
// background mode keeps (same backoff, same retry schedule; StateStoreBackground below).
TEST(StateStore, RealFailureParentIsAFileIsReportedAndTheStoreKeepsWorking) {
    // Root ignores permission bits, so make an honestly unwritable directory: its parent is a
    // regular file (mkdir gives ENOTDIR).
    TempDir dir;
    writeAll(dir.path() / "blocker", {1});
    PosixFileSystem posix;
    StateStore store(
        posix, {.dir = (dir.path() / "blocker" / "state").string(), .backgroundWrites = false});
    EXPECT_FALSE(store.open());
    EXPECT_TRUE(store.storageFailing());
    EXPECT_NE(store.summary().find("directory unusable"), std::string::npos) << store.summary();
    auto r = store.activate(makeSet(1, 1.0, 0.0), 10.0);
    ASSERT_FALSE(r.has_value());
    EXPECT_EQ(r.error().code, ErrorCode::IO_ERROR);
    EXPECT_NE(r.error().message.find("Not a directory"), std::string::npos) << r.error().message;
    EXPECT_TRUE(store.storageFailing());
    EXPECT_EQ(store.active()->version, 1U);  // kept in memory
    EXPECT_NE(store.summary().find("not saved"), std::string::npos);

    // Fix the storage; the retry after the backoff succeeds.
    fs::remove(dir.path() / "blocker");
    EXPECT_FALSE(store.service(10.5));  // backoff (1 s) not expired yet
    EXPECT_TRUE(store.service(11.0));
    EXPECT_FALSE(store.storageFailing());
    StateStore after(posix, {.dir = (dir.path() / "blocker" / "state").string()});
    EXPECT_TRUE(after.open());
    EXPECT_EQ(after.active()->version, 1U);
}

TEST(StateStore, DiskFullRetriesWithExponentialBackoffAndKeepsTheGoodFile) {
    TempDir dir;
    FaultyFileSystem faulty;
    StateStore store(
        faulty,
        {.dir = dir.str(), .retryInitial_s = 1.0, .retryMax_s = 8.0, .backgroundWrites = false});
    store.open();
    ASSERT_TRUE(store.activate(makeSet(1, 1.0, 0.0), 0.0).has_value());

    faulty.failNext(FaultyFileSystem::Op::WRITE, -1, ErrorCode::IO_ERROR,
                    "No space left on device");
    auto r = store.activate(makeSet(2, 1.1, 0.0), 100.0);
    ASSERT_FALSE(r.has_value());
    EXPECT_NE(r.error().message.find("No space left"), std::string::npos);
    const auto& st = store.status(RecordId::PARAMS);
    EXPECT_TRUE(st.dirty);
    EXPECT_DOUBLE_EQ(st.nextRetry_s, 101.0);
    // In backoff, a further change is not written at all (no hammering of a full disk).
    const int writesBefore = faulty.writes();
    EXPECT_FALSE(store.activate(makeSet(3, 1.2, 0.0), 100.5).has_value());
    EXPECT_EQ(faulty.writes(), writesBefore);
    // Each failed retry doubles the delay: 1, 2, 4, 8, 8 (capped).
    double t = 101.0;
    for (double expectedDelay : {2.0, 4.0, 8.0, 8.0}) {
        EXPECT_FALSE(store.service(t));
        EXPECT_DOUBLE_EQ(st.nextRetry_s, t + expectedDelay);
        t += expectedDelay;
    }
    EXPECT_EQ(st.failedWrites, 5U);
    // The good file on disk is untouched and still loads.
    {
        PosixFileSystem posix;
        StateStore reader(posix, {.dir = dir.str()});
        EXPECT_TRUE(reader.open());
        EXPECT_EQ(reader.active()->version, 1U);
    }
    // Space comes back: the next due retry writes the newest state.
    faulty.failNext(FaultyFileSystem::Op::WRITE, 0, ErrorCode::IO_ERROR, "");
    EXPECT_TRUE(store.service(t));
    EXPECT_FALSE(store.storageFailing());
    EXPECT_EQ(st.failedWrites, 0U);
    PosixFileSystem posix;
    StateStore reader(posix, {.dir = dir.str()});
    EXPECT_TRUE(reader.open());
    EXPECT_EQ(reader.active()->version, 3U);
    EXPECT_EQ(reader.history()[0].version, 2U);
}

TEST(StateStore, FailedRenameOrDirSyncIsReportedAndFlushIgnoresBackoff) {
    TempDir dir;
    FaultyFileSystem faulty;
    StateStore store(faulty, {.dir = dir.str(), .retryInitial_s = 60.0, .backgroundWrites = false});
    store.open();
    faulty.failNext(FaultyFileSystem::Op::RENAME, 1, ErrorCode::IO_ERROR, "Input/output error");
    EXPECT_FALSE(store.activate(makeSet(1, 1.0, 0.0), 0.0).has_value());
    EXPECT_TRUE(store.storageFailing());
    EXPECT_TRUE(store.flush(1.0));  // shutdown: write now despite the 60 s backoff
    faulty.failNext(FaultyFileSystem::Op::SYNC_DIR, 1, ErrorCode::IO_ERROR, "Input/output error");
    EXPECT_FALSE(store.saveEstimators({{"rls", 2, {9}}}, 2.0).has_value());
    EXPECT_TRUE(store.status(RecordId::ESTIMATORS).dirty);
    EXPECT_TRUE(store.flush(3.0));
    PosixFileSystem posix;
    StateStore reader(posix, {.dir = dir.str()});
    EXPECT_TRUE(reader.open());
    EXPECT_EQ(reader.active()->version, 1U);
    EXPECT_EQ(reader.estimators()[0].data, std::vector<std::uint8_t>{9});
}

TEST(StateStore, RestartResumesAfterManyWritesWithoutLosingGenerations) {
    TempDir dir;
    PosixFileSystem posix;
    std::uint64_t lastGen = 0;
    for (int restart = 0; restart < 5; ++restart) {
        StateStore store(posix, {.dir = dir.str(), .historyLen = 4});
        ASSERT_TRUE(store.open());
        if (restart > 0) {
            ASSERT_TRUE(store.active().has_value());
            EXPECT_EQ(store.active()->version, static_cast<std::uint64_t>(restart) * 3);
            EXPECT_EQ(store.status(RecordId::PARAMS).generation, lastGen);
        }
        for (int k = 1; k <= 3; ++k) {
            ASSERT_TRUE(
                store.activate(makeSet(static_cast<std::uint64_t>(restart * 3 + k), 1.0, 0.0), 0)
                    .has_value());
        }
        ASSERT_TRUE(store.waitForWrites(10.0));
        lastGen = store.status(RecordId::PARAMS).generation;
    }
}

}  // namespace
}  // namespace magcal::daemon

namespace magcal::daemon {
namespace {

TEST(StateStoreFormat2, PolicySnapshotGroundLearnedModeAndParentsSurviveARestart) {
    TempDir dir;
    PosixFileSystem posix;
    const StoreOptions opt{.dir = dir.str(), .historyLen = 2};
    {
        StateStore store(posix, opt);
        ASSERT_TRUE(store.open());
        StateStore::PolicySnapshot snap;
        snap.active = makeSet(9, 1.1, 30.0);
        snap.active->parentVersion = 7;
        snap.active->created_unix_s = 1797206000.5;
        snap.history = {makeSet(8, 1.0, 20.0), makeSet(5, 0.9, 10.0), makeSet(3, 0.8, 5.0)};
        snap.candidate = makeSet(10, 1.2, 40.0);
        snap.ground = makeSet(4, 1.05, 15.0);
        snap.ground->origin = ParamOrigin::GROUND;
        snap.mode = 1;  // manual
        ASSERT_TRUE(store.replacePolicyState(snap, 1.0).has_value());
        ASSERT_TRUE(store.setLearned(makeSet(11, 1.15, 35.0), 1.0).has_value());
    }
    StateStore again(posix, opt);
    ASSERT_TRUE(again.open());
    ASSERT_TRUE(again.active().has_value());
    EXPECT_EQ(again.active()->version, 9U);
    EXPECT_EQ(again.active()->parentVersion, 7U);
    EXPECT_EQ(again.active()->created_unix_s, 1797206000.5);
    ASSERT_EQ(again.history().size(), 2U);  // trimmed to historyLen, newest first
    EXPECT_EQ(again.history()[1].version, 5U);
    ASSERT_TRUE(again.candidate().has_value());
    EXPECT_EQ(again.candidate()->version, 10U);
    ASSERT_TRUE(again.ground().has_value());
    EXPECT_EQ(again.ground()->origin, ParamOrigin::GROUND);
    ASSERT_TRUE(again.learned().has_value());
    EXPECT_TRUE(sameSet(*again.learned(), makeSet(11, 1.15, 35.0)));
    ASSERT_TRUE(again.policyMode().has_value());
    EXPECT_EQ(*again.policyMode(), 1U);
    std::span<const std::uint8_t> payload;
    std::uint64_t gen = 0;
    std::uint16_t version = 0;
    EXPECT_EQ(checkStateFile(readAll(dir.path() / "params.bin"), 1, payload, gen, version),
              FileFault::NONE);
    EXPECT_EQ(version, StateStore::FORMAT_VERSION);
}

/// A params.bin exactly as format 1 wrote it (no parent/created, no ground/learned/mode).
std::vector<std::uint8_t> formatOneParams(const StoredParameterSet& active,
                                          const StoredParameterSet& candidate) {
    const auto put = [](ByteWriter& w, const StoredParameterSet& s) {
        w.u64(s.version);
        w.u32(s.sensorId);
        w.str(s.model);
        for (double v : s.matrix) {
            w.f64(v);
        }
        for (double v : s.offset_S_nT) {
            w.f64(v);
        }
        w.u32(0);  // no hk
        w.u32(0);  // no sigma
        w.u8(static_cast<std::uint8_t>(s.origin));
        w.str(s.reason);
        w.f64(s.activated_unix_s);
        w.f64(s.validationRms_nT);
    };
    ByteWriter w;
    w.boolean(true);
    put(w, active);
    w.boolean(true);
    put(w, candidate);
    w.u32(0);  // history
    const auto payload = w.take();
    return encodeStateFile(1, 1, 4, payload);
}

TEST(StateStoreFormat2, ReadsAFormatOneFileMovesItsCandidateToLearnedAndRewritesCurrent) {
    TempDir dir;
    StoredParameterSet a = makeSet(3, 1.0, 10.0);
    a.hk.clear();
    a.sigma.clear();
    StoredParameterSet c = makeSet(4, 1.1, 12.0);
    c.hk.clear();
    c.sigma.clear();
    writeAll(dir.path() / "params.bin", formatOneParams(a, c));
    PosixFileSystem posix;
    {
        StateStore store(posix, {.dir = dir.str()});
        EXPECT_TRUE(store.open()) << store.summary();
        ASSERT_TRUE(store.active().has_value());
        EXPECT_TRUE(sameSet(*store.active(), a));
        EXPECT_EQ(store.active()->parentVersion, 0U);
        EXPECT_FALSE(store.candidate().has_value());  // v1's candidate was the learned set
        ASSERT_TRUE(store.learned().has_value());
        EXPECT_EQ(store.learned()->version, 4U);
        EXPECT_FALSE(store.ground().has_value());
        EXPECT_FALSE(store.policyMode().has_value());
        ASSERT_TRUE(store.setCandidate(std::nullopt, 1.0).has_value());  // any write migrates
    }
    std::span<const std::uint8_t> payload;
    std::uint64_t gen = 0;
    std::uint16_t version = 0;
    EXPECT_EQ(checkStateFile(readAll(dir.path() / "params.bin"), 1, payload, gen, version),
              FileFault::NONE);
    EXPECT_EQ(version, StateStore::FORMAT_VERSION);
    EXPECT_EQ(gen, 5U);
    StateStore again(posix, {.dir = dir.str()});
    ASSERT_TRUE(again.open());
    EXPECT_EQ(again.learned()->version, 4U);
    EXPECT_EQ(again.active()->version, 3U);
}

// --- format 3: each set's quality block

/// A params.bin exactly as format 2 wrote it: format 1's sets plus parent and created time,
/// then the ground and learned slots and the policy mode; no quality.
std::vector<std::uint8_t> formatTwoParams(const StoredParameterSet& active,
                                          const StoredParameterSet& learned) {
    const auto put = [](ByteWriter& w, const StoredParameterSet& s) {
        w.u64(s.version);
        w.u32(s.sensorId);
        w.str(s.model);
        for (double v : s.matrix) {
            w.f64(v);
        }
        for (double v : s.offset_S_nT) {
            w.f64(v);
        }
        w.u32(static_cast<std::uint32_t>(s.hk.size()));
        for (const auto& t : s.hk) {
            w.u32(t.channel);
            for (double v : t.coeff_S_nT_per_unit) {
                w.f64(v);
            }
        }
        w.u32(static_cast<std::uint32_t>(s.sigma.size()));
        for (double v : s.sigma) {
            w.f64(v);
        }
        w.u8(static_cast<std::uint8_t>(s.origin));
        w.str(s.reason);
        w.f64(s.activated_unix_s);
        w.f64(s.validationRms_nT);
        w.u64(s.parentVersion);
        w.f64(s.created_unix_s);
    };
    ByteWriter w;
    w.boolean(true);
    put(w, active);
    w.boolean(false);  // no candidate
    w.u32(0);          // history
    w.boolean(false);  // no ground
    w.boolean(true);
    put(w, learned);
    w.boolean(true);  // mode: manual
    w.u8(1);
    const auto payload = w.take();
    return encodeStateFile(2, 1, 7, payload);
}

StoredParameterSet withQuality(StoredParameterSet s, double scale = 1.0) {
    s.quality = test::storedQuality(scale);
    return s;
}

TEST(StateStoreFormat3, EverySetsQualitySurvivesARestartBitForBit) {
    TempDir dir;
    PosixFileSystem posix;
    StateStore::PolicySnapshot snap;
    snap.active = withQuality(makeSet(9, 1.1, 30.0), 1.0);
    snap.history = {withQuality(makeSet(8, 1.0, 20.0), 2.0), makeSet(5, 0.9, 10.0)};
    snap.candidate = withQuality(makeSet(10, 1.2, 40.0), 0.5);
    snap.ground = makeSet(4, 1.05, 15.0);  // a ground upload has no quality
    snap.ground->origin = ParamOrigin::GROUND;
    snap.mode = 0;
    // Values a round trip through text would not keep: the bits must come back.
    snap.active->quality->covariance[1] = std::nextafter(snap.active->quality->covariance[1], 1.0);
    snap.active->quality->sigma[3] = 0.1 + 0.2;
    {
        StateStore store(posix, {.dir = dir.str()});
        ASSERT_TRUE(store.open());
        ASSERT_TRUE(store.replacePolicyState(snap, 1.0).has_value());
        ASSERT_TRUE(store.setLearned(withQuality(makeSet(11, 1.15, 35.0), 3.0), 1.0).has_value());
        ASSERT_TRUE(store.waitForWrites(10.0));
    }
    StateStore again(posix, {.dir = dir.str()});
    ASSERT_TRUE(again.open()) << again.summary();
    EXPECT_TRUE(again.refusedSets().empty());
    ASSERT_TRUE(again.active() && again.active()->quality);
    EXPECT_TRUE(sameSet(*again.active(), *snap.active));
    EXPECT_EQ(again.active()->quality->covariance, snap.active->quality->covariance);
    EXPECT_EQ(std::bit_cast<std::uint64_t>(again.active()->quality->sigma[3]),
              std::bit_cast<std::uint64_t>(0.1 + 0.2));
    ASSERT_EQ(again.history().size(), 2U);
    EXPECT_TRUE(sameSet(again.history()[0], snap.history[0]));
    EXPECT_FALSE(again.history()[1].quality.has_value()) << "no quality stays none";
    ASSERT_TRUE(again.candidate());
    EXPECT_TRUE(sameSet(*again.candidate(), *snap.candidate));
    ASSERT_TRUE(again.ground());
    EXPECT_FALSE(again.ground()->quality.has_value());
    ASSERT_TRUE(again.learned() && again.learned()->quality);
    EXPECT_EQ(again.learned()->quality->sigma, test::storedQuality(3.0).sigma);
    std::span<const std::uint8_t> payload;
    std::uint64_t gen = 0;
    std::uint16_t version = 0;
    EXPECT_EQ(checkStateFile(readAll(dir.path() / "params.bin"), 1, payload, gen, version),
              FileFault::NONE);
    EXPECT_EQ(version, 3U);
}

TEST(StateStoreFormat3, AFormatTwoFileRestoresWithQualityUnknownAndMigrates) {
    TempDir dir;
    StoredParameterSet a = makeSet(6, 1.0, 10.0);
    a.parentVersion = 5;
    a.created_unix_s = 1797206000.0;
    const StoredParameterSet l = makeSet(7, 1.1, 12.0);
    writeAll(dir.path() / "params.bin", formatTwoParams(a, l));
    PosixFileSystem posix;
    {
        StateStore store(posix, {.dir = dir.str()});
        EXPECT_TRUE(store.open()) << store.summary();
        EXPECT_EQ(store.status(RecordId::PARAMS).outcome, LoadOutcome::PRIMARY);
        ASSERT_TRUE(store.active().has_value());
        EXPECT_TRUE(sameSet(*store.active(), a)) << "every format-2 field read back";
        EXPECT_FALSE(store.active()->quality.has_value()) << "quality unknown";
        ASSERT_TRUE(store.learned().has_value());
        EXPECT_TRUE(sameSet(*store.learned(), l));
        ASSERT_TRUE(store.policyMode().has_value());
        EXPECT_EQ(*store.policyMode(), 1U);
        // The next write is format 3 and carries a quality from then on.
        StateStore::PolicySnapshot snap;
        snap.active = withQuality(*store.active());
        snap.mode = store.policyMode();
        ASSERT_TRUE(store.replacePolicyState(snap, 1.0).has_value());
        ASSERT_TRUE(store.waitForWrites(10.0));
    }
    std::span<const std::uint8_t> payload;
    std::uint64_t gen = 0;
    std::uint16_t version = 0;
    EXPECT_EQ(checkStateFile(readAll(dir.path() / "params.bin"), 1, payload, gen, version),
              FileFault::NONE);
    EXPECT_EQ(version, StateStore::FORMAT_VERSION);
    StateStore again(posix, {.dir = dir.str()});
    ASSERT_TRUE(again.open());
    ASSERT_TRUE(again.active() && again.active()->quality);
    EXPECT_EQ(*again.active()->quality, test::storedQuality());
    EXPECT_EQ(again.learned()->version, 7U);
}

struct BadQuality {
    const char* name;
    void (*spoil)(StoredQuality&);
    const char* expect;  ///< in the refusal
};

const BadQuality BAD_QUALITIES[] = {
    {"nan_sigma", [](StoredQuality& q) { q.sigma[2] = std::nan(""); }, "sigma[2]"},
    {"negative_sigma", [](StoredQuality& q) { q.sigma[0] = -1e-4; }, "sigma[0]"},
    {"inf_covariance", [](StoredQuality& q) { q.covariance[7] = INFINITY; },
     "covariance[1][1] not finite"},
    {"not_positive_definite",
     [](StoredQuality& q) {
         // o_x and M11 correlated beyond 1: an indefinite matrix with a positive diagonal.
         q.covariance[0 * 6 + 3] = q.covariance[3 * 6 + 0] = 1.5 * q.sigma[0] * q.sigma[3];
     },
     "not positive definite"},
    {"asymmetric", [](StoredQuality& q) { q.covariance[1] *= 2.0; }, "not symmetric"},
    {"wrong_size", [](StoredQuality& q) { q.covariance.pop_back(); }, "covariance 35"},
    {"richer_model", [](StoredQuality& q) { q.modelKind = 2; }, "richer than the set's 'diag'"},
    {"unknown_model", [](StoredQuality& q) { q.modelKind = 7; }, "model kind 7"},
    {"unknown_estimator", [](StoredQuality& q) { q.estimator = 42; }, "estimator 42"},
    {"nan_statistics", [](StoredQuality& q) { q.train.rms_nT = std::nan(""); }, "train"},
    {"unknown_with_vectors", [](StoredQuality& q) { q.known = false; }, "not known but"},
    {"nan_condition", [](StoredQuality& q) { q.conditionNumber = std::nan(""); }, "condition"},
};

void PrintTo(const BadQuality& b, std::ostream* os) {
    *os << b.name;
}

class RestoredQualityValidation : public ::testing::TestWithParam<BadQuality> {};

TEST_P(RestoredQualityValidation, ABadQualityBlockIsDroppedLoudlyAndTheSetKept) {
    TempDir dir;
    PosixFileSystem posix;
    StoredParameterSet bad = withQuality(makeSet(5, 1.2, 50.0));
    GetParam().spoil(*bad.quality);
    const StoredParameterSet previous = withQuality(makeSet(4, 1.0, 40.0), 2.0);
    {
        StateStore store(posix, {.dir = dir.str()});
        ASSERT_TRUE(store.open());
        ASSERT_TRUE(store.activate(previous, 0.0).has_value());
        ASSERT_TRUE(store.activate(bad, 0.0).has_value());  // the CRC is right, the block is not
        ASSERT_TRUE(store.waitForWrites(10.0));
    }
    StateStore store(posix, {.dir = dir.str(), .sensorId = 7});
    EXPECT_FALSE(store.open()) << "a refused block is not a clean start";
    EXPECT_TRUE(store.corruptionDetected());
    ASSERT_TRUE(store.active().has_value());
    EXPECT_EQ(store.active()->version, 5U) << "the set itself is kept";
    EXPECT_FALSE(store.active()->quality.has_value()) << "its quality is unknown";
    StoredParameterSet expected = bad;
    expected.quality.reset();
    EXPECT_TRUE(sameSet(*store.active(), expected));
    ASSERT_EQ(store.history().size(), 1U);
    EXPECT_TRUE(sameSet(store.history()[0], previous)) << "a good block next to it stays";
    ASSERT_EQ(store.refusedSets().size(), 1U);
    const std::string& line = store.refusedSets()[0];
    EXPECT_NE(line.find("active set v5 quality"), std::string::npos) << line;
    EXPECT_NE(line.find(GetParam().expect), std::string::npos) << line;
    EXPECT_NE(line.find("the set is kept"), std::string::npos) << line;
    EXPECT_NE(store.summary().find(GetParam().expect), std::string::npos) << store.summary();
    EXPECT_EQ(store.refusedMaxVersion(), 0U) << "no set was refused: no version to skip";
}

INSTANTIATE_TEST_SUITE_P(Faults, RestoredQualityValidation, ::testing::ValuesIn(BAD_QUALITIES),
                         [](const auto& tp) { return std::string(tp.param.name); });

TEST(RestoredQualityValidation, GoodBlocksPassIncludingAnUndeterminedPlaceholder) {
    EXPECT_TRUE(validateStoredQuality(test::storedQuality(), "diag").has_value());
    EXPECT_TRUE(validateStoredQuality(test::storedQuality(), "sym+hk").has_value())
        << "a poorer layout than the set's model is fine";
    // calib::safeInverse gives an undetermined direction the variance 1e30; rounding against it
    // leaves off-diagonal terms far beyond the determined block's: still a valid block.
    StoredQuality u = test::storedQuality();
    u.undetermined = std::uint64_t{1} << 2;  // M33
    u.covariance[2 * 6 + 2] = 1e30;
    u.covariance[2 * 6 + 5] = u.covariance[5 * 6 + 2] = 3e14;
    u.sigma[2] = 1e15;
    u.conditionNumber = INFINITY;
    EXPECT_TRUE(validateStoredQuality(u, "diag").has_value())
        << validateStoredQuality(u, "diag").error().message;
    // Unknown quality with only the estimator and counts.
    StoredQuality k;
    k.estimator = 5;
    k.steps = 100;
    EXPECT_TRUE(validateStoredQuality(k, "diag").has_value());
}

TEST(StateStoreFormat2, AFutureFormatIsRefusedNotMisread) {
    TempDir dir;
    ByteWriter w;
    w.boolean(false);
    w.boolean(false);
    w.u32(0);
    const auto payload = w.take();
    writeAll(dir.path() / "params.bin",
             encodeStateFile(StateStore::FORMAT_VERSION + 1, 1, 1, payload));
    PosixFileSystem posix;
    StateStore store(posix, {.dir = dir.str()});
    EXPECT_FALSE(store.open());
    EXPECT_EQ(store.status(RecordId::PARAMS).primaryFault, FileFault::WRONG_VERSION);
    EXPECT_EQ(store.status(RecordId::PARAMS).outcome, LoadOutcome::NO_GOOD_COPY);
}

}  // namespace
}  // namespace magcal::daemon

// --- background writes (the default): the I/O thread behind the store

namespace magcal::daemon {
namespace {

/// Real file operations, but writes of one chosen file (e.g. "params.bin.tmp") wait at a gate
/// until the test opens it, so a test can hold the I/O thread inside a write. The gate gives up
/// after 10 s and records that (a hand-over that waited for I/O would run into that bound).
class GatedFileSystem final : public FileSystem {
public:
    explicit GatedFileSystem(std::string gatedName) : m_gated(std::move(gatedName)) {}

    void release() {
        {
            const std::lock_guard lock(m_mutex);
            m_open = true;
        }
        m_cv.notify_all();
    }
    /// Wait (at most timeout_s) until a write is held at the gate.
    bool waitUntilBlocked(double timeout_s) {
        std::unique_lock lock(m_mutex);
        return m_cv.wait_for(lock, std::chrono::duration<double>(timeout_s),
                             [&] { return m_blocked > 0; });
    }
    int blocked() const {
        const std::lock_guard lock(m_mutex);
        return m_blocked;
    }
    bool gaveUp() const {
        const std::lock_guard lock(m_mutex);
        return m_gaveUp;
    }
    /// writeFileSynced calls for a file name (the temp file: "params.bin.tmp").
    int writes(const std::string& name) const {
        const std::lock_guard lock(m_mutex);
        const auto it = m_writes.find(name);
        return it == m_writes.end() ? 0 : it->second;
    }

    Result<std::vector<std::uint8_t>> readFile(const std::string& path) override {
        return m_real.readFile(path);
    }
    Result<void> writeFileSynced(const std::string& path,
                                 std::span<const std::uint8_t> bytes) override {
        const std::string name = fs::path(path).filename().string();
        {
            std::unique_lock lock(m_mutex);
            ++m_writes[name];
            if (name == m_gated && !m_open) {
                ++m_blocked;
                m_cv.notify_all();
                if (!m_cv.wait_for(lock, std::chrono::seconds(10), [&] { return m_open; })) {
                    m_gaveUp = true;
                }
                --m_blocked;
            }
        }
        return m_real.writeFileSynced(path, bytes);
    }
    Result<void> rename(const std::string& from, const std::string& to) override {
        return m_real.rename(from, to);
    }
    Result<void> syncDir(const std::string& dir) override { return m_real.syncDir(dir); }
    Result<void> makeDirs(const std::string& dir) override { return m_real.makeDirs(dir); }
    Result<void> remove(const std::string& path) override { return m_real.remove(path); }

private:
    PosixFileSystem m_real;
    const std::string m_gated;
    mutable std::mutex m_mutex;
    std::condition_variable m_cv;
    bool m_open{false};
    int m_blocked{0};
    bool m_gaveUp{false};
    std::map<std::string, int> m_writes;
};

TEST(StateStoreBackground, HandOversReturnWhileTheIoThreadIsBlockedInAWrite) {
    TempDir dir;
    GatedFileSystem gated("params.bin.tmp");
    StateStore store(gated, {.dir = dir.str()});
    ASSERT_TRUE(store.open());
    ASSERT_TRUE(store.activate(makeSet(1, 1.0, 10.0), 0.0).has_value());
    ASSERT_TRUE(gated.waitUntilBlocked(10.0)) << "the I/O thread never started the write";
    // The I/O thread is now inside params.bin's write. These return without waiting for it (a
    // hand-over that waited would sit here until the gate gives up after 10 s).
    ASSERT_TRUE(store.activate(makeSet(2, 1.1, 20.0), 1.0).has_value());
    ASSERT_TRUE(store.activate(makeSet(3, 1.2, 30.0), 2.0).has_value());
    ASSERT_TRUE(store.setLearned(makeSet(4, 1.3, 40.0), 3.0).has_value());
    EXPECT_EQ(gated.blocked(), 1) << "the calls returned while the write was still blocked";
    EXPECT_FALSE(gated.gaveUp());
    {
        const RecordStatus& st = store.status(RecordId::PARAMS);
        EXPECT_TRUE(st.writePending);
        EXPECT_EQ(st.coalescedWrites, 2U) << "v2 replaced by v3, v3 by v3 + learned v4";
        EXPECT_EQ(st.generation, 0U) << "nothing completed yet";
        EXPECT_FALSE(st.dirty);
    }
    EXPECT_FALSE(store.storageFailing());
    EXPECT_EQ(gated.writes("params.bin.tmp"), 1);

    gated.release();
    ASSERT_TRUE(store.waitForWrites(10.0));
    EXPECT_FALSE(gated.gaveUp());
    EXPECT_EQ(gated.writes("params.bin.tmp"), 2) << "v1, then only the newest content";
    EXPECT_EQ(store.status(RecordId::PARAMS).generation, 2U);
    EXPECT_FALSE(store.status(RecordId::PARAMS).writePending);
    PosixFileSystem posix;
    StateStore reader(posix, {.dir = dir.str()});
    ASSERT_TRUE(reader.open());
    ASSERT_TRUE(reader.active().has_value());
    EXPECT_EQ(reader.active()->version, 3U);
    ASSERT_EQ(reader.history().size(), 2U);
    EXPECT_EQ(reader.history()[0].version, 2U);
    ASSERT_TRUE(reader.learned().has_value());
    EXPECT_EQ(reader.learned()->version, 4U);
}

TEST(StateStoreBackground, AFileWrittenWhileBusyIsCoalescedToItsNewestContent) {
    TempDir dir;
    GatedFileSystem gated("params.bin.tmp");  // holds the I/O thread while estimators queue up
    StateStore store(gated, {.dir = dir.str()});
    ASSERT_TRUE(store.open());
    ASSERT_TRUE(store.activate(makeSet(1, 1.0, 10.0), 0.0).has_value());
    ASSERT_TRUE(gated.waitUntilBlocked(10.0));
    for (std::uint8_t k = 1; k <= 5; ++k) {
        ASSERT_TRUE(store.saveEstimators({{"sgd", 2, {k, k, k}}}, k).has_value());
    }
    EXPECT_EQ(store.status(RecordId::ESTIMATORS).coalescedWrites, 4U);
    EXPECT_EQ(gated.writes("estimators.bin.tmp"), 0);
    gated.release();
    ASSERT_TRUE(store.waitForWrites(10.0));
    EXPECT_EQ(gated.writes("estimators.bin.tmp"), 1) << "one write for five hand-overs";
    EXPECT_EQ(store.status(RecordId::ESTIMATORS).generation, 1U);
    PosixFileSystem posix;
    StateStore reader(posix, {.dir = dir.str()});
    ASSERT_TRUE(reader.open());
    ASSERT_EQ(reader.estimators().size(), 1U);
    EXPECT_EQ(reader.estimators()[0].data, (std::vector<std::uint8_t>{5, 5, 5}));
}

TEST(StateStoreBackground, FailuresComeBackAsValuesAndAreRetriedOnTheIoThreadUntilSpaceReturns) {
    TempDir dir;
    FaultyFileSystem faulty;
    StateStore store(faulty, {.dir = dir.str(), .retryInitial_s = 1.0, .retryMax_s = 8.0});
    ASSERT_TRUE(store.open());
    ASSERT_TRUE(store.activate(makeSet(1, 1.0, 0.0), 0.0).has_value());
    ASSERT_TRUE(store.waitForWrites(10.0));
    EXPECT_NE(faulty.lastWriter(), std::this_thread::get_id()) << "written on the I/O thread";

    faulty.failNext(FaultyFileSystem::Op::WRITE, -1, ErrorCode::IO_ERROR,
                    "No space left on device");
    (void)store.activate(makeSet(2, 1.1, 0.0), 100.0);  // handed over; the outcome comes later
    ASSERT_TRUE(store.waitForWrites(10.0));
    EXPECT_TRUE(store.storageFailing());
    const RecordStatus& st = store.status(RecordId::PARAMS);
    EXPECT_TRUE(st.dirty);
    EXPECT_NE(st.lastError.find("No space left on device"), std::string::npos) << st.lastError;
    EXPECT_DOUBLE_EQ(st.nextRetry_s, 101.0) << "backoff from the failed hand-over's time";
    EXPECT_NE(store.summary().find("params.bin not saved (No space left"), std::string::npos)
        << store.summary();
    EXPECT_EQ(store.active()->version, 2U) << "kept in memory";

    // Known to be failing and in backoff: the next change is reported and not handed over.
    const int writesBefore = faulty.writes();
    const auto r = store.activate(makeSet(3, 1.2, 0.0), 100.5);
    ASSERT_FALSE(r.has_value());
    EXPECT_NE(r.error().message.find("storage failing (No space left"), std::string::npos)
        << r.error().message;
    ASSERT_TRUE(store.waitForWrites(10.0));
    EXPECT_EQ(faulty.writes(), writesBefore);

    // service() hands each due retry to the I/O thread; the delay doubles: 1, 2, 4, 8, 8.
    double t = 101.0;
    for (double expectedDelay : {2.0, 4.0, 8.0, 8.0}) {
        EXPECT_FALSE(store.service(t - 0.01)) << "not due yet";
        EXPECT_EQ(faulty.writes(), writesBefore + static_cast<int>(st.failedWrites) - 1);
        EXPECT_FALSE(store.service(t));
        ASSERT_TRUE(store.waitForWrites(10.0));
        EXPECT_DOUBLE_EQ(st.nextRetry_s, t + expectedDelay);
        t += expectedDelay;
    }
    EXPECT_EQ(st.failedWrites, 5U);
    EXPECT_NE(faulty.lastWriter(), std::this_thread::get_id()) << "retries on the I/O thread";

    // Space returns: the next due retry writes the newest state (v3, never handed over before).
    faulty.failNext(FaultyFileSystem::Op::WRITE, 0, ErrorCode::IO_ERROR, "");
    (void)store.service(t);
    ASSERT_TRUE(store.waitForWrites(10.0));
    EXPECT_TRUE(store.service(t));
    EXPECT_FALSE(store.storageFailing());
    EXPECT_EQ(st.failedWrites, 0U);
    EXPECT_TRUE(st.lastError.empty());
    EXPECT_EQ(store.summary(), "state ok");
    PosixFileSystem posix;
    StateStore reader(posix, {.dir = dir.str()});
    EXPECT_TRUE(reader.open());
    EXPECT_EQ(reader.active()->version, 3U);
    EXPECT_EQ(reader.history()[0].version, 2U);
}

TEST(StateStoreBackground, AnUnusableDirectoryIsReportedAtOnceAndRecoveredByARetry) {
    TempDir dir;
    writeAll(dir.path() / "blocker", {1});
    PosixFileSystem posix;
    const std::string state = (dir.path() / "blocker" / "state").string();
    StateStore store(posix, {.dir = state});
    EXPECT_FALSE(store.open());
    EXPECT_TRUE(store.storageFailing());
    // Known before any write completes: the first change already says so (magcald logs it).
    const auto r = store.activate(makeSet(1, 1.0, 0.0), 10.0);
    ASSERT_FALSE(r.has_value());
    EXPECT_NE(r.error().message.find("not persisted yet"), std::string::npos) << r.error().message;
    EXPECT_NE(r.error().message.find("Not a directory"), std::string::npos) << r.error().message;
    ASSERT_TRUE(store.waitForWrites(10.0));
    EXPECT_TRUE(store.status(RecordId::PARAMS).dirty);
    fs::remove(dir.path() / "blocker");
    EXPECT_FALSE(store.service(10.5));  // backoff (1 s) not expired yet
    (void)store.service(11.0);
    ASSERT_TRUE(store.waitForWrites(10.0));
    EXPECT_TRUE(store.service(11.0));
    EXPECT_FALSE(store.storageFailing());
    StateStore after(posix, {.dir = state});
    EXPECT_TRUE(after.open());
    EXPECT_EQ(after.active()->version, 1U);
}

TEST(StateStoreBackground, FlushWaitsUntilEveryHandedOverWriteIsOnDisk) {
    TempDir dir;
    GatedFileSystem gated("estimators.bin.tmp");
    StateStore store(gated, {.dir = dir.str()});
    ASSERT_TRUE(store.open());
    ASSERT_TRUE(store.activate(makeSet(7, 1.0, 0.0), 0.0).has_value());
    ASSERT_TRUE(store.saveEstimators({{"rls", 1, {42}}}, 0.0).has_value());
    ASSERT_TRUE(gated.waitUntilBlocked(10.0));
    std::atomic<bool> returned{false};
    bool flushed = false;
    std::thread shutdown([&] {  // the store's owner, at SIGTERM
        flushed = store.flush(1.0);
        returned = true;
    });
    // The estimators write is held: flush must still be waiting (its bound is 5 s).
    EXPECT_EQ(gated.blocked(), 1);
    EXPECT_FALSE(returned.load()) << "flush returned while a write was still in flight";
    gated.release();
    shutdown.join();
    EXPECT_TRUE(flushed);
    EXPECT_FALSE(gated.gaveUp());
    // Everything is on disk now, before the store is destroyed.
    PosixFileSystem posix;
    StateStore reader(posix, {.dir = dir.str()});
    ASSERT_TRUE(reader.open());
    EXPECT_EQ(reader.active()->version, 7U);
    ASSERT_EQ(reader.estimators().size(), 1U);
    EXPECT_EQ(reader.estimators()[0].data, std::vector<std::uint8_t>{42});
}

TEST(StateStoreBackground, FlushGivesUpAfterItsBoundAndSaysSo) {
    TempDir dir;
    GatedFileSystem gated("params.bin.tmp");
    StateStore store(gated, {.dir = dir.str(), .flushTimeout_s = 0.2});
    ASSERT_TRUE(store.open());
    ASSERT_TRUE(store.activate(makeSet(1, 1.0, 0.0), 0.0).has_value());
    ASSERT_TRUE(gated.waitUntilBlocked(10.0));
    EXPECT_FALSE(store.flush(1.0)) << "a hung write must not hold shutdown beyond the bound";
    EXPECT_EQ(gated.blocked(), 1);
    EXPECT_NE(store.summary().find("writes still in flight after 0.2"), std::string::npos)
        << store.summary();
    gated.release();
    ASSERT_TRUE(store.waitForWrites(10.0));
    EXPECT_EQ(store.summary(), "state ok");
    EXPECT_EQ(store.status(RecordId::PARAMS).generation, 1U);
}

TEST(StateStoreBackground, WritesTheSameBytesAsTheInlineWriter) {
    TempDir dir;
    const fs::path a = dir.path() / "inline";
    const fs::path b = dir.path() / "background";
    PosixFileSystem posix;
    StateStore inlineStore(posix, {.dir = a.string(), .historyLen = 3, .backgroundWrites = false});
    StateStore bgStore(posix, {.dir = b.string(), .historyLen = 3});
    ASSERT_TRUE(inlineStore.open());
    ASSERT_TRUE(bgStore.open());
    std::vector<std::uint8_t> blob(3000);
    std::mt19937_64 rng(7);
    for (auto& x : blob) {
        x = static_cast<std::uint8_t>(rng());
    }
    // Each step on both stores; waiting for the background one keeps the generations equal
    // (a coalesced hand-over would skip a generation).
    const auto both = [&](auto&& step) {
        ASSERT_TRUE(step(inlineStore).has_value());
        ASSERT_TRUE(step(bgStore).has_value());
        ASSERT_TRUE(bgStore.waitForWrites(10.0));
    };
    for (std::uint64_t v = 1; v <= 5; ++v) {
        const double x = static_cast<double>(v);
        both([&](StateStore& s) { return s.activate(makeSet(v, 1.0 + 0.1 * x, 5.0 * x), 1.0); });
    }
    both([&](StateStore& s) { return s.setCandidate(makeSet(6, 0.9, -3.0), 1.0); });
    both([&](StateStore& s) { return s.setLearned(makeSet(7, 0.95, -4.0), 1.0); });
    both([&](StateStore& s) { return s.saveEstimators({{"sgd", 2, blob}, {"rls", 1, {}}}, 1.0); });
    both([&](StateStore& s) { return s.saveEstimators({{"sgd", 2, {1, 2}}}, 1.0); });
    for (std::uint64_t id = 1; id <= 3; ++id) {
        both([&](StateStore& s) {
            return s.recordCommand({id, "activate", true, 0, "ok", id, 1797206400.0}, 1.0);
        });
    }
    for (const char* name : {"params.bin", "estimators.bin", "commands.bin"}) {
        for (const char* suffix : {"", ".prev"}) {
            const std::string file = std::string(name) + suffix;
            const auto x = readAll(a / file);
            ASSERT_GT(x.size(), 36U) << file;
            EXPECT_EQ(x, readAll(b / file)) << file << " differs";
        }
    }
    EXPECT_EQ(inlineStore.status(RecordId::PARAMS).generation,
              bgStore.status(RecordId::PARAMS).generation);
}

}  // namespace
}  // namespace magcal::daemon
