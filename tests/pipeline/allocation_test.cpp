// Steady state allocates nothing on the capture-to-selection path: capture
// thread (file source, frame pool, ring), valuation thread (feature,
// TemporalScorer, Selector), measured in-process over frames 400 to 700 of
// vtest.avi after warm-up, counting every operator new of the process.
//
// The backbone here is builtin:thumbnail. With the default CenterNet backbone
// OpenCV DNN's own forward pass makes about 1,100 C++ allocations per frame
// (BM_Pipeline reports allocs_per_frame): that is OpenCV's, not ours, and is
// why this test takes the network out. Selection is periodic with a period
// longer than the file, so no JPEG is encoded in the window (encoding and the
// store come after selection).
#include <gtest/gtest.h>

#include <chrono>
#include <thread>

#include "../support/temp_dir.h"
#include "alloc_counter.h"
#include "framescope/pipeline/pipeline.h"

namespace {

TEST(Pipeline, CaptureToSelectionAllocatesNothingAfterWarmUp) {
  framescope::testing::TempDir dir;
  framescope::config::Config c;
  c.camera.pace = framescope::config::Pace::kMax;
  c.camera.at_end = framescope::config::AtEnd::kExit;
  c.valuation.backbone.model = "builtin:thumbnail";
  c.valuation.mmd.reservoir = 64;  // frozen, and saved, long before the window
  c.selection.policy = framescope::config::Policy::kPeriodic;
  c.selection.rate = 1e-6;
  c.store.dir = dir.path() + "/store";
  auto p = framescope::pipeline::Pipeline::Create(c, "");
  ASSERT_TRUE(p.ok()) << p.status().message();
  (*p)->Start();
  const auto& counters = (*p)->counters();
  auto wait_for = [&](std::uint64_t frames) {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
    while (counters.frames_scored.load() < frames && std::chrono::steady_clock::now() < deadline)
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    return counters.frames_scored.load();
  };
  ASSERT_GE(wait_for(400), 400u);
  const std::uint64_t before = framescope::bench::AllocationsSoFar();
  ASSERT_GE(wait_for(700), 700u);
  const std::uint64_t during = framescope::bench::AllocationsSoFar() - before;
  (*p)->Join();
  EXPECT_EQ(during, 0u) << "C++ allocations between frames 400 and 700";
  EXPECT_EQ(counters.frames_scored.load(), 795u);
  EXPECT_EQ(counters.frames_skipped_overrun.load(), 0u);
}

}  // namespace
