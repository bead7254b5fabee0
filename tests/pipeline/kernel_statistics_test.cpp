// Kernel statistics across restarts (docs/valuation-notes.md, "Statistics
// across restarts"): a daemon's pipeline saves its scorer's running
// statistics in the store, and the next start on the same store and kernel
// feature continues them instead of settling again; another kernel feature
// starts afresh. Real file source (vtest.avi, 795 frames), real store.
#include <gtest/gtest.h>

#include "../support/temp_dir.h"
#include "framescope/pipeline/pipeline.h"
#include "framescope/store/store.h"

namespace {

using framescope::config::Config;

Config Base(const std::string& store_dir) {
  Config c;
  c.camera.pace = framescope::config::Pace::kMax;
  c.camera.at_end = framescope::config::AtEnd::kExit;
  c.valuation.backbone.model = "builtin:thumbnail";
  c.selection.policy = framescope::config::Policy::kPeriodic;
  c.selection.rate = 1e-6;  // the file's frames are valued; none need a JPEG
  c.store.dir = store_dir;
  return c;
}

// Plays the whole file through a pipeline, then reads the saved row.
framescope::store::SavedStatistics PlayAndRead(const Config& c) {
  {
    auto p = framescope::pipeline::Pipeline::Create(c, "");
    EXPECT_TRUE(p.ok()) << p.status().message();
    if (!p.ok()) return {};
    (*p)->Start();
    (*p)->Join();  // at_end = exit: the pipeline ends with the file
    EXPECT_TRUE((*p)->error().ok()) << (*p)->error().message();
    EXPECT_EQ((*p)->counters().frames_scored.load(), 795u);
  }
  auto store = framescope::store::Store::Open(c.store);
  EXPECT_TRUE(store.ok()) << store.status().message();
  if (!store.ok()) return {};
  auto saved = (*store)->LoadStatistics();
  EXPECT_TRUE(saved.ok()) << saved.status().message();
  return saved.ok() ? *saved : framescope::store::SavedStatistics{};
}

TEST(Pipeline, ASecondStartContinuesTheKernelStatisticsOfTheFirst) {
  framescope::testing::TempDir dir;
  const Config c = Base(dir.path() + "/store");
  auto first = PlayAndRead(c);
  EXPECT_EQ(first.frames, 795u);
  EXPECT_EQ(first.mean.size(), 720u);  // builtin:thumbnail's width
  EXPECT_EQ(first.feature.rfind("pooled model=builtin:thumbnail", 0), 0u) << first.feature;
  EXPECT_NE(first.feature.find("width=720"), std::string::npos) << first.feature;
  EXPECT_GT(first.saved_at_ms, 0);

  // The same kernel feature: the second run's scorer starts with the first
  // run's 795 frames behind it. Had it started afresh the row would say 795.
  auto second = PlayAndRead(c);
  EXPECT_EQ(second.frames, 2u * 795);
  EXPECT_EQ(second.feature, first.feature);

  // Another kernel feature (the backbone's input scaled otherwise): its
  // statistics are not those, so the scorer starts afresh, and its row
  // replaces the old one.
  Config other = c;
  other.valuation.backbone.mean = {1, 1, 1};
  auto third = PlayAndRead(other);
  EXPECT_EQ(third.frames, 795u);
  EXPECT_NE(third.feature, first.feature);

  // Raw kernel features keep no statistics: nothing is restored or saved.
  Config raw = c;
  raw.valuation.features = framescope::config::FeatureScaling::kRaw;
  auto fourth = PlayAndRead(raw);
  EXPECT_EQ(fourth.frames, 795u);
  EXPECT_EQ(fourth.feature, third.feature);
}

}  // namespace
