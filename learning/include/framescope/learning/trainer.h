// Trains a DetectionHead by minibatch Adam on
//   L = focal(heat) + size_weight * L1(log w, log h) + offset_weight * L1(dx, dy)
// (a head with edge-distance boxes: size_weight * L1 of all four distances)
// normalised by the number of objects in the batch (CenterNet: alpha = 2,
// beta = 4; a frame without objects still teaches the background). The
// weights decay by weight_decay (decoupled, AdamW); biases do not.
//
// Deterministic for a seed; its state (weights, moments, step, random
// state) round-trips through SaveCheckpoint/LoadCheckpoint, so a run
// stopped and resumed takes the same steps as one that never stopped.
// Thread-safety: one thread.
#pragma once

#include <random>
#include <span>
#include <string>

#include "framescope/learning/feature_map.h"
#include "framescope/learning/head.h"
#include "framescope/learning/targets.h"

namespace framescope::learning {

struct TrainOptions {
  float learning_rate = 1e-3f;
  int batch = 16;
  float weight_decay = 1e-4f;
  float size_weight = 0.1f;
  float offset_weight = 1.0f;
  std::uint64_t seed = 1;
};

struct Example {
  FeatureMapView map;
  const Targets* targets = nullptr;
};

class HeadTrainer {
 public:
  HeadTrainer(DetectionHead head, TrainOptions options);

  // One step on a batch drawn uniformly without replacement from `examples`
  // (all of them when there are fewer than options.batch). Returns the
  // batch loss before the update.
  double Step(std::span<const Example> examples);
  // The loss over `examples` without updating (for tests and progress).
  double Loss(std::span<const Example> examples) const;
  // The loss over `examples` and its gradient, as Step would use them.
  double Gradient(std::span<const Example> examples, Eigen::MatrixXf& grad_w,
                  Eigen::VectorXf& grad_b) const;

  int step() const { return step_; }
  const DetectionHead& head() const { return head_; }

  Status SaveCheckpoint(const std::string& path) const;
  // The checkpoint must fit the head this trainer was made with (same
  // classes and channels): resuming onto another head is an error.
  Status LoadCheckpoint(const std::string& path);

 private:
  double Accumulate(const Example& e, Eigen::MatrixXf* grad_w, Eigen::VectorXf* grad_b) const;

  DetectionHead head_;
  TrainOptions options_;
  int step_ = 0;
  Eigen::MatrixXf m_w_, v_w_;
  Eigen::VectorXf m_b_, v_b_;
  std::mt19937_64 rng_;
  // Scratch reused across steps.
  mutable HeadScratch scratch_;
  mutable Eigen::MatrixXf grad_z_;
};

}  // namespace framescope::learning
