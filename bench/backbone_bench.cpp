// BM_Backbone: one forward pass of the default backbone (384 x 288, the stride-16 map) on a
// real frame of vtest.avi, the cost every frame pays before valuation.
#include <benchmark/benchmark.h>

#include <opencv2/videoio.hpp>

#include "framescope/valuation/backbone.h"

namespace {

void BM_Backbone(benchmark::State& state) {
  framescope::config::BackboneConfig c;
  auto backbone = framescope::valuation::Backbone::Load(c, FRAMESCOPE_MODELS_DIR);
  if (!backbone.ok()) {
    state.SkipWithError(backbone.status().message().c_str());
    return;
  }
  cv::VideoCapture cap("/usr/share/doc/opencv-doc/examples/data/vtest.avi");
  cv::Mat frame;
  for (int i = 0; i < 30; ++i) cap.read(frame);
  if (frame.empty()) {
    state.SkipWithError("cannot read vtest.avi (package opencv-doc)");
    return;
  }
  std::vector<float> feature(backbone->dim());
  for (auto _ : state) {
    auto s = backbone->Extract(frame, feature);
    if (!s.ok()) state.SkipWithError(s.message().c_str());
    benchmark::DoNotOptimize(feature.data());
  }
  state.SetItemsProcessed(state.iterations());
}

}  // namespace

BENCHMARK(BM_Backbone)->Unit(benchmark::kMillisecond)->UseRealTime();
