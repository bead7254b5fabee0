// The learning thread's side of the store: model versions, their states and
// the one-active rule, and the labelled frames of each phase.
#include "framescope/store/model_registry.h"

#include <gtest/gtest.h>
#include <sqlite3.h>

#include "../support/labelled_store.h"
#include "../support/sqlite_query.h"
#include "framescope/store/store.h"

namespace framescope::store {
namespace {

using framescope::testing::QueryText;

using Fixture = framescope::testing::LabelledStore;
using framescope::testing::Candidate;

TEST(ModelRegistry, MigratesToTheCurrentSchema) {
  Fixture f;
  EXPECT_EQ(QueryText(f.dir.path() + "/framescope.db", "PRAGMA user_version"),
            std::to_string(Store::kSchemaVersion));
  auto list = f.models->List();
  ASSERT_TRUE(list.ok());
  EXPECT_TRUE(list->empty());
  auto active = f.models->Active();
  ASSERT_TRUE(active.ok());
  EXPECT_FALSE(active->has_value());
}

TEST(ModelRegistry, PromoteRetiresTheActiveAndRollbackBringsItBack) {
  Fixture f;
  auto v1 = f.models->Add(Candidate(1, 3));
  ASSERT_TRUE(v1.ok()) << v1.status().message();
  ASSERT_TRUE(f.models->Promote(*v1, "bootstrap").ok());
  auto v2 = f.models->Add(Candidate(2, 7, *v1));
  ASSERT_TRUE(v2.ok());
  ASSERT_TRUE(f.models->Promote(*v2).ok());
  auto list = f.models->List();
  ASSERT_TRUE(list.ok());
  ASSERT_EQ(list->size(), 2u);
  EXPECT_EQ((*list)[0].state, ModelState::kRetired);
  EXPECT_EQ((*list)[0].note, "bootstrap");
  EXPECT_EQ((*list)[1].state, ModelState::kActive);
  EXPECT_EQ((*list)[1].parent, *v1);
  EXPECT_EQ(*(*list)[1].map50, 0.5);
  EXPECT_FALSE((*list)[1].parent_map50.has_value());

  ASSERT_TRUE(f.models->Rollback(*v1, "operator").ok());
  auto active = f.models->Active();
  ASSERT_TRUE(active.ok() && active->has_value());
  EXPECT_EQ((*active)->version, *v1);
  EXPECT_EQ((*active)->note, "operator");
  EXPECT_EQ(QueryText(f.dir.path() + "/framescope.db",
                      "SELECT count(*) FROM models WHERE state = 'active'"),
            "1");
  EXPECT_EQ(*f.models->LastCoveredUpload(), 7);
}

TEST(ModelRegistry, RefusalsSayWhy) {
  Fixture f;
  ModelRecord active = Candidate(1, 1);
  active.state = ModelState::kActive;
  EXPECT_FALSE(f.models->Add(active).ok()) << "active only through Promote";
  auto v1 = f.models->Add(Candidate(1, 1));
  ASSERT_TRUE(v1.ok());
  auto s = f.models->Rollback(*v1, "");
  EXPECT_NE(s.message().find("a candidate that was never judged"), std::string::npos)
      << s.message();
  ASSERT_TRUE(f.models->Promote(*v1).ok());
  s = f.models->Promote(*v1);
  EXPECT_NE(s.message().find("already active"), std::string::npos) << s.message();
  s = f.models->Rollback(*v1, "");
  EXPECT_NE(s.message().find("already active"), std::string::npos) << s.message();
  auto v2 = f.models->Add(Candidate(2, 2, *v1));
  ASSERT_TRUE(v2.ok());
  ASSERT_TRUE(f.models->Reject(*v2, "AP@50 0.41 < 0.50 - 0.02").ok());
  s = f.models->Promote(*v2);
  EXPECT_NE(s.message().find("is rejected, not a candidate"), std::string::npos) << s.message();
  EXPECT_EQ(f.models->Promote(99).code(), Code::kNotFound);
  // A failed change leaves the active version as it was.
  auto a = f.models->Active();
  ASSERT_TRUE(a.ok() && a->has_value());
  EXPECT_EQ((*a)->version, *v1);
  // A rejected version can still be rolled back to, by an operator.
  ASSERT_TRUE(f.models->Rollback(*v2, "operator overrides").ok());
  EXPECT_EQ((*f.models->Active())->version, *v2);
}

TEST(ModelRegistry, LabeledFramesComeByPhaseWithTheirBoxes) {
  Fixture f;
  const auto u1 = f.LabelBatch(3, 10);
  const auto u2 = f.LabelBatch(2, 20);
  EXPECT_EQ(*f.models->LastLabelingUpload(), u2);
  auto phase1 = f.models->Labeled(0, u1);
  ASSERT_TRUE(phase1.ok()) << phase1.status().message();
  ASSERT_EQ(phase1->size(), 3u);
  EXPECT_EQ((*phase1)[0].labels.size(), 0u) << "a frame without objects is still a frame";
  EXPECT_EQ((*phase1)[2].labels.size(), 2u);
  EXPECT_DOUBLE_EQ((*phase1)[2].labels[1].x1, 10.0);
  EXPECT_DOUBLE_EQ((*phase1)[1].value, 9.0);
  EXPECT_EQ((*phase1)[0].jpeg_path.rfind(f.dir.path() + "/spool/", 0), 0u);
  auto phase2 = f.models->Labeled(u1, u2);
  ASSERT_TRUE(phase2.ok());
  ASSERT_EQ(phase2->size(), 2u);
  EXPECT_EQ((*phase2)[0].upload_id, u2);
  EXPECT_TRUE(f.models->Labeled(u2, u2 + 10)->empty());
}

// The phase column: a version's cut closes the phase of every labelled
// frame up to it, rejected versions' too; frames labelled after the last
// cut stay in the open phase.
TEST(ModelRegistry, AddingAVersionClosesThePhaseItCuts) {
  Fixture f;
  const auto u1 = f.LabelBatch(3, 10);
  const auto u2 = f.LabelBatch(2, 20);
  EXPECT_EQ(f.models->PhaseFrames(1)->size(), 0u) << "no cut yet: every frame is open";
  const auto before = f.models->Labeled(0, u2);
  ASSERT_TRUE(before.ok());
  for (const auto& frame : *before) EXPECT_EQ(frame.phase, 0);

  auto v1 = f.models->Add(Candidate(1, u1));
  ASSERT_TRUE(v1.ok()) << v1.status().message();
  auto phase1 = f.models->PhaseFrames(1);
  ASSERT_TRUE(phase1.ok()) << phase1.status().message();
  ASSERT_EQ(phase1->size(), 3u);
  EXPECT_EQ((*phase1)[2].labels.size(), 2u) << "with their boxes";
  for (const auto& frame : *phase1) EXPECT_EQ(frame.phase, 1);
  const auto open = f.models->Labeled(u1, u2);
  ASSERT_TRUE(open.ok());
  for (const auto& frame : *open) EXPECT_EQ(frame.phase, 0) << "still open";
  EXPECT_EQ(QueryText(f.dir.path() + "/framescope.db",
                      "SELECT count(*) FROM frames WHERE phase IS NULL AND state = 'labeled'"),
            "2");

  ASSERT_TRUE(f.models->Reject(*v1, "worse").ok());
  const auto u3 = f.LabelBatch(4, 30);
  ASSERT_TRUE(f.models->Add(Candidate(2, u2)).ok());
  EXPECT_EQ(f.models->PhaseFrames(1)->size(), 3u) << "a closed phase never changes";
  auto phase2 = f.models->PhaseFrames(2);
  ASSERT_EQ(phase2->size(), 2u);
  EXPECT_EQ((*phase2)[0].upload_id, u2);
  EXPECT_EQ(f.store->PhaseFrames(2)->size(), 2u) << "retention reads the same column";
  EXPECT_EQ(f.store->PhaseFrames(3)->size(), 0u);
  const auto open3 = f.store->Labeled(u2, u3);
  ASSERT_TRUE(open3.ok());
  ASSERT_EQ(open3->size(), 4u);
  EXPECT_EQ((*open3)[0].phase, 0);
}

// Migration 5 on a store of release 4: the phases the cuts imply are
// written into the new column, the open phase left NULL.
TEST(ModelRegistry, ASchema4StoreGetsItsPhasesFromItsCuts) {
  Fixture f;
  const auto u1 = f.LabelBatch(3, 10);
  const auto u2 = f.LabelBatch(2, 20);
  ASSERT_TRUE(f.models->Add(Candidate(1, u1)).ok());
  ASSERT_TRUE(f.models->Add(Candidate(2, u2)).ok());
  f.LabelBatch(1, 30);
  const std::string db = f.dir.path() + "/framescope.db";
  f.models.reset();
  f.queue.reset();
  f.store.reset();
  {
    sqlite3* raw = nullptr;
    ASSERT_EQ(sqlite3_open(db.c_str(), &raw), SQLITE_OK);
    ASSERT_EQ(sqlite3_exec(raw,
                           "DROP TABLE kernel_statistics; DROP INDEX frames_by_phase; "
                           "ALTER TABLE frames DROP COLUMN phase; PRAGMA user_version = 4;",
                           nullptr, nullptr, nullptr),
              SQLITE_OK);
    sqlite3_close(raw);
  }
  config::StoreConfig c;
  c.dir = f.dir.path();
  c.quota_bytes = std::int64_t{1} << 30;
  auto store = Store::Open(c);
  ASSERT_TRUE(store.ok()) << store.status().message();
  EXPECT_EQ(QueryText(db, "PRAGMA user_version"), std::to_string(Store::kSchemaVersion));
  EXPECT_EQ(QueryText(db, "SELECT group_concat(coalesce(phase, 0)) FROM frames ORDER BY id"),
            "1,1,1,2,2,0");
  auto models = ModelRegistry::Open(f.dir.path());
  ASSERT_TRUE(models.ok());
  EXPECT_EQ((*models)->PhaseFrames(1)->size(), 3u);
  EXPECT_EQ((*models)->PhaseFrames(2)->size(), 2u);
}

}  // namespace
}  // namespace framescope::store
