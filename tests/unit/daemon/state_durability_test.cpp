// SPDX-License-Identifier: Apache-2.0
// The state store's durability contract as the controller relies on it: a ticket is durable
// only once its write is on disk, a write killed between its two renames is recovered (not a
// fallback), and restored sets are checked as strictly as a command's.
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <filesystem>
#include <fstream>
#include <limits>
#include <mutex>
#include <ostream>

#include <gtest/gtest.h>

#include "app/state_store.hpp"
#include "state_fixtures.hpp"
#include "temp_dir.hpp"

namespace magcal::daemon {
namespace {

namespace fs = std::filesystem;

struct TempDir : magcal::test::TempDir {  // tests/support
    TempDir() : magcal::test::TempDir("state_durability") {}
};

/// The real file system with two seams: a gate that holds writes of one file until released,
/// and a "kill" that stops every operation after a chosen rename (the process died there).
class SeamFileSystem final : public FileSystem {
public:
    void holdWritesOf(std::string name) {
        const std::lock_guard lock(m_mutex);
        m_gated = std::move(name);
        m_open = false;
    }
    void release() {
        {
            const std::lock_guard lock(m_mutex);
            m_open = true;
        }
        m_cv.notify_all();
    }
    bool waitUntilHeld(double timeout_s) {
        std::unique_lock lock(m_mutex);
        return m_cv.wait_for(lock, std::chrono::duration<double>(timeout_s),
                             [&] { return m_held > 0; });
    }
    /// Fail (as a dead process would never do it) every rename whose target ends with `name`.
    void dieBeforeRenameTo(std::string name) {
        const std::lock_guard lock(m_mutex);
        m_dieAt = std::move(name);
    }

    Result<std::vector<std::uint8_t>> readFile(const std::string& path) override {
        return m_real.readFile(path);
    }
    Result<void> writeFileSynced(const std::string& path,
                                 std::span<const std::uint8_t> bytes) override {
        {
            std::unique_lock lock(m_mutex);
            if (!m_gated.empty() && fs::path(path).filename() == m_gated && !m_open) {
                ++m_held;
                m_cv.notify_all();
                m_cv.wait_for(lock, std::chrono::seconds(10), [&] { return m_open; });
                --m_held;
            }
        }
        return m_real.writeFileSynced(path, bytes);
    }
    Result<void> rename(const std::string& from, const std::string& to) override {
        {
            const std::lock_guard lock(m_mutex);
            if (!m_dieAt.empty() && fs::path(to).filename() == m_dieAt) {
                return fail(ErrorCode::IO_ERROR, "killed before rename to " + to);
            }
        }
        return m_real.rename(from, to);
    }
    Result<void> syncDir(const std::string& dir) override { return m_real.syncDir(dir); }
    Result<void> makeDirs(const std::string& dir) override { return m_real.makeDirs(dir); }
    Result<void> remove(const std::string& path) override { return m_real.remove(path); }

private:
    PosixFileSystem m_real;
    std::mutex m_mutex;
    std::condition_variable m_cv;
    std::string m_gated;
    bool m_open{true};
    int m_held{0};
    std::string m_dieAt;
};

CommandRecord command(std::uint64_t id, std::uint64_t paramVersion) {
    CommandRecord c;
    c.commandId = id;
    c.kind = "load";
    c.accepted = true;
    c.paramVersion = paramVersion;
    return c;
}

StoredParameterSet goodSet(std::uint64_t version, double gain = 1.0) {
    return test::storedSet(version, gain);
}

TEST(StateDurability, ATicketIsDurableOnlyAfterItsWriteIsOnDisk) {
    TempDir dir;
    SeamFileSystem seam;
    StateStore store(seam, {.dir = dir.str()});
    ASSERT_TRUE(store.open());
    EXPECT_TRUE(store.durable(store.ticket()));  // nothing changed yet
    seam.holdWritesOf("params.bin.tmp");
    ASSERT_TRUE(store.activate(goodSet(3), 0.0).has_value());
    ASSERT_TRUE(store.recordCommand(command(11, 3), 0.0).has_value());
    const auto t = store.ticket();
    ASSERT_TRUE(seam.waitUntilHeld(10.0)) << "the I/O thread never started the write";
    EXPECT_FALSE(store.durable(t)) << "durable while params.bin is still being written";
    seam.release();
    ASSERT_TRUE(store.waitForWrites(10.0));
    EXPECT_TRUE(store.durable(t));
    // What the ticket promised is what a restart reads.
    PosixFileSystem posix;
    StateStore after(posix, {.dir = dir.str()});
    ASSERT_TRUE(after.open());
    ASSERT_TRUE(after.active().has_value());
    EXPECT_EQ(after.active()->version, 3U);
    ASSERT_NE(after.findCommand(11), nullptr);
}

TEST(StateDurability, AFailedWriteNeverMakesItsTicketDurable) {
    TempDir dir;
    SeamFileSystem seam;
    StateStore store(seam, {.dir = dir.str()});
    ASSERT_TRUE(store.open());
    seam.dieBeforeRenameTo("params.bin");
    (void)store.activate(goodSet(4), 0.0);
    const auto t = store.ticket();
    ASSERT_TRUE(store.waitForWrites(10.0));
    EXPECT_FALSE(store.durable(t));
    EXPECT_TRUE(store.storageFailing());
}

TEST(StateDurability, AWriteKilledBetweenItsTwoRenamesIsRecoveredNotAFallback) {
    TempDir dir;
    {
        SeamFileSystem seam;
        StateStore store(seam, {.dir = dir.str()});
        ASSERT_TRUE(store.open());
        ASSERT_TRUE(store.activate(goodSet(1), 0.0).has_value());
        ASSERT_TRUE(store.waitForWrites(10.0));
        // The next write renames params.bin to .prev, then "dies" before .tmp → params.bin.
        seam.dieBeforeRenameTo("params.bin");
        (void)store.activate(goodSet(2, 1.1), 0.0);
        ASSERT_TRUE(store.waitForWrites(10.0));
    }
    ASSERT_FALSE(fs::exists(dir.path() / "params.bin"));
    ASSERT_TRUE(fs::exists(dir.path() / "params.bin.tmp"));
    ASSERT_TRUE(fs::exists(dir.path() / "params.bin.prev"));
    PosixFileSystem posix;
    StateStore store(posix, {.dir = dir.str()});
    EXPECT_TRUE(store.open()) << store.summary();
    EXPECT_EQ(store.status(RecordId::PARAMS).outcome, LoadOutcome::PRIMARY);
    EXPECT_FALSE(store.corruptionDetected());
    EXPECT_EQ(store.summary(), "state ok");
    ASSERT_TRUE(store.active().has_value());
    EXPECT_EQ(store.active()->version, 2U);  // the newest write, not the .prev one
    EXPECT_TRUE(fs::exists(dir.path() / "params.bin"));
    EXPECT_FALSE(fs::exists(dir.path() / "params.bin.tmp"));
    // The recovered file is a good primary: the next write rotates it to .prev.
    ASSERT_TRUE(store.activate(goodSet(5), 0.0).has_value());
    ASSERT_TRUE(store.waitForWrites(10.0));
    StateStore again(posix, {.dir = dir.str()});
    ASSERT_TRUE(again.open());
    EXPECT_EQ(again.active()->version, 5U);
}

TEST(StateDurability, NoTempFileSurvivesAStart) {
    TempDir dir;
    for (const char* name : {"params.bin.tmp", "estimators.bin.tmp", "commands.bin.tmp"}) {
        std::ofstream(dir.path() / name) << "torn";
    }
    PosixFileSystem posix;
    StateStore store(posix, {.dir = dir.str()});
    store.open();
    for (const char* name : {"params.bin.tmp", "estimators.bin.tmp", "commands.bin.tmp"}) {
        EXPECT_FALSE(fs::exists(dir.path() / name)) << name;
    }
}

// --- restored sets are validated

struct BadSet {
    const char* name;
    void (*spoil)(StoredParameterSet&);
    const char* expect;  ///< in the refusal
};

const BadSet BAD_SETS[] = {
    {"NaN", [](StoredParameterSet& s) { s.matrix[4] = std::nan(""); }, "M22"},
    {"Inf", [](StoredParameterSet& s) { s.offset_S_nT[1] = INFINITY; }, "o_y"},
    {"huge", [](StoredParameterSet& s) { s.matrix[0] = 1e300; }, "M11"},
    {"singular", [](StoredParameterSet& s) { s.matrix = {1, 0, 0, 0, 1, 0, 0, 0, 0}; }, "singular"},
    {"wrapping_version",
     [](StoredParameterSet& s) { s.version = std::numeric_limits<std::uint64_t>::max(); }, "wrap"},
    {"version_zero", [](StoredParameterSet& s) { s.version = 0; }, "version 0"},
    {"foreign_sensor", [](StoredParameterSet& s) { s.sensorId = 99; }, "sensor_id 99"},
    {"escape_in_model", [](StoredParameterSet& s) { s.model = "sym\x1b[2J"; }, "\\x1b"},
    {"nan_hk",
     [](StoredParameterSet& s) {
         s.hk = {HkTerm{1, {0, std::nan(""), 0}}};
     },
     "hk"},
};

void PrintTo(const BadSet& b, std::ostream* os) {
    *os << b.name;
}

class RestoredSetValidation : public ::testing::TestWithParam<BadSet> {};

TEST_P(RestoredSetValidation, ABadActiveSetFallsBackLoudlyToThePreviousOne) {
    TempDir dir;
    PosixFileSystem posix;
    {
        StateStore store(posix, {.dir = dir.str()});
        ASSERT_TRUE(store.open());
        ASSERT_TRUE(store.activate(goodSet(4), 0.0).has_value());
        StoredParameterSet bad = goodSet(5, 1.2);
        GetParam().spoil(bad);
        ASSERT_TRUE(store.activate(bad, 0.0).has_value());  // the CRC is right, the set is not
        ASSERT_TRUE(store.waitForWrites(10.0));
    }
    StateStore store(posix, {.dir = dir.str(), .sensorId = 7});
    EXPECT_FALSE(store.open());
    ASSERT_TRUE(store.active().has_value());
    EXPECT_EQ(store.active()->version, 4U);
    EXPECT_TRUE(store.corruptionDetected());
    ASSERT_EQ(store.refusedSets().size(), 1U);
    EXPECT_NE(store.refusedSets()[0].find(GetParam().expect), std::string::npos)
        << store.refusedSets()[0];
    EXPECT_NE(store.summary().find("previous v4 is active"), std::string::npos) << store.summary();
    EXPECT_EQ(store.summary().find('\x1b'), std::string::npos) << "a raw ESC in the summary";
    // v5's number stays taken (a wrapping or zero version is no number to keep).
    const std::string name = GetParam().name;
    const bool noNumber = name == "wrapping_version" || name == "version_zero";
    EXPECT_EQ(store.refusedMaxVersion(), noNumber ? 0U : 5U);
}

TEST_P(RestoredSetValidation, ABadLearnedSetIsDroppedAndWithoutHistoryTheFactorySetIsUsed) {
    TempDir dir;
    PosixFileSystem posix;
    {
        StateStore store(posix, {.dir = dir.str()});
        ASSERT_TRUE(store.open());
        StoredParameterSet bad = goodSet(6);
        GetParam().spoil(bad);
        ASSERT_TRUE(store.activate(bad, 0.0).has_value());
        ASSERT_TRUE(store.setLearned(bad, 0.0).has_value());
        ASSERT_TRUE(store.waitForWrites(10.0));
    }
    StateStore store(posix, {.dir = dir.str(), .sensorId = 7});
    EXPECT_FALSE(store.open());
    EXPECT_FALSE(store.active().has_value());  // the caller's factory set
    EXPECT_FALSE(store.learned().has_value());
    EXPECT_EQ(store.refusedSets().size(), 2U);
    EXPECT_NE(store.summary().find("factory set is active"), std::string::npos) << store.summary();
}

INSTANTIATE_TEST_SUITE_P(Faults, RestoredSetValidation, ::testing::ValuesIn(BAD_SETS),
                         [](const auto& tp) { return std::string(tp.param.name); });

TEST(RestoredSetValidation, GoodSetsOfEveryModelPass) {
    for (const char* model : {"bias", "diag", "sym", "sym+hk"}) {
        StoredParameterSet s = goodSet(2);
        s.model = model;
        EXPECT_TRUE(validateStoredSet(s, 7U).has_value()) << model;
    }
}

TEST(RestoredSetValidation, ACommandWithAWrappingVersionIsForgotten) {
    TempDir dir;
    PosixFileSystem posix;
    {
        StateStore store(posix, {.dir = dir.str()});
        ASSERT_TRUE(store.open());
        ASSERT_TRUE(store.recordCommand(command(1, 3), 0.0).has_value());
        ASSERT_TRUE(store.recordCommand(command(2, ~std::uint64_t{0}), 0.0).has_value());
        ASSERT_TRUE(store.waitForWrites(10.0));
    }
    StateStore store(posix, {.dir = dir.str()});
    EXPECT_FALSE(store.open());
    ASSERT_EQ(store.commands().size(), 1U);
    EXPECT_EQ(store.commands().front().commandId, 1U);
}

}  // namespace
}  // namespace magcal::daemon
