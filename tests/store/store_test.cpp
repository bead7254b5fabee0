#include "framescope/store/store.h"

#include <gtest/gtest.h>
#include <poll.h>
#include <sqlite3.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <filesystem>
#include <fstream>
#include <random>
#include <set>

#include "../support/labelled_store.h"
#include "../support/sqlite_query.h"
#include "../support/temp_dir.h"

namespace framescope::store {
namespace {

using framescope::testing::QueryText;
using framescope::testing::TempDir;

namespace fs = std::filesystem;

using framescope::testing::FakeJpeg;

config::StoreConfig Config(const std::string& dir, std::int64_t quota = 1 << 30) {
  config::StoreConfig c;
  c.dir = dir;
  c.quota_bytes = quota;
  return c;
}

std::vector<std::uint8_t> ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

// The frames table's state column as the enum the code uses; the names
// are the ones its CHECK constraint allows.
TEST(FrameState, NamesRoundTripAsTheDatabaseSpellsThem) {
  for (FrameState st :
       {FrameState::kPending, FrameState::kUploading, FrameState::kLabeled, FrameState::kFailed})
    EXPECT_EQ(ParseFrameState(FrameStateName(st)), st) << FrameStateName(st);
  EXPECT_STREQ(FrameStateName(FrameState::kLabeled), "labeled");
  EXPECT_FALSE(ParseFrameState("labelled").has_value());
  EXPECT_FALSE(ParseFrameState("").has_value());
}

TEST(Store, RecordsASelectedFrameDurablyWithItsScores) {
  TempDir dir;
  auto store = Store::Open(Config(dir.path()));
  ASSERT_TRUE(store.ok()) << store.status().message();
  FrameRecord r{3, 42, 1700000000123, -1.5, 300.25, 0.7, 0.02, 1.0};
  auto jpeg = FakeJpeg(1000, 7);
  auto id = (*store)->AddSelected(r, jpeg);
  ASSERT_TRUE(id.ok()) << id.status().message();
  auto rows = (*store)->List();
  ASSERT_TRUE(rows.ok());
  ASSERT_EQ(rows->size(), 1u);
  const StoredFrame& f = (*rows)[0];
  EXPECT_EQ(f.state, FrameState::kPending);
  EXPECT_EQ(f.jpeg_path, "spool/1700000000123-3-42.jpg");
  EXPECT_EQ(f.jpeg_bytes, 1000);
  EXPECT_EQ(f.record.seq, 42u);
  EXPECT_DOUBLE_EQ(f.record.value, -1.5);
  EXPECT_DOUBLE_EQ(f.record.tntk, 300.25);
  EXPECT_EQ(ReadFile(dir.path() + "/" + f.jpeg_path), jpeg);
  EXPECT_EQ((*store)->spool_bytes(), 1000u);
  EXPECT_EQ(QueryText(dir.path() + "/framescope.db", "PRAGMA journal_mode"), "wal");
  EXPECT_EQ(QueryText(dir.path() + "/framescope.db", "PRAGMA user_version"),
            std::to_string(Store::kSchemaVersion));
}

TEST(Store, ReopenKeepsRowsAndSpoolBytesAndNeverOverwritesAFile) {
  TempDir dir;
  {
    auto store = Store::Open(Config(dir.path()));
    ASSERT_TRUE(store.ok());
    FrameRecord r{0, 1, 1000, 0, 0, 0, 0, 1};
    ASSERT_TRUE((*store)->AddSelected(r, FakeJpeg(100, 1)).ok());
    ASSERT_TRUE((*store)->AddSelected(r, FakeJpeg(200, 2)).ok());  // same name: gets a suffix
  }
  auto store = Store::Open(Config(dir.path()));
  ASSERT_TRUE(store.ok());
  EXPECT_EQ((*store)->spool_bytes(), 300u);
  auto rows = (*store)->List();
  ASSERT_EQ(rows->size(), 2u);
  EXPECT_NE((*rows)[0].jpeg_path, (*rows)[1].jpeg_path);
  EXPECT_EQ(ReadFile(dir.path() + "/" + (*rows)[0].jpeg_path), FakeJpeg(100, 1));
  EXPECT_EQ((*store)->reconcile_report().notes.size(), 0u);
}

TEST(Store, ReconcileRepairsAndReportsNeverSilentlyDrops) {
  TempDir dir;
  {
    auto store = Store::Open(Config(dir.path()));
    FrameRecord r{0, 1, 1000, 0, 0, 0, 0, 1};
    ASSERT_TRUE((*store)->AddSelected(r, FakeJpeg(100, 1)).ok());
    r.seq = 2;
    ASSERT_TRUE((*store)->AddSelected(r, FakeJpeg(100, 2)).ok());
  }
  fs::remove(dir.path() + "/spool/1000-0-1.jpg");  // a row without its file
  auto orphan = FakeJpeg(300, 3);                  // a complete file without its row
  std::ofstream(dir.path() + "/spool/2000-1-7.jpg", std::ios::binary)
      .write(reinterpret_cast<const char*>(orphan.data()), 300);
  std::ofstream(dir.path() + "/spool/3000-1-8.jpg") << "\xFF\xD8 truncated";  // incomplete
  std::ofstream(dir.path() + "/spool/.4000-1-9.jpg.tmp") << "never renamed";

  auto store = Store::Open(Config(dir.path()));
  ASSERT_TRUE(store.ok()) << store.status().message();
  const ReconcileReport& rep = (*store)->reconcile_report();
  EXPECT_EQ(rep.rows_without_file, 1u);
  EXPECT_EQ(rep.files_adopted, 1u);
  EXPECT_EQ(rep.files_quarantined, 1u);
  EXPECT_EQ(rep.temp_files_removed, 1u);
  EXPECT_EQ(rep.notes.size(), 3u);
  auto rows = (*store)->List();
  ASSERT_EQ(rows->size(), 3u);
  EXPECT_EQ((*rows)[0].state, FrameState::kFailed);  // kept, with the reason
  EXPECT_EQ((*rows)[1].state, FrameState::kPending);
  EXPECT_EQ((*rows)[2].state, FrameState::kPending);
  EXPECT_EQ((*rows)[2].jpeg_path, "spool/2000-1-7.jpg");
  EXPECT_EQ((*rows)[2].record.seq, 7u);
  EXPECT_TRUE(fs::exists(dir.path() + "/quarantine/3000-1-8.jpg"));
  EXPECT_FALSE(fs::exists(dir.path() + "/spool/.4000-1-9.jpg.tmp"));
  EXPECT_EQ((*store)->spool_bytes(), 400u);
  // A second start finds nothing new to repair.
  store->reset();
  auto again = Store::Open(Config(dir.path()));
  EXPECT_EQ((*again)->reconcile_report().notes.size(), 0u);
}

TEST(Store, QuotaPausesInsteadOfWriting) {
  TempDir dir;
  auto store = Store::Open(Config(dir.path(), 1 << 20));
  FrameRecord r;
  auto big = FakeJpeg(700 << 10, 1);
  ASSERT_TRUE((*store)->AddSelected(r, big).ok());
  r.seq = 1;
  auto full = (*store)->AddSelected(r, big);
  ASSERT_FALSE(full.ok());
  EXPECT_EQ(full.status().code(), Code::kUnavailable);
  EXPECT_NE(full.status().message().find("store.quota_bytes = 1048576 reached"), std::string::npos);
  EXPECT_EQ((*store)->List()->size(), 1u);
  EXPECT_EQ(std::distance(fs::directory_iterator(dir.path() + "/spool"), {}), 1);
}

TEST(Store, QuotaPausesInsteadOfWritingAndSaysWhy) {
  TempDir dir;
  auto store = Store::Open(Config(dir.path(), 1 << 20));
  ASSERT_TRUE(store.ok());
  EXPECT_EQ((*store)->last_refusal(), framescope::store::Refusal::kNone);
  FrameRecord r;
  ASSERT_TRUE((*store)->AddSelected(r, FakeJpeg(1100 << 10, 1)).status().code() ==
              Code::kUnavailable);
  EXPECT_EQ((*store)->last_refusal(), framescope::store::Refusal::kQuota);
}

// The disk reserve (docs/store-schema.md, "A full disk"): held at open, at
// the configured size; a leftover of an interrupted creation goes; 0 gives
// it back; released on request, and no frame is stored while it is not held.
TEST(Store, TheDiskReserveIsHeldAtOpenAndGivenBack) {
  TempDir dir;
  auto c = Config(dir.path());
  c.reserve_bytes = 3 << 20;
  fs::create_directories(dir.path());
  std::ofstream(dir.path() + "/.reserve.tmp") << "half made";
  {
    auto store = Store::Open(c);
    ASSERT_TRUE(store.ok()) << store.status().message();
    EXPECT_TRUE((*store)->reserve_held());
    EXPECT_EQ(fs::file_size(dir.path() + "/reserve"), 3u << 20);
    EXPECT_FALSE(fs::exists(dir.path() + "/.reserve.tmp"));
    EXPECT_TRUE((*store)->ReleaseReserve());
    EXPECT_FALSE(fs::exists(dir.path() + "/reserve"));
    EXPECT_FALSE((*store)->ReleaseReserve()) << "nothing left to release";
    // Without the reserve no frame is stored: its room is the database's.
    FrameRecord r;
    auto refused = (*store)->AddSelected(r, FakeJpeg(1000, 1));
    ASSERT_EQ(refused.status().code(), Code::kUnavailable);
    EXPECT_EQ((*store)->last_refusal(), framescope::store::Refusal::kDiskFull);
    EXPECT_NE(refused.status().message().find("store.reserve_bytes = 3145728) is not held"),
              std::string::npos)
        << refused.status().message();
    EXPECT_TRUE((*store)->HoldReserve());
    ASSERT_TRUE((*store)->AddSelected(r, FakeJpeg(1000, 1)).ok());
    EXPECT_EQ((*store)->last_refusal(), framescope::store::Refusal::kNone);
    (*store)->set_reserve_bytes(1 << 20);  // a reload: made again at the new size
    EXPECT_TRUE((*store)->HoldReserve());
    EXPECT_EQ(fs::file_size(dir.path() + "/reserve"), 1u << 20);
  }
  c.reserve_bytes = 0;
  auto store = Store::Open(c);
  ASSERT_TRUE(store.ok());
  EXPECT_FALSE((*store)->reserve_held());
  EXPECT_FALSE(fs::exists(dir.path() + "/reserve"));
}

TEST(Store, AFileThatIsNotADatabaseIsAClearError) {
  TempDir dir;
  std::ofstream(dir.path() + "/framescope.db")
      << "this is not a database, just some text that is long enough";
  auto store = Store::Open(Config(dir.path()));
  ASSERT_FALSE(store.ok());
  EXPECT_EQ(store.status().code(), Code::kCorrupt);
  EXPECT_NE(store.status().message().find("is not a SQLite database"), std::string::npos)
      << store.status().message();
}

// One process owns a store: a second daemon on the same store.dir would
// requeue the first one's uploads and send them twice (issue 21). The
// second open is refused, naming the directory and the owner; once the
// first closes, the store opens again.
TEST(Store, ASecondOpenOfTheSameDirectoryIsRefusedWhileTheFirstLives) {
  TempDir dir;
  auto first = Store::Open(Config(dir.path()));
  ASSERT_TRUE(first.ok()) << first.status().message();
  auto second = Store::Open(Config(dir.path()));
  ASSERT_FALSE(second.ok());
  EXPECT_EQ(second.status().message(),
            "store.dir = \"" + dir.path() + "\": in use by another process (pid " +
                std::to_string(::getpid()) + "); one framescoped per store.dir");
  // Another process too (flock is per open file, not per process).
  pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) ::_exit(Store::Open(Config(dir.path())).ok() ? 1 : 0);
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "the child opened a locked store";
  first->reset();
  auto again = Store::Open(Config(dir.path()));
  EXPECT_TRUE(again.ok()) << again.status().message();
}

// A database emptied or replaced under a spool that still holds frames:
// migrating it afresh would re-adopt every JPEG as pending and upload
// labelled frames again (issue 21). The start is refused, naming the
// database and the spool, and nothing is touched.
TEST(Store, AnEmptyOrForeignDatabaseOverAFullSpoolIsRefused) {
  TempDir dir;
  {
    auto store = Store::Open(Config(dir.path()));
    ASSERT_TRUE(store.ok());
    FrameRecord r{1, 1, 1000, -1, 1, 1, 0, 1};
    ASSERT_TRUE((*store)->AddSelected(r, FakeJpeg(500, 1)).ok());
  }
  const std::string db = dir.path() + "/framescope.db";
  fs::remove(db + "-wal");
  fs::remove(db + "-shm");
  std::ofstream(db, std::ios::trunc).close();  // 0 bytes
  auto empty = Store::Open(Config(dir.path()));
  ASSERT_FALSE(empty.ok());
  EXPECT_EQ(empty.status().code(), Code::kCorrupt);
  EXPECT_NE(empty.status().message().find("'" + db + "' is empty but " + dir.path() +
                                          "/spool holds 1 JPEG(s)"),
            std::string::npos)
      << empty.status().message();
  EXPECT_EQ(fs::file_size(db), 0u) << "nothing migrated";
  EXPECT_TRUE(fs::exists(dir.path() + "/spool/1000-1-1.jpg"));

  fs::remove(db);
  sqlite3* other = nullptr;
  ASSERT_EQ(sqlite3_open(db.c_str(), &other), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(other, "CREATE TABLE notes (t TEXT)", nullptr, nullptr, nullptr),
            SQLITE_OK);
  sqlite3_close(other);
  auto foreign = Store::Open(Config(dir.path()));
  ASSERT_FALSE(foreign.ok());
  EXPECT_NE(foreign.status().message().find("is a SQLite database but not framescoped's"),
            std::string::npos)
      << foreign.status().message();

  // A new store (no spool yet, or an empty one) still starts.
  TempDir fresh;
  EXPECT_TRUE(Store::Open(Config(fresh.path())).ok());
}

TEST(Store, AnUnusableDirectoryIsAClearError) {
  TempDir dir;
  std::ofstream(dir.path() + "/file") << "x";
  auto store = Store::Open(Config(dir.path() + "/file/store"));
  ASSERT_FALSE(store.ok());
  EXPECT_EQ(store.status().message(), "store.dir = \"" + dir.path() +
                                          "/file/store\": cannot create directory '" + dir.path() +
                                          "/file/store': Not a directory");
}

TEST(Store, ReferenceRoundTrips) {
  TempDir dir;
  std::vector<double> rows = {1, 2, 3, 4, 5, 6};
  {
    auto store = Store::Open(Config(dir.path()));
    ASSERT_TRUE((*store)->SaveReference(3, rows).ok());
  }
  auto store = Store::Open(Config(dir.path()));
  std::vector<double> back;
  ASSERT_TRUE((*store)->LoadReference(3, back).ok());
  EXPECT_EQ(back, rows);
  ASSERT_TRUE((*store)->LoadReference(4, back).ok());
  EXPECT_TRUE(back.empty()) << "saved for another feature width: not used";
  std::size_t dim = 0;
  ASSERT_TRUE(framescope::store::ReadSavedReference(dir.path(), dim, back).ok());
  EXPECT_EQ(dim, 3u);
  EXPECT_EQ(back, rows);
  // A damaged row is kCorrupt, also where rows x width x 8 bytes would wrap
  // to the blob's size (2^61 + 1 rows of width 1: 8 bytes mod 2^64).
  for (const char* damage : {"UPDATE reference SET rows = 3",
                             "UPDATE reference SET rows = 2305843009213693953, dim = 1, "
                             "data = x'0000000000000000'"}) {
    ASSERT_TRUE(framescope::testing::ExecSql(dir.path() + "/framescope.db", damage));
    auto read = framescope::store::ReadSavedReference(dir.path(), dim, back);
    EXPECT_EQ(read.code(), Code::kCorrupt) << damage;
    EXPECT_NE(read.message().find("the saved FL-MMD reference has the wrong size ("),
              std::string::npos)
        << read.message();
  }
  EXPECT_EQ((*store)->LoadReference(3, back).code(), Code::kCorrupt);
}

// The kernel statistics row (schema version 6): none on a new store, what
// was saved last after a reopen, and a row whose blobs do not match its
// width is kCorrupt, not a crash or a short read.
TEST(Store, KernelStatisticsRoundTripAndABadRowIsCorrupt) {
  TempDir dir;
  {
    auto store = Store::Open(Config(dir.path()));
    ASSERT_TRUE(store.ok());
    EXPECT_EQ((*store)->LoadStatistics().status().code(), Code::kNotFound);
    SavedStatistics s{"pooled model=a width=3", 1700000000000, 40, {1, 2, 3}, {0.5, 0.25, 0.125}};
    ASSERT_TRUE((*store)->SaveStatistics(s).ok());
    s.frames = 300;
    s.mean = {4, 5, 6};
    ASSERT_TRUE((*store)->SaveStatistics(s).ok());  // replaces the row
    EXPECT_EQ((*store)->SaveStatistics(SavedStatistics{"x", 0, 1, {1}, {}}).code(),
              Code::kInvalidArgument);
  }
  {
    auto store = Store::Open(Config(dir.path()));
    auto back = (*store)->LoadStatistics();
    ASSERT_TRUE(back.ok()) << back.status().message();
    EXPECT_EQ(back->feature, "pooled model=a width=3");
    EXPECT_EQ(back->saved_at_ms, 1700000000000);
    EXPECT_EQ(back->frames, 300u);
    EXPECT_EQ(back->mean, (std::vector<double>{4, 5, 6}));
    EXPECT_EQ(back->var, (std::vector<double>{0.5, 0.25, 0.125}));
  }
  ASSERT_TRUE(framescope::testing::ExecSql(dir.path() + "/framescope.db",
                                           "UPDATE kernel_statistics SET dim = 4"));
  auto store = Store::Open(Config(dir.path()));
  auto bad = (*store)->LoadStatistics();
  EXPECT_EQ(bad.status().code(), Code::kCorrupt);
  EXPECT_NE(bad.status().message().find("width 4, 24 and 24 bytes"), std::string::npos)
      << bad.status().message();
  // A width whose byte count would wrap to the empty blobs' 0.
  ASSERT_TRUE(framescope::testing::ExecSql(
      dir.path() + "/framescope.db",
      "UPDATE kernel_statistics SET dim = 2305843009213693952, mean = x'', var = x''"));
  EXPECT_EQ((*store)->LoadStatistics().status().code(), Code::kCorrupt);
}

// kill -9 at random moments while frames are being stored: afterwards every
// row has its complete file, every file has its row (after reconciliation),
// and the database passes integrity_check. 20 kills.
TEST(StoreCrash, KillNineNeverLosesOrCorrupts) {
  TempDir dir;
  std::mt19937 rng(12345);
  std::uint64_t total_rows = 0;
  for (int round = 0; round < 20; ++round) {
    // The kill lands 0-40 ms after the writer's first durable frame, so it
    // finds frames being stored however slow the machine (a fixed delay
    // from the fork once met a busy machine still opening the store).
    int stored[2];
    ASSERT_EQ(::pipe(stored), 0);
    pid_t child = ::fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
      ::close(stored[0]);
      auto store = Store::Open(Config(dir.path()));
      if (!store.ok()) ::_exit(3);
      for (std::uint64_t seq = 0;; ++seq) {
        FrameRecord r{static_cast<std::uint64_t>(round), seq, 1000 + round, -1, 1, 1, 0, 1};
        if (!(*store)
                 ->AddSelected(r, FakeJpeg(2000 + seq % 500, static_cast<std::uint8_t>(seq)))
                 .ok())
          ::_exit(4);
        if (seq == 0) (void)!::write(stored[1], "s", 1);
      }
    }
    ::close(stored[1]);
    pollfd first{stored[0], POLLIN, 0};
    ASSERT_EQ(::poll(&first, 1, 120000), 1) << "round " << round << ": no frame stored in 120 s";
    ::close(stored[0]);
    ::usleep(std::uniform_int_distribution<int>(0, 40000)(rng));
    ::kill(child, SIGKILL);
    int status = 0;
    ::waitpid(child, &status, 0);
    ASSERT_TRUE(WIFSIGNALED(status)) << "the writer exited by itself: " << WEXITSTATUS(status);

    auto store = Store::Open(Config(dir.path()));
    ASSERT_TRUE(store.ok()) << store.status().message();
    EXPECT_EQ((*store)->reconcile_report().rows_without_file, 0u) << "round " << round;
    EXPECT_EQ((*store)->reconcile_report().files_quarantined, 0u) << "round " << round;
    auto rows = (*store)->List();
    ASSERT_TRUE(rows.ok());
    std::set<std::string> paths;
    for (const StoredFrame& f : *rows) {
      std::string path = dir.path() + "/" + f.jpeg_path;
      ASSERT_TRUE(fs::exists(path)) << f.jpeg_path;
      auto bytes = ReadFile(path);
      ASSERT_EQ(static_cast<std::int64_t>(bytes.size()), f.jpeg_bytes) << f.jpeg_path;
      ASSERT_EQ(bytes, FakeJpeg(bytes.size(), bytes[2])) << "truncated or torn: " << f.jpeg_path;
      paths.insert(f.jpeg_path.substr(6));
    }
    for (const auto& e : fs::directory_iterator(dir.path() + "/spool"))
      EXPECT_TRUE(paths.count(e.path().filename().string())) << "file without row: " << e.path();
    EXPECT_EQ(QueryText(dir.path() + "/framescope.db", "PRAGMA integrity_check"), "ok");
    EXPECT_GE(rows->size(), total_rows) << "rows lost";
    total_rows = rows->size();
  }
  EXPECT_GE(total_rows, 20u) << "at least the one frame of each round that the kill waited for";
}

}  // namespace
}  // namespace framescope::store
