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
// The powers are written as products for a = 2, b = 4 (the asserts): the
// head-gradient kernel runs this on every cell of every frame, and powf
// was most of its cost (docs/benchmarks.md).
inline FocalTerm FocalHeat(float z, float y) {
  static_assert(kFocalAlpha == 2.0f && kFocalBeta == 4.0f, "the products below are a = 2, b = 4");
  const float p = std::clamp(1.0f / (1.0f + std::exp(-z)), kFocalProbEps, 1 - kFocalProbEps);
  const float q = 1 - p;
  FocalTerm t;
  if (y >= 1.0f) {
    const float log_p = std::log(p);
    const float q2 = q * q;  // q^a
    t.loss = -q2 * log_p;
    t.grad = kFocalAlpha * p * q2 * log_p - q2 * q;
  } else {
    const float log_q = std::log(q);
    const float a = 1 - y;
    const float neg = (a * a) * (a * a);  // (1-y)^b
    const float p2 = p * p;               // p^a
    t.loss = -neg * p2 * log_q;
    t.grad = -neg * (kFocalAlpha * p2 * q * log_q - p2 * p);
  }
  return t;
}

}  // namespace framescope::learning
