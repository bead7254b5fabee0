// Which keys a reload applies live and which wait for a restart
// (daemon/reload_plan.h), from a real config::Diff.
#include "reload_plan.h"

#include <gtest/gtest.h>

#include "framescope/config/config.h"

namespace framescope::daemon {
namespace {

config::Config Load(const std::string& toml) {
  auto c = config::LoadString(toml, "framescope.toml");
  EXPECT_TRUE(c.ok()) << c.status().message();
  return c.ok() ? *c : config::Config{};
}

using Keys = std::vector<std::string>;

TEST(ReloadPlan, LiveKeysApplyAndTheRestWaitForARestart) {
  const config::Config before = Load("");
  const config::Config after = Load(
      "[camera]\nfps = 12\n[valuation]\nwindow = 7\n[selection]\nrate = 0.2\n"
      "[store]\nquota_bytes = \"2 GiB\"\nretain_max_age_hours = 48\njpeg_quality = 80\n"
      "[oracle]\nbatch_frames = 8\n[log]\nlevel = \"debug\"\n");
  const ReloadPlan plan = PlanReload(config::Diff(before, after));
  EXPECT_EQ(plan.live, (Keys{"selection.rate", "store.quota_bytes", "store.retain_max_age_hours",
                             "oracle.batch_frames", "log.level"}));
  EXPECT_EQ(plan.restart, (Keys{"camera.fps", "valuation.window", "store.jpeg_quality"}));
  EXPECT_TRUE(plan.selection);
  EXPECT_TRUE(plan.oracle);
  EXPECT_TRUE(plan.store_limits);
  EXPECT_TRUE(plan.log_level);
}

TEST(ReloadPlan, NothingChangedPlansNothing) {
  const ReloadPlan plan = PlanReload(config::Diff(Load(""), Load("[selection]\nrate = 0.1\n")));
  EXPECT_TRUE(plan.live.empty());
  EXPECT_TRUE(plan.restart.empty());
  EXPECT_FALSE(plan.selection || plan.oracle || plan.store_limits || plan.log_level);
}

TEST(ReloadPlan, OnlyRestartKeysSetNoLivePart) {
  const ReloadPlan plan =
      PlanReload(config::Diff(Load(""), Load("[store]\ndir = \"/tmp/x\"\njpeg_quality = 70\n")));
  EXPECT_TRUE(plan.live.empty());
  EXPECT_EQ(plan.restart, (Keys{"store.dir", "store.jpeg_quality"}));
  EXPECT_FALSE(plan.store_limits);
}

TEST(ReloadPlan, DeferMovesOneSectionToRestartInOrder) {
  const ReloadPlan original = PlanReload(config::Diff(
      Load(""), Load("[camera]\nfps = 12\n[selection]\nrate = 0.2\nblock_frames = 100\n"
                     "[oracle]\nbatch_frames = 8\n")));
  ReloadPlan plan = original;
  plan.Defer("selection.");
  EXPECT_EQ(plan.live, (Keys{"oracle.batch_frames"}));
  EXPECT_EQ(plan.restart, (Keys{"camera.fps", "selection.rate", "selection.block_frames"}));
  plan.Defer("oracle.");
  EXPECT_TRUE(plan.live.empty());
  EXPECT_EQ(plan.restart.size(), 4u);
  plan.Defer("selection.");  // nothing left to move
  EXPECT_EQ(plan.restart.size(), 4u);
}

TEST(ReloadPlan, LiveKeysAreTheDocumentedOnes) {
  for (const char* key : {"selection.policy", "oracle.url", "log.level", "store.quota_bytes",
                          "store.reserve_bytes", "store.retain_high_water"})
    EXPECT_TRUE(IsLiveKey(key)) << key;
  for (const char* key : {"store.dir", "camera.source", "valuation.window", "learning.enabled",
                          "selectionx.rate", "store.retain"})
    EXPECT_FALSE(IsLiveKey(key)) << key;
}

}  // namespace
}  // namespace framescope::daemon
