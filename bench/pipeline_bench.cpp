// BM_Pipeline: frames per second through the daemon's own pipeline (capture
// thread, valuation thread, spool thread, real store in a temporary
// directory) on vtest.avi at pace = "max", block-topk at 10%. backbone:1 is
// the default CenterNet backbone; backbone:0 replaces it with the built-in
// thumbnail feature, so the figure is everything but the network. The
// counter allocs_per_frame is C++ heap allocations per frame between the
// 100th scored frame and the end (see support/alloc_counter.h).
#include <benchmark/benchmark.h>

#include <chrono>
#include <filesystem>
#include <thread>

#include "alloc_counter.h"
#include "framescope/pipeline/pipeline.h"

namespace {

void BM_Pipeline(benchmark::State& state) {
  framescope::config::Config c;
  c.camera.source = "file:/usr/share/doc/opencv-doc/examples/data/vtest.avi";
  c.camera.pace = framescope::config::Pace::kMax;
  c.camera.at_end = framescope::config::AtEnd::kExit;
  if (state.range(0) == 0) c.valuation.backbone.model = "builtin:thumbnail";
  std::uint64_t frames = 0;
  for (auto _ : state) {
    char tmpl[] = "/tmp/framescope-bench-XXXXXX";
    c.store.dir = ::mkdtemp(tmpl);
    auto p = framescope::pipeline::Pipeline::Create(c, FRAMESCOPE_MODELS_DIR);
    if (!p.ok()) {
      state.SkipWithError(p.status().message().c_str());
      break;
    }
    auto start = std::chrono::steady_clock::now();
    (*p)->Start();
    std::uint64_t allocs_at = 0, frames_at = 0;
    while (!(*p)->Finished()) {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
      if (frames_at == 0 && (*p)->counters().frames_scored.load() >= 100) {
        allocs_at = framescope::bench::AllocationsSoFar();
        frames_at = (*p)->counters().frames_scored.load();
      }
    }
    const std::uint64_t allocs = framescope::bench::AllocationsSoFar() - allocs_at;
    (*p)->Join();
    const std::uint64_t steady = (*p)->counters().frames_scored.load() - frames_at;
    state.counters["allocs_per_frame"] =
        steady ? static_cast<double>(allocs) / static_cast<double>(steady) : 0;
    state.SetIterationTime(
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
    frames += (*p)->counters().frames_scored.load();
    state.counters["selected"] = static_cast<double>((*p)->counters().frames_selected.load());
    p->reset();
    std::filesystem::remove_all(c.store.dir);
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(frames));
}

}  // namespace

BENCHMARK(BM_Pipeline)
    ->Arg(1)
    ->Arg(0)
    ->ArgName("backbone")
    ->UseManualTime()
    ->Iterations(2)
    ->Unit(benchmark::kMillisecond);
