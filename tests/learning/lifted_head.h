// A lifted head (a frozen depthwise lift under the linear layer, as the
// pretrained CenterNet head is) made from a version-2 head file, for tests.
#pragma once

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "framescope/learning/head.h"

namespace framescope::learning::testing {

// The lift's tap `tap` (0..8, row-major 3x3) of feature `feature`: fixed,
// distinct values, so a transposed kernel is caught.
inline float LiftTap(int feature, int tap) {
  return 0.1f * static_cast<float>(tap + 1) - 0.05f * static_cast<float>(feature);
}

// classes and `channels` map channels; feature f lifts map channel
// source[f]; weights and biases drawn from `seed`.
inline Result<DetectionHead> LiftedHead(const std::vector<int>& classes, int channels,
                                        const std::vector<int>& source, std::uint64_t seed,
                                        const std::string& encoding, float unit_px = 1,
                                        int input_width = 384, int input_height = 288) {
  const int features = static_cast<int>(source.size());
  const int outputs = static_cast<int>(classes.size()) + DetectionHead::kRegressions;
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> n(0, 0.3f);
  std::vector<float> taps, weights, bias;
  for (int f = 0; f < features; ++f)
    for (int t = 0; t < 9; ++t) taps.push_back(LiftTap(f, t));
  for (int i = 0; i < outputs * features; ++i) weights.push_back(n(rng));
  for (int i = 0; i < outputs; ++i) bias.push_back(n(rng));
  nlohmann::json j = {
      {"format", "framescope-head"},
      {"version", 2},
      {"classes", classes},
      {"channels", channels},
      {"features", features},
      {"box_encoding", encoding},
      {"box_unit_px", unit_px},
      {"lift", {{"source", source}, {"weights", taps}}},
      {"backbone",
       {{"model", "synthetic"},
        {"output", "head_map"},
        {"input_width", input_width},
        {"input_height", input_height}}},
      {"mean", std::vector<float>(static_cast<std::size_t>(features), 0.0f)},
      {"inv_std", std::vector<float>(static_cast<std::size_t>(features), 1.0f)},
      {"bias", bias},
      {"weights", weights},
  };
  char path[] = "/tmp/lifted_head.XXXXXX";
  const int fd = ::mkstemp(path);
  if (fd < 0) return Internal("mkstemp failed");
  ::close(fd);
  std::ofstream(path) << j.dump();
  auto head = DetectionHead::Load(path);
  std::remove(path);
  return head;
}

}  // namespace framescope::learning::testing
