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

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <new>
#include <thread>

#include "../support/temp_dir.h"
#include "pipeline.h"

namespace {
std::atomic<std::uint64_t> g_allocations{0};
}  // namespace

// The replacements pair malloc with free themselves; GCC cannot see that.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void* operator new(std::size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept {
  std::free(p);
}
void operator delete(void* p, std::size_t) noexcept {
  std::free(p);
}
#pragma GCC diagnostic pop

namespace {

TEST(Pipeline, CaptureToSelectionAllocatesNothingAfterWarmUp) {
  framescope::testing::TempDir dir;
  framescope::config::Config c;
  c.camera.pace = "max";
  c.camera.at_end = "exit";
  c.valuation.backbone.model = "builtin:thumbnail";
  c.valuation.mmd.reservoir = 64;  // frozen, and saved, long before the window
  c.selection.policy = "periodic";
  c.selection.rate = 1e-6;
  c.store.dir = dir.path() + "/store";
  auto p = framescope::daemon::Pipeline::Create(c, "");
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
  const std::uint64_t before = g_allocations.load();
  ASSERT_GE(wait_for(700), 700u);
  const std::uint64_t during = g_allocations.load() - before;
  (*p)->Join();
  EXPECT_EQ(during, 0u) << "C++ allocations between frames 400 and 700";
  EXPECT_EQ(counters.frames_scored.load(), 795u);
  EXPECT_EQ(counters.frames_skipped_overrun.load(), 0u);
}

}  // namespace
