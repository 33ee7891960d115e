// SPDX-License-Identifier: Apache-2.0
#include "app/state_store.hpp"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include <gtest/gtest.h>

#include "app/bytes.hpp"
#include "app/crc32.hpp"

namespace magcal::daemon {
namespace {

namespace fs = std::filesystem;

/// A fresh directory under the build tree per test (removed at the end).
class TempDir {
public:
    TempDir() {
        const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
        m_path = fs::path(MAGCAL_BINARY_DIR) / "test-tmp" / "state_store" /
                 (std::string(info->test_suite_name()) + "." + info->name());
        fs::remove_all(m_path);
        fs::create_directories(m_path);
    }
    ~TempDir() {
        std::error_code ec;
        fs::remove_all(m_path, ec);
    }
    std::string str() const { return m_path.string(); }
    fs::path path() const { return m_path; }

private:
    fs::path m_path;
};

/// Wraps the real file system and injects failures into chosen operations.
class FaultyFileSystem final : public FileSystem {
public:
    enum class Op { WRITE, RENAME, SYNC_DIR, MKDIR };

    void failNext(Op op, int times, ErrorCode code, std::string why) {
        m_op = op;
        m_times = times;
        m_code = code;
        m_why = std::move(why);
    }
    int writes() const { return m_writes; }

    Result<std::vector<std::uint8_t>> readFile(const std::string& path) override {
        return m_real.readFile(path);
    }
    Result<void> writeFileSynced(const std::string& path,
                                 std::span<const std::uint8_t> bytes) override {
        ++m_writes;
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
        if (op != m_op || m_times == 0) {
            return std::nullopt;
        }
        if (m_times > 0) {
            --m_times;
        }
        return fail(m_code, m_why + ": " + path);
    }

    PosixFileSystem m_real;
    Op m_op{Op::WRITE};
    int m_times{0};  // -1: forever
    ErrorCode m_code{ErrorCode::IO_ERROR};
    std::string m_why;
    int m_writes{0};
};

StoredParameterSet makeSet(std::uint64_t version, double gain, double offset_nT) {
    StoredParameterSet s;
    s.version = version;
    s.sensorId = 7;
    s.model = "diag";
    s.matrix = {gain, 0, 0, 0, gain * 0.9, 0, 0, 0, gain * 1.1};
    s.offset_S_nT = {offset_nT, -offset_nT, 0.5 * offset_nT};
    s.hk = {HkTerm{1, {1.5, -2.5, 3.25}}};
    s.sigma = {0.01, 0.02, 0.03, 1.0, 2.0, 3.0};
    s.origin = ParamOrigin::LEARNED;
    s.reason = "validation improved by 12%";
    s.activated_unix_s = 1797206400.25;
    s.validationRms_nT = std::nan("");  // NaN must survive bit-exactly (compared via bits)
    return s;
}

bool sameSet(const StoredParameterSet& a, const StoredParameterSet& b) {
    // NaN != NaN, so compare the validation RMS by its bits and the rest with ==.
    StoredParameterSet a2 = a;
    StoredParameterSet b2 = b;
    const bool rmsSame = std::bit_cast<std::uint64_t>(a.validationRms_nT) ==
                         std::bit_cast<std::uint64_t>(b.validationRms_nT);
    a2.validationRms_nT = b2.validationRms_nT = 0;
    return rmsSame && a2 == b2;
}

std::vector<std::uint8_t> readAll(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void writeAll(const fs::path& p, const std::vector<std::uint8_t>& bytes) {
    std::ofstream out(p, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(bytes.data()),
              static_cast<std::streamsize>(bytes.size()));
}

/// Write two generations of params so that params.bin and params.bin.prev both exist.
void writeTwoGenerations(const std::string& dir) {
    PosixFileSystem posix;
    StateStore store(posix, {.dir = dir});
    store.open();
    ASSERT_TRUE(store.activate(makeSet(1, 1.0, 100.0), 0.0).has_value());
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
    EXPECT_GT(again.status(RecordId::PARAMS).generation, 5U);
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
        ASSERT_TRUE(store.saveEstimators({{"sgd", 1, {4, 5, 6}}}, 0).has_value());
        ASSERT_TRUE(store.recordCommand({1, "save", true, 0, "", 0, 0}, 0).has_value());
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

TEST(StateStore, RealFailureParentIsAFileIsReportedAndTheStoreKeepsWorking) {
    // Root ignores permission bits, so make an honestly unwritable directory: its parent is a
    // regular file (mkdir gives ENOTDIR).
    TempDir dir;
    writeAll(dir.path() / "blocker", {1});
    PosixFileSystem posix;
    StateStore store(posix, {.dir = (dir.path() / "blocker" / "state").string()});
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
    StateStore store(faulty, {.dir = dir.str(), .retryInitial_s = 1.0, .retryMax_s = 8.0});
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
    StateStore store(faulty, {.dir = dir.str(), .retryInitial_s = 60.0});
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

TEST(StateStoreFormat2, ReadsAFormatOneFileMovesItsCandidateToLearnedAndRewritesAsTwo) {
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
    EXPECT_EQ(version, 2U);
    EXPECT_EQ(gen, 5U);
    StateStore again(posix, {.dir = dir.str()});
    ASSERT_TRUE(again.open());
    EXPECT_EQ(again.learned()->version, 4U);
    EXPECT_EQ(again.active()->version, 3U);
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
