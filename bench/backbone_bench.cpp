// The per-frame costs before valuation, on a real frame of vtest.avi:
//   BM_Backbone/head_map:0  the default backbone pass (384 x 288, the
//                           stride-16 map the valuation pools): every frame
//   BM_Backbone/head_map:1  the same pass also computing the stride-4
//                           head_features map (the rest of CenterNet): the
//                           frames the pretrained head runs on
//   BM_DetectionHead/gradient:0  the pretrained head (centernet-head, person
//                           and car) on that map: lift, linear layer, decoding
//   BM_DetectionHead/gradient:1  the same, then the head-gradient kernel's
//                           feature from that pass (learning/head_gradient.h):
//                           what valuation.kernel = "head-gradient" adds to
//                           every frame besides the stride-4 map
//   BM_HeadGradient         the head-gradient feature alone, after one
//                           pass of the head (the cost the 1% bar
//                           is about, without the head's own noise)
#include <benchmark/benchmark.h>

#include <opencv2/videoio.hpp>
#include <optional>
#include <string>
#include <vector>

#include "framescope/learning/head.h"
#include "framescope/learning/head_gradient.h"
#include "framescope/valuation/backbone.h"

namespace {

cv::Mat Frame() {
  cv::VideoCapture cap("/usr/share/doc/opencv-doc/examples/data/vtest.avi");
  cv::Mat frame;
  for (int i = 0; i < 30; ++i) cap.read(frame);
  return frame;
}

void BM_Backbone(benchmark::State& state) {
  framescope::config::BackboneConfig c;
  auto backbone = framescope::valuation::Backbone::Load(c, FRAMESCOPE_MODELS_DIR);
  if (!backbone.ok()) {
    state.SkipWithError(backbone.status().message().c_str());
    return;
  }
  const bool head_map = state.range(0) != 0;
  if (head_map) {
    auto s = backbone->SetMapOutput("head_features");
    if (!s.ok()) {
      state.SkipWithError(s.message().c_str());
      return;
    }
  }
  const cv::Mat frame = Frame();
  if (frame.empty()) {
    state.SkipWithError("cannot read vtest.avi (package opencv-doc)");
    return;
  }
  std::vector<float> feature(backbone->dim());
  for (auto _ : state) {
    auto s = backbone->Extract(frame, feature, head_map);
    if (!s.ok()) state.SkipWithError(s.message().c_str());
    benchmark::DoNotOptimize(feature.data());
  }
  state.SetItemsProcessed(state.iterations());
}

// The pretrained head (centernet-head, person and car) and its stride-4
// map of a real frame, for the head's benchmarks; `error` says what is
// missing. Not movable: `view` points into the backbone's output.
struct HeadOnFrame {
  HeadOnFrame() {
    auto loaded_backbone = framescope::valuation::Backbone::Load(
        framescope::config::BackboneConfig{}, FRAMESCOPE_MODELS_DIR);
    auto loaded_head = framescope::learning::DetectionHead::Load(
        std::string(FRAMESCOPE_MODELS_DIR) + "/centernet-head/head.json");
    if (!loaded_backbone.ok() || !loaded_head.ok()) {
      error = "no backbone or no centernet-head in the models directory";
      return;
    }
    auto narrowed = loaded_head->WithClasses({0, 2});
    frame = Frame();
    backbone.emplace(std::move(*loaded_backbone));
    std::vector<float> feature(backbone->dim());
    if (!narrowed.ok() || frame.empty() || !backbone->SetMapOutput("head_features").ok() ||
        !backbone->Extract(frame, feature).ok()) {
      error = "cannot make the head's map";
      return;
    }
    head.emplace(std::move(*narrowed));
    const cv::Mat& m = backbone->feature_map();
    view = {m.ptr<float>(), m.size[1], m.size[2], m.size[3]};
  }
  HeadOnFrame(const HeadOnFrame&) = delete;
  HeadOnFrame& operator=(const HeadOnFrame&) = delete;

  std::string error;
  std::optional<framescope::valuation::Backbone> backbone;
  std::optional<framescope::learning::DetectionHead> head;
  cv::Mat frame;
  framescope::learning::FeatureMapView view;
};

void BM_DetectionHead(benchmark::State& state) {
  const HeadOnFrame h;
  if (!h.error.empty()) {
    state.SkipWithError(h.error.c_str());
    return;
  }
  framescope::learning::HeadScratch scratch;
  const bool gradient = state.range(0) != 0;
  std::vector<double> g(framescope::learning::HeadGradientDim(*h.head));
  std::size_t boxes = 0;
  for (auto _ : state) {
    auto found = h.head->Detect(h.view, h.frame.cols, h.frame.rows, {}, scratch);
    if (gradient)
      framescope::learning::HeadGradient(*h.head, h.view, found, h.frame.cols, h.frame.rows,
                                         scratch, g);
    boxes = found.size();
    benchmark::DoNotOptimize(found.data());
    benchmark::DoNotOptimize(g.data());
  }
  state.counters["boxes"] = static_cast<double>(boxes);
  state.SetItemsProcessed(state.iterations());
}

void BM_HeadGradient(benchmark::State& state) {
  const HeadOnFrame h;
  if (!h.error.empty()) {
    state.SkipWithError(h.error.c_str());
    return;
  }
  framescope::learning::HeadScratch scratch;
  const auto found = h.head->Detect(h.view, h.frame.cols, h.frame.rows, {}, scratch);
  std::vector<double> g(framescope::learning::HeadGradientDim(*h.head));
  // HeadGradient reads the logits and lifted features Detect left in the
  // scratch and writes only its own parts of it, so it can run again.
  for (auto _ : state) {
    framescope::learning::HeadGradient(*h.head, h.view, found, h.frame.cols, h.frame.rows, scratch,
                                       g);
    benchmark::DoNotOptimize(g.data());
  }
  state.counters["boxes"] = static_cast<double>(found.size());
  state.SetItemsProcessed(state.iterations());
}

}  // namespace

BENCHMARK(BM_Backbone)
    ->ArgName("head_map")
    ->Arg(0)
    ->Arg(1)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_DetectionHead)
    ->ArgName("gradient")
    ->Arg(0)
    ->Arg(1)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_HeadGradient)->Unit(benchmark::kMillisecond)->UseRealTime();
