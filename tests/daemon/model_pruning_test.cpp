// Model versions on disk stay bounded (daemon/model_pruning.h): the active
// version and the newest learning.keep_models others keep their
// directories, older ones go, every row stays.
#include "model_pruning.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "../support/labelled_store.h"
#include "../support/sqlite_query.h"

namespace framescope::daemon {
namespace {

namespace fs = std::filesystem;
using framescope::testing::Candidate;
using framescope::testing::LabelledStore;
using framescope::testing::QueryText;

// Six retrains: v1 promoted, v2 promoted (v1 retired), v3 rejected, v4
// promoted (v2 retired), v5 and v6 rejected. Each leaves a 1000-byte
// head.json in its directory.
struct SixVersions : LabelledStore {
  SixVersions() {
    for (std::int64_t phase = 1; phase <= 6; ++phase) {
      auto r = Candidate(phase, 10 * phase);
      fs::create_directories(dir.path() + "/" + r.dir);
      std::ofstream(dir.path() + "/" + r.dir + "/head.json") << std::string(1000, 'h');
      auto v = models->Add(r);
      EXPECT_TRUE(v.ok());
      records.push_back(r);
      const bool promote = phase == 1 || phase == 2 || phase == 4;
      EXPECT_TRUE((promote ? models->Promote(*v) : models->Reject(*v, "worse")).ok());
    }
  }
  bool Has(int version) const {
    return fs::exists(dir.path() + "/" + records[static_cast<std::size_t>(version - 1)].dir);
  }
  std::vector<store::ModelRecord> records;
};

TEST(PruneModelDirs, KeepsTheActiveAndTheNewestOthersAndEveryRow) {
  SixVersions s;
  auto pruned = PruneModelDirs(*s.models, s.dir.path(), 2);
  ASSERT_TRUE(pruned.ok()) << pruned.status().message();
  EXPECT_EQ(pruned->versions, (std::vector<std::int64_t>{1, 2, 3}));
  EXPECT_EQ(pruned->bytes, 3000u);
  EXPECT_FALSE(s.Has(1));
  EXPECT_FALSE(s.Has(2));
  EXPECT_FALSE(s.Has(3));
  EXPECT_TRUE(s.Has(4)) << "the active version";
  EXPECT_TRUE(s.Has(5));
  EXPECT_TRUE(s.Has(6));
  EXPECT_EQ(QueryText(s.dir.path() + "/framescope.db", "SELECT count(*) FROM models"), "6");
  EXPECT_TRUE(ModelDirGone(s.dir.path(), s.records[0]));
  EXPECT_FALSE(ModelDirGone(s.dir.path(), s.records[3]));

  auto again = PruneModelDirs(*s.models, s.dir.path(), 2);
  ASSERT_TRUE(again.ok());
  EXPECT_TRUE(again->versions.empty()) << "nothing left to remove";
}

TEST(PruneModelDirs, RemovesNothingWhileTheBoundHoldsThemAll) {
  SixVersions s;
  auto pruned = PruneModelDirs(*s.models, s.dir.path(), 5);
  ASSERT_TRUE(pruned.ok());
  EXPECT_TRUE(pruned->versions.empty());
  for (int v = 1; v <= 6; ++v) EXPECT_TRUE(s.Has(v)) << v;
}

}  // namespace
}  // namespace framescope::daemon
