// BM_HeadTrainerStep/lifted:{0,1}/negative_cells:{0,512}: one training
// step (a batch of 16 frames: forward, focal + L1 loss, gradient, Adam) of
// the on-vehicle head at the default backbone's sizes, what a retrain's
// time is made of:
//   lifted:0  a plain head on the stride-16 map (528 channels, 18 x 24 cells)
//   lifted:1  the pretrained CenterNet head on the stride-4 map (128
//             channels lifted to 256 features, 72 x 96 cells)
//   negative_cells  background cells a step reads per frame (0: all; the
//             default 512 reads all 432 of the stride-16 map's)
// The maps are random (the cost does not depend on their values); each frame
// has three objects of each class.
#include <benchmark/benchmark.h>

#include <optional>
#include <random>

#include "framescope/learning/head.h"
#include "framescope/learning/targets.h"
#include "framescope/learning/trainer.h"

namespace {

using framescope::learning::Box;
using framescope::learning::DetectionHead;

void BM_HeadTrainerStep(benchmark::State& state) {
  const bool lifted = state.range(0) != 0;
  std::optional<DetectionHead> head;
  int channels = 528, grid_h = 18, grid_w = 24;
  if (lifted) {
    auto loaded =
        DetectionHead::Load(std::string(FRAMESCOPE_MODELS_DIR) + "/centernet-head/head.json");
    if (!loaded.ok()) {
      state.SkipWithError(loaded.status().message().c_str());
      return;
    }
    head = *loaded->WithClasses({0, 2});
    channels = 128;
    grid_h = 72;
    grid_w = 96;
  } else {
    head = DetectionHead::Fresh({0, 2}, Eigen::VectorXf::Zero(528), Eigen::VectorXf::Ones(528),
                                {"centernet-backbone.onnx", "feature_map", 384, 288});
  }
  constexpr int kFrames = 16;
  std::mt19937_64 rng(1);
  std::normal_distribution<float> noise(0, 1);
  std::vector<std::vector<float>> maps(kFrames);
  std::vector<framescope::learning::Targets> targets(kFrames);
  std::vector<framescope::learning::Example> examples;
  for (int f = 0; f < kFrames; ++f) {
    maps[f].resize(static_cast<std::size_t>(channels) * grid_h * grid_w);
    for (auto& v : maps[f]) v = noise(rng);
    std::vector<Box> boxes;
    for (int i = 0; i < 6; ++i) {
      const float x = 100.0f * static_cast<float>(i + 1), y = 80.0f + 50.0f * static_cast<float>(i);
      boxes.push_back({i % 2 ? 2 : 0, 1, x, y, x + 60, y + 90});
    }
    targets[f] = framescope::learning::EncodeTargets(boxes, *head, grid_w, grid_h, 768, 576);
    examples.push_back({{maps[f].data(), channels, grid_h, grid_w}, &targets[f]});
  }
  framescope::learning::TrainOptions options;
  options.negative_cells = static_cast<int>(state.range(1));
  framescope::learning::HeadTrainer trainer(*head, options);
  for (auto _ : state) benchmark::DoNotOptimize(trainer.Step(examples));
  state.SetItemsProcessed(state.iterations());
}

}  // namespace

BENCHMARK(BM_HeadTrainerStep)
    ->ArgNames({"lifted", "negative_cells"})
    ->Args({0, 0})
    ->Args({1, 0})
    ->Args({1, 512})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
