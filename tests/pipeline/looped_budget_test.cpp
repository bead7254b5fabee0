// A budget per hour of stream time on a file played in a loop at pace =
// "max" (what tools/soak-spool does to simulate a day): each loop continues
// the stream's timeline (hal/include/framescope/hal/frame.h), so the budget
// keeps refilling. It once froze after the first loop, because the timeline
// started again at every loop, and a looped soak selected its first burst
// and then nothing.
#include <gtest/gtest.h>

#include <chrono>
#include <thread>

#include "../support/temp_dir.h"
#include "framescope/pipeline/pipeline.h"

namespace {

TEST(Pipeline, AFramesPerHourBudgetKeepsGrantingAcrossLoopsOfAFile) {
  framescope::testing::TempDir dir;
  framescope::config::Config c;
  c.camera.pace = framescope::config::Pace::kMax;
  c.camera.at_end =
      framescope::config::AtEnd::kLoop;  // vtest.avi: 795 frames at 10 fps, 79.5 s a loop
  c.valuation.backbone.model = "builtin:thumbnail";
  c.selection.policy = framescope::config::Policy::kPeriodic;
  c.selection.rate = 0.5;  // wants 400 frames a loop: the budget decides
  // Five minutes' burst (30 frames), then one frame per 10 s of stream time:
  // about 8 a loop.
  c.selection.frames_per_hour = 360;
  c.store.dir = dir.path() + "/store";
  auto p = framescope::pipeline::Pipeline::Create(c, "");
  ASSERT_TRUE(p.ok()) << p.status().message();
  (*p)->Start();
  const auto& counters = (*p)->counters();
  constexpr std::uint64_t kLoops = 10, kFrames = kLoops * 795;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::minutes(10);
  while (counters.frames_scored.load() < kFrames && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  (*p)->RequestStop();
  (*p)->Join();
  ASSERT_TRUE((*p)->error().ok()) << (*p)->error().message();
  const std::uint64_t scored = counters.frames_scored.load();
  ASSERT_GE(scored, kFrames) << "the stream did not get through " << kLoops << " loops in 10 min";
  // 30 from the burst and one per 100 frames of stream after it, whatever
  // frame the stop came at; a budget that froze at the first loop's end
  // would have stopped at about 38.
  const double stream_s = static_cast<double>(scored) / 10.0;
  const double expected = 30.0 + stream_s / 10.0;
  const auto selected = static_cast<double>(counters.frames_selected.load());
  EXPECT_GE(selected, expected - 2) << scored << " frames scored";
  EXPECT_LE(selected, expected + 1) << scored << " frames scored";
}

}  // namespace
