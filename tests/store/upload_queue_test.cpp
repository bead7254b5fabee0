// The uplink's side of the store: claims, outcomes in one transaction,
// idempotent label writes, requeueing at start, and migration of a
// schema-1 database.
#include "framescope/store/upload_queue.h"

#include <gtest/gtest.h>
#include <sqlite3.h>

#include "../support/sqlite_query.h"
#include "../support/temp_dir.h"
#include "framescope/store/store.h"

namespace framescope::store {
namespace {

using framescope::testing::QueryText;
using framescope::testing::TempDir;

std::vector<std::uint8_t> FakeJpeg(std::size_t n) {
  std::vector<std::uint8_t> j(n, 0x11);
  j[0] = 0xFF, j[1] = 0xD8, j[n - 2] = 0xFF, j[n - 1] = 0xD9;
  return j;
}

std::unique_ptr<Store> OpenStore(const std::string& dir) {
  config::StoreConfig c;
  c.dir = dir;
  auto s = Store::Open(c);
  EXPECT_TRUE(s.ok()) << s.status().message();
  return s.ok() ? std::move(s).value() : nullptr;
}

std::vector<std::int64_t> AddFrames(Store& s, int n) {
  std::vector<std::int64_t> ids;
  for (int i = 0; i < n; ++i) {
    FrameRecord r{1, static_cast<std::uint64_t>(i), 1700000000000 + i, -1.0 * i, 1, 1, 0.1, 1};
    auto id = s.AddSelected(r, FakeJpeg(500 + static_cast<std::size_t>(i)));
    EXPECT_TRUE(id.ok());
    ids.push_back(*id);
  }
  return ids;
}

std::string Db(const TempDir& d) {
  return d.path() + "/framescope.db";
}

TEST(UploadQueue, ClaimsOldestFirstAndFinishesInOneTransaction) {
  TempDir dir;
  auto store = OpenStore(dir.path());
  auto ids = AddFrames(*store, 5);
  auto q = UploadQueue::Open(dir.path());
  ASSERT_TRUE(q.ok()) << q.status().message();
  EXPECT_EQ(*(*q)->CountPending(), 5);
  auto batch = (*q)->Claim(3);
  ASSERT_TRUE(batch.ok());
  ASSERT_EQ(batch->size(), 3u);
  EXPECT_EQ((*batch)[0].id, ids[0]);
  EXPECT_EQ((*batch)[2].id, ids[2]);
  EXPECT_EQ((*batch)[0].attempts, 1);
  EXPECT_EQ((*batch)[1].jpeg_bytes, 501);
  EXPECT_EQ((*batch)[0].jpeg_path.rfind(dir.path() + "/spool/", 0), 0u);
  EXPECT_EQ(*(*q)->CountPending(), 2);

  UploadRecord rec{1700000001000, 2000, 300, 40, 200, "v1", ""};
  std::vector<FrameOutcome> out = {
      {ids[0], Outcome::kLabeled, {{0, 0.9, 1, 2, 3, 4}, {2, 0.5, 5, 6, 7, 8}}, ""},
      {ids[1], Outcome::kRejected, {}, "not a JPEG"},
      {ids[2], Outcome::kRetry, {}, ""},
  };
  auto up = (*q)->Finish(rec, out);
  ASSERT_TRUE(up.ok()) << up.status().message();
  auto t = (*q)->Totals();
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(t->labeled, 1);
  EXPECT_EQ(t->failed, 1);
  EXPECT_EQ(t->pending, 3);
  EXPECT_EQ(t->uploading, 0);
  EXPECT_EQ(t->bytes_up, 2000);
  EXPECT_EQ(t->bytes_down, 300);
  auto labels = (*q)->LabelsOf(ids[0]);
  ASSERT_EQ(labels->size(), 2u);
  EXPECT_EQ((*labels)[1].class_id, 2);
  EXPECT_DOUBLE_EQ((*labels)[1].x2, 7);
  EXPECT_EQ(QueryText(Db(dir), "SELECT outcome FROM uploads"), "partial");
  EXPECT_EQ(QueryText(Db(dir), "SELECT note FROM frames WHERE state = 'failed'"),
            "rejected by the oracle: not a JPEG");
  EXPECT_EQ(QueryText(Db(dir), "SELECT upload_id FROM frames WHERE state = 'labeled'"),
            std::to_string(*up));
  // The retried frame goes again, with its attempt counted.
  auto again = (*q)->Claim(10);
  ASSERT_EQ(again->size(), 3u);
  EXPECT_EQ((*again)[0].id, ids[2]);
  EXPECT_EQ((*again)[0].attempts, 2);
}

TEST(UploadQueue, ARepeatedFinishWritesNoLabelTwice) {
  TempDir dir;
  auto store = OpenStore(dir.path());
  auto ids = AddFrames(*store, 1);
  auto q = std::move(UploadQueue::Open(dir.path())).value();
  ASSERT_EQ(q->Claim(1)->size(), 1u);
  std::vector<FrameOutcome> out = {{ids[0], Outcome::kLabeled, {{0, 0.9, 1, 2, 3, 4}}, ""}};
  UploadRecord rec{1, 10, 10, 1, 200, "v1", ""};
  ASSERT_TRUE(q->Finish(rec, out).ok());
  ASSERT_TRUE(q->Finish(rec, out).ok());  // e.g. a retry of the commit
  EXPECT_EQ(q->LabelsOf(ids[0])->size(), 1u);
  EXPECT_EQ(QueryText(Db(dir), "SELECT count(*) FROM uploads"), "2");
}

// The uploads table stays bounded for a vehicle that runs for months: past
// history_rows the oldest rows are folded into upload_totals, in the same
// transaction, so the lifetime totals still count every attempt and ids keep
// rising (frames.upload_id and the phases' cuts compare with them).
TEST(UploadQueue, OldUploadRowsAreFoldedIntoTotalsAndIdsKeepRising) {
  TempDir dir;
  auto store = OpenStore(dir.path());
  auto ids = AddFrames(*store, 1);
  constexpr std::int64_t kHistory = 20;
  auto q = std::move(UploadQueue::Open(dir.path(), kHistory)).value();
  std::int64_t last_id = 0, up = 0, down = 0;
  const int attempts = 3 * UploadQueue::kFoldEvery + 5;
  for (int i = 1; i <= attempts; ++i) {
    UploadRecord rec{i, 100 + i, 10 + i, 1, 503, "", "busy"};
    auto id = q->Finish(rec, {});
    ASSERT_TRUE(id.ok()) << id.status().message();
    EXPECT_GT(*id, last_id);
    last_id = *id;
    up += 100 + i;
    down += 10 + i;
    const auto rows = std::stoll(QueryText(Db(dir), "SELECT count(*) FROM uploads"));
    ASSERT_LE(rows, kHistory + UploadQueue::kFoldEvery - 1) << "after upload " << i;
  }
  // The frame labelled now carries an id above every folded one.
  ASSERT_EQ(q->Claim(1)->size(), 1u);
  std::vector<FrameOutcome> out = {{ids[0], Outcome::kLabeled, {{0, 0.9, 1, 2, 3, 4}}, ""}};
  auto labelled_by = q->Finish(UploadRecord{0, 7, 3, 1, 200, "v1", ""}, out);
  ASSERT_TRUE(labelled_by.ok());
  EXPECT_EQ(*labelled_by, last_id + 1);
  auto t = q->Totals();
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(t->uploads, attempts + 1);
  EXPECT_EQ(t->bytes_up, up + 7);
  EXPECT_EQ(t->bytes_down, down + 3);
  EXPECT_EQ(QueryText(Db(dir), "SELECT min(id) FROM uploads"),
            std::to_string(3 * UploadQueue::kFoldEvery - kHistory + 1));
  EXPECT_EQ(QueryText(Db(dir), "SELECT uploads FROM upload_totals"),
            std::to_string(3 * UploadQueue::kFoldEvery - kHistory));
  EXPECT_FALSE(UploadQueue::Open(dir.path(), 0).ok());
}

TEST(UploadQueue, OpenRequeuesFramesLeftUploading) {
  TempDir dir;
  std::vector<std::int64_t> ids;
  {
    auto store = OpenStore(dir.path());
    ids = AddFrames(*store, 4);
    auto q = std::move(UploadQueue::Open(dir.path())).value();
    ASSERT_EQ(q->Claim(3)->size(), 3u);  // then the daemon dies before Finish
  }
  auto store = OpenStore(dir.path());
  EXPECT_EQ(store->reconcile_report().uploads_requeued, 3u);
  auto q = std::move(UploadQueue::Open(dir.path())).value();
  EXPECT_EQ(*q->CountPending(), 4);
  EXPECT_EQ(q->Totals()->uploading, 0);
}

TEST(UploadQueue, RefusesAStoreThatIsNotThere) {
  TempDir dir;
  auto q = UploadQueue::Open(dir.path());
  ASSERT_FALSE(q.ok());
  EXPECT_NE(q.status().message().find(dir.path() + "/framescope.db"), std::string::npos);
}

TEST(UploadQueue, ASchema1DatabaseIsMigratedWithItsRows) {
  TempDir dir;
  {
    auto store = OpenStore(dir.path());
    AddFrames(*store, 2);
  }
  // Turn it back into what the first release wrote.
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(Db(dir).c_str(), &db), SQLITE_OK);
  ASSERT_EQ(
      sqlite3_exec(db,
                   "DROP TABLE kernel_statistics; DROP INDEX frames_by_phase; "
                   "ALTER TABLE frames DROP COLUMN phase; "
                   "DROP TABLE upload_totals; DROP TABLE phases; DROP INDEX frames_evicting; ALTER "
                   "TABLE frames DROP "
                   "COLUMN keep; ALTER TABLE frames DROP COLUMN evicting; "
                   "DROP TABLE models; DROP INDEX frames_by_upload; "
                   "DROP TABLE labels; DROP TABLE uploads; ALTER TABLE frames DROP COLUMN "
                   "attempts; ALTER TABLE frames DROP COLUMN upload_id; PRAGMA user_version = 1;",
                   nullptr, nullptr, nullptr),
      SQLITE_OK);
  sqlite3_close(db);
  auto store = OpenStore(dir.path());
  ASSERT_TRUE(store);
  EXPECT_EQ(QueryText(Db(dir), "PRAGMA user_version"), std::to_string(Store::kSchemaVersion));
  auto q = UploadQueue::Open(dir.path());
  ASSERT_TRUE(q.ok()) << q.status().message();
  auto batch = (*q)->Claim(5);
  ASSERT_EQ(batch->size(), 2u);
  EXPECT_EQ((*batch)[0].attempts, 1);
}

}  // namespace
}  // namespace framescope::store
