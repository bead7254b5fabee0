// The learning thread's side of the store: model versions, their states and
// the one-active rule, and the labelled frames of each phase.
#include "framescope/store/model_registry.h"

#include <gtest/gtest.h>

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

}  // namespace
}  // namespace framescope::store
