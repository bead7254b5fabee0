// The learning thread's side of the store: model versions, their states and
// the one-active rule, and the labelled frames of each phase.
#include "framescope/store/model_registry.h"

#include <gtest/gtest.h>

#include "../support/sqlite_query.h"
#include "../support/temp_dir.h"
#include "framescope/store/store.h"

namespace framescope::store {
namespace {

using framescope::testing::QueryText;
using framescope::testing::TempDir;

std::vector<std::uint8_t> FakeJpeg(std::size_t n) {
  std::vector<std::uint8_t> j(n, 0x22);
  j[0] = 0xFF, j[1] = 0xD8, j[n - 2] = 0xFF, j[n - 1] = 0xD9;
  return j;
}

struct Fixture {
  TempDir dir;
  std::unique_ptr<Store> store;
  std::unique_ptr<UploadQueue> queue;
  std::unique_ptr<ModelRegistry> models;

  Fixture() {
    config::StoreConfig c;
    c.dir = dir.path();
    auto s = Store::Open(c);
    EXPECT_TRUE(s.ok()) << s.status().message();
    store = std::move(s).value();
    auto q = UploadQueue::Open(dir.path());
    EXPECT_TRUE(q.ok());
    queue = std::move(q).value();
    auto m = ModelRegistry::Open(dir.path());
    EXPECT_TRUE(m.ok()) << m.status().message();
    models = std::move(m).value();
  }

  // Selects n frames and labels them in one upload: frame k gets k boxes.
  // Returns the upload id.
  std::int64_t LabelBatch(int n, double value0) {
    for (int i = 0; i < n; ++i) {
      FrameRecord r{1,          next_seq++, 1700000000000 + static_cast<std::int64_t>(next_seq),
                    value0 - i, 1,          1,
                    0.1,        1};
      EXPECT_TRUE(store->AddSelected(r, FakeJpeg(300)).ok());
    }
    auto claimed = queue->Claim(static_cast<std::size_t>(n));
    EXPECT_TRUE(claimed.ok());
    std::vector<FrameOutcome> outcomes;
    int k = 0;
    for (const auto& f : *claimed) {
      FrameOutcome o{f.id, Outcome::kLabeled, {}, ""};
      for (int b = 0; b < k; ++b) o.labels.push_back({0, 0.9, 10.0 * b, 0, 10.0 * b + 5, 20});
      ++k;
      outcomes.push_back(o);
    }
    UploadRecord u{1700000000000, 100, 10, 5, 200, "oracle-1", ""};
    auto id = queue->Finish(u, outcomes);
    EXPECT_TRUE(id.ok());
    return *id;
  }
  std::uint64_t next_seq = 0;
};

ModelRecord Candidate(std::int64_t phase, std::int64_t last_upload, std::int64_t parent = 0) {
  ModelRecord r;
  r.created_at_ms = 1700000000000 + phase;
  r.parent = parent;
  r.phase = phase;
  r.dir = "models/phase-" + std::to_string(phase) + "-" + std::to_string(last_upload);
  r.last_upload_id = last_upload;
  r.train_frames = 10;
  r.map50 = 0.5;
  return r;
}

TEST(ModelRegistry, MigratesToSchema3) {
  Fixture f;
  EXPECT_EQ(QueryText(f.dir.path() + "/framescope.db", "PRAGMA user_version"), "3");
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

}  // namespace
}  // namespace framescope::store
