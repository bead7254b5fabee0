// The heatmap term of the trainer's loss, for one cell and class: CenterNet's
// focal loss (Zhou et al., "Objects as Points", 2019) with alpha = 2 and
// beta = 4, and its derivative in the logit. Shared by the trainer and the
// head-gradient kernel (head_gradient.h), so the valuation's gradient is the
// trainer's. Internal to learning/.
#pragma once

#include <algorithm>
#include <cmath>

namespace framescope::learning {

inline constexpr float kFocalAlpha = 2.0f;  // focal exponent on the probability
inline constexpr float kFocalBeta = 4.0f;   // down-weighting of negatives near a centre
inline constexpr float kFocalProbEps = 1e-6f;

struct FocalTerm {
  float loss = 0;
  float grad = 0;  // d loss / d logit
};

// Positives (y = 1): -(1-p)^a log p; negatives: -(1-y)^b p^a log(1-p);
// p = sigmoid(z), clamped away from 0 and 1, and d/dz through p' = p (1 - p).
inline FocalTerm FocalHeat(float z, float y) {
  const float p = std::clamp(1.0f / (1.0f + std::exp(-z)), kFocalProbEps, 1 - kFocalProbEps);
  FocalTerm t;
  if (y >= 1.0f) {
    const float q = 1 - p;
    t.loss = -std::pow(q, kFocalAlpha) * std::log(p);
    t.grad =
        kFocalAlpha * p * std::pow(q, kFocalAlpha) * std::log(p) - std::pow(q, kFocalAlpha + 1);
  } else {
    const float neg = std::pow(1 - y, kFocalBeta);
    t.loss = -neg * std::pow(p, kFocalAlpha) * std::log(1 - p);
    t.grad = -neg * (kFocalAlpha * std::pow(p, kFocalAlpha) * (1 - p) * std::log(1 - p) -
                     std::pow(p, kFocalAlpha + 1));
  }
  return t;
}

}  // namespace framescope::learning
