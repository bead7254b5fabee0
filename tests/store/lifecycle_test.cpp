// The end of a stored frame's life: keep marks, eviction and its crash
// safety (docs/store-schema.md, "Lifecycle").
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <filesystem>
#include <fstream>
#include <random>
#include <set>
#include <sstream>

#include "../support/labelled_store.h"
#include "../support/sqlite_query.h"
#include "framescope/store/store.h"

namespace framescope::store {
namespace {

using framescope::testing::FakeJpeg;
using framescope::testing::LabelledStore;
using framescope::testing::QueryText;
namespace fs = std::filesystem;

std::string Db(const LabelledStore& s) {
  return s.dir.path() + "/framescope.db";
}

int Count(const LabelledStore& s, const std::string& where) {
  return std::stoi(QueryText(Db(s), ("SELECT count(*) FROM frames WHERE " + where).c_str()));
}

std::vector<std::uint8_t> ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

std::vector<std::int64_t> AllIds(const LabelledStore& s) {
  std::vector<std::int64_t> ids;
  auto rows = s.store->List();
  EXPECT_TRUE(rows.ok());
  for (const auto& f : *rows) ids.push_back(f.id);
  return ids;
}

TEST(Lifecycle, OnlyLabelledFramesThatAreNotKeptAreEvicted) {
  LabelledStore s;
  s.LabelBatch(6, 10);
  const auto pending = s.Select(3, 0);
  const std::uint64_t before = s.store->spool_bytes();
  ASSERT_EQ(before, 9u * s.jpeg_bytes);
  auto labelled = s.store->Labeled(0, 1000);
  ASSERT_TRUE(labelled.ok());
  ASSERT_EQ(labelled->size(), 6u);
  const std::int64_t kept_validation = (*labelled)[1].id, kept_replay = (*labelled)[4].id;
  const std::pair<std::int64_t, Keep> marks[] = {{kept_validation, Keep::kValidation},
                                                 {kept_replay, Keep::kReplay}};
  ASSERT_TRUE(s.store->SetKeep(marks).ok());

  const auto ids = AllIds(s);  // every frame asked for, pending and kept ones too
  auto r = s.store->Evict(ids);
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_EQ(r->frames, 4u);
  EXPECT_EQ(r->bytes, 4u * s.jpeg_bytes);
  EXPECT_EQ(s.store->spool_bytes(), before - 4u * s.jpeg_bytes);
  EXPECT_EQ(Count(s, "state = 'pending'"), 3);
  EXPECT_EQ(Count(s, "state = 'labeled'"), 2);
  EXPECT_EQ(Count(s, "keep IS NOT NULL"), 2);
  EXPECT_EQ(QueryText(Db(s),
                      "SELECT count(*) FROM labels WHERE frame_id NOT IN (SELECT id FROM "
                      "frames)"),
            "0")
      << "an evicted frame's labels go with it";
  std::set<std::string> files;
  for (const auto& e : fs::directory_iterator(s.dir.path() + "/spool"))
    files.insert(e.path().filename().string());
  EXPECT_EQ(files.size(), 5u);
  auto rows = s.store->List();
  ASSERT_TRUE(rows.ok());
  for (const auto& f : *rows) EXPECT_TRUE(files.count(f.jpeg_path.substr(6))) << f.jpeg_path;
  for (std::int64_t id : pending)
    EXPECT_EQ(
        QueryText(Db(s), ("SELECT state FROM frames WHERE id = " + std::to_string(id)).c_str()),
        "pending");

  // Evicting again changes nothing; counts add up.
  auto again = s.store->Evict(ids);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again->frames, 0u);
  auto c = s.store->Counts();
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->pending, 3);
  EXPECT_EQ(c->labeled, 2);
  EXPECT_EQ(c->retained_frames, 2);
  EXPECT_EQ(c->retained_bytes, 2 * static_cast<std::int64_t>(s.jpeg_bytes));
  EXPECT_GT(c->oldest_pending_at_ms, 0);
}

TEST(Lifecycle, MarkingAPhaseIsRecordedOnce) {
  LabelledStore s;
  const std::int64_t u1 = s.LabelBatch(4, 5);
  auto frames = s.store->Labeled(0, u1);
  ASSERT_TRUE(frames.ok());
  const std::pair<std::int64_t, Keep> marks[] = {{(*frames)[2].id, Keep::kValidation}};
  ASSERT_TRUE(s.store->MarkPhase({1, 0, u1, std::nullopt}, marks).ok());
  auto phases = s.store->MarkedPhases();
  ASSERT_TRUE(phases.ok());
  ASSERT_EQ(phases->size(), 1u);
  EXPECT_EQ((*phases)[0].last_upload_id, u1);
  EXPECT_FALSE(s.store->MarkPhase({1, 0, u1, std::nullopt}, marks).ok())
      << "a phase is marked once";
  auto again = s.store->Labeled(0, u1);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ((*again)[2].keep, Keep::kValidation);
  EXPECT_EQ((*again)[1].keep, Keep::kNone);
  // The learning thread reads the same marks.
  auto seen = s.models->Labeled(0, u1);
  ASSERT_TRUE(seen.ok());
  EXPECT_EQ((*seen)[2].keep, Keep::kValidation);
  auto by_models = s.models->MarkedPhases();
  ASSERT_TRUE(by_models.ok());
  EXPECT_EQ(by_models->size(), 1u);
}

TEST(Lifecycle, OpenFinishesAnEvictionACrashInterrupted) {
  LabelledStore s;
  s.LabelBatch(4, 5);
  auto frames = s.store->Labeled(0, 1000);
  ASSERT_TRUE(frames.ok());
  // A crash after the mark (frame 0, file still there) and after the
  // unlink (frame 1, file gone): both rows are marked, neither deleted.
  const std::string dir = s.dir.path();
  for (int k : {0, 1})
    ASSERT_TRUE(framescope::testing::ExecSql(
        Db(s), ("UPDATE frames SET evicting = 1 WHERE id = " +
                std::to_string((*frames)[static_cast<std::size_t>(k)].id))
                   .c_str()));
  auto rows = s.store->List();
  ASSERT_TRUE(rows.ok());
  const std::string gone = dir + "/" + (*rows)[1].jpeg_path;
  ASSERT_TRUE(fs::remove(gone));
  s.store.reset();
  s.queue.reset();
  s.models.reset();

  config::StoreConfig c;
  c.dir = dir;
  auto again = Store::Open(c);
  ASSERT_TRUE(again.ok()) << again.status().message();
  const auto& report = (*again)->reconcile_report();
  EXPECT_EQ(report.evictions_finished, 2u);
  EXPECT_EQ(report.rows_without_file, 0u) << "a marked row is an eviction, not a lost file";
  EXPECT_EQ(report.files_adopted, 0u) << "an evicted file is never adopted back";
  EXPECT_EQ((*again)->spool_bytes(), 2u * s.jpeg_bytes);
  EXPECT_EQ(QueryText(dir + "/framescope.db", "SELECT count(*) FROM frames"), "2");
  EXPECT_FALSE(fs::exists(dir + "/" + (*rows)[0].jpeg_path));
}

// kill -9 at random moments while a writer evicts: after each restart
// integrity_check is ok, every row has its intact file, no file is left
// without a row or adopted back as a frame, and every frame kept before
// the kill is still there. 20 kills. The writer selects and labels its
// frames before it says it is evicting, so a file adopted at start could
// only be an evicted one come back.
TEST(LifecycleCrash, KillNineDuringEvictionLosesNoRetainedFrame) {
  framescope::testing::TempDir dir;
  std::mt19937 rng(777);
  std::set<std::int64_t> kept;
  std::uint64_t finished_total = 0;
  for (int round = 0; round < 20; ++round) {
    int ready[2];
    ASSERT_EQ(::pipe(ready), 0);
    pid_t child = ::fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
      ::close(ready[0]);
      config::StoreConfig c;
      c.dir = dir.path();
      auto st = Store::Open(c);
      auto q = UploadQueue::Open(dir.path());
      if (!st.ok() || !q.ok()) ::_exit(3);
      Store& store = **st;
      // Six uploads of eight frames; two of each kept.
      std::vector<std::int64_t> evict;
      for (std::uint64_t batch = 0; batch < 6; ++batch) {
        for (std::uint64_t i = 0; i < 8; ++i) {
          FrameRecord r{static_cast<std::uint64_t>(round),
                        batch * 8 + i,
                        1000 + round,
                        -static_cast<double>(i),
                        1,
                        1,
                        0,
                        1};
          auto jpeg = FakeJpeg(1500 + 97 * i, static_cast<std::uint8_t>(i));
          if (!store.AddSelected(r, jpeg).ok()) ::_exit(4);
        }
        auto claimed = (*q)->Claim(8);
        if (!claimed.ok() || claimed->size() != 8) ::_exit(5);
        std::vector<FrameOutcome> outcomes;
        for (const auto& f : *claimed)
          outcomes.push_back({f.id, Outcome::kLabeled, {{2, 0.9, 1, 2, 3, 4}}, ""});
        if (!(*q)->Finish(UploadRecord{1, 1, 1, 1, 200, "m", ""}, outcomes).ok()) ::_exit(6);
        const std::pair<std::int64_t, Keep> marks[] = {{(*claimed)[0].id, Keep::kValidation},
                                                       {(*claimed)[1].id, Keep::kReplay}};
        if (!store.SetKeep(marks).ok()) ::_exit(7);
        // Asking for the kept ones too: Evict must skip them.
        for (const auto& f : *claimed) evict.push_back(f.id);
      }
      (void)!::write(ready[1], "e", 1);
      for (std::int64_t id : evict)
        if (!store.Evict(std::span<const std::int64_t>(&id, 1)).ok()) ::_exit(8);
      for (;;) ::pause();  // done before the kill: it still lands
    }
    ::close(ready[1]);
    char byte = 0;
    ASSERT_EQ(::read(ready[0], &byte, 1), 1) << "the writer never got to evicting";
    ::close(ready[0]);
    ::usleep(std::uniform_int_distribution<int>(0, 30000)(rng));
    ::kill(child, SIGKILL);
    int status = 0;
    ::waitpid(child, &status, 0);
    ASSERT_TRUE(WIFSIGNALED(status)) << "the writer exited by itself: " << WEXITSTATUS(status);

    config::StoreConfig c;
    c.dir = dir.path();
    auto store = Store::Open(c);
    ASSERT_TRUE(store.ok()) << store.status().message();
    const auto& report = (*store)->reconcile_report();
    finished_total += report.evictions_finished;
    EXPECT_EQ(report.rows_without_file, 0u) << "round " << round;
    EXPECT_EQ(report.files_quarantined, 0u) << "round " << round;
    EXPECT_EQ(report.files_adopted, 0u) << "an evicted file came back as a frame, round " << round;
    EXPECT_EQ(QueryText(dir.path() + "/framescope.db", "PRAGMA integrity_check"), "ok");
    EXPECT_EQ(QueryText(dir.path() + "/framescope.db",
                        "SELECT count(*) FROM frames WHERE evicting IS NOT NULL"),
              "0");
    auto rows = (*store)->List();
    ASSERT_TRUE(rows.ok());
    std::set<std::string> paths;
    std::set<std::int64_t> ids;
    for (const StoredFrame& f : *rows) {
      const std::string path = dir.path() + "/" + f.jpeg_path;
      auto bytes = ReadFile(path);
      ASSERT_EQ(static_cast<std::int64_t>(bytes.size()), f.jpeg_bytes) << f.jpeg_path;
      ASSERT_EQ(bytes, FakeJpeg(bytes.size(), bytes[2])) << "torn: " << f.jpeg_path;
      paths.insert(f.jpeg_path.substr(6));
      ids.insert(f.id);
    }
    for (const auto& e : fs::directory_iterator(dir.path() + "/spool"))
      EXPECT_TRUE(paths.count(e.path().filename().string())) << "file without row: " << e.path();
    for (std::int64_t id : kept) EXPECT_TRUE(ids.count(id)) << "kept frame " << id << " lost";
    const std::string kept_now =
        QueryText(dir.path() + "/framescope.db",
                  "SELECT group_concat(id) FROM frames WHERE keep IS NOT NULL");
    std::stringstream list(kept_now);
    for (std::string id; std::getline(list, id, ',');) kept.insert(std::stoll(id));
  }
  EXPECT_EQ(kept.size(), 20u * 12) << "two kept per upload, six uploads per round";
  // How many kills landed between an eviction's mark and its end (each is
  // a few fsyncs, so most do); not asserted, as it depends on timing: the
  // test above interrupts one deterministically.
  RecordProperty("evictions_finished_at_start", static_cast<int>(finished_total));
}

}  // namespace
}  // namespace framescope::store
