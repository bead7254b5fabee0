// Photometric conditions applied to frames (docs/conditions.md): the
// project's own "dusk", "fog" and the like, built from a chain of simple,
// documented steps, so that a test or an evaluation scenario can shift the
// domain of real footage on purpose.
//
// Syntax: steps separated by commas, each "name:value", applied in order:
//   gain:G      every channel times G (G > 0)                     gain:0.45
//   gamma:Y     255 * (p / 255)^Y; Y > 1 darkens the mid-tones    gamma:1.6
//   noise:S     additive Gaussian noise, sigma S grey levels       noise:10
//   haze:A      contrast towards grey 180: p * (1 - A) + 180 * A  haze:0.6
//   blur:S      Gaussian blur, sigma S pixels                      blur:1.5
//   jpeg:Q      JPEG re-encode at quality Q (1..100)               jpeg:30
//   tint:B/G/R  per-channel gains (OpenCV's BGR order)             tint:1.1/1/0.8
//   rain:D      D bright streaks per 10,000 pixels, 1 px wide, 8 to
//               20 px long, slanting 15 degrees, +70 grey levels     rain:4
//   crop:X/Y/W/H  the region at X, Y of size W x H, each a fraction
//               of the frame (the frame gets smaller)           crop:0.5/0/0.5/1
//   flip:h|v    mirror left-right (h) or top-bottom (v)            flip:h
// Results saturate to 0..255. Noise and rain come from the caller's
// generator, so a chain applied with the same seed gives the same frames.
// Thread-safety: a const Transform may be shared; Apply uses only its
// arguments.
#pragma once

#include <opencv2/core/mat.hpp>
#include <random>
#include <string>
#include <vector>

#include "framescope/base/status.h"

namespace framescope::scenario {

class Transform {
 public:
  // Errors name the step and what it needs: "transform 'gamma:x' (step 2):
  // gamma needs a number > 0". An empty string is the identity.
  static Result<Transform> Parse(const std::string& text);

  // REQUIRES: bgr is 8-bit, 3 channels. In place.
  Status Apply(cv::Mat& bgr, std::mt19937_64& rng) const;
  bool identity() const { return steps_.empty(); }
  // The chain's geometric steps only (crop, flip), in order: the frame as
  // the scene would look without the condition (ground truth is taken on it).
  Transform Geometric() const;
  const std::string& text() const { return text_; }

 private:
  enum class Kind { kGain, kGamma, kNoise, kHaze, kBlur, kJpeg, kTint, kRain, kCrop, kFlip };
  struct Step {
    Kind kind;
    double value[4];
  };
  std::vector<Step> steps_;
  std::string text_;
};

}  // namespace framescope::scenario
