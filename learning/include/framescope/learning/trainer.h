// Trains a DetectionHead by minibatch Adam on
//   L = focal(heat) + size_weight * L1(log w, log h) + offset_weight * L1(dx, dy)
// (a head with edge-distance boxes: size_weight * L1 of all four distances)
// normalised by the number of objects in the batch (CenterNet: alpha = 2,
// beta = 4; a frame without objects still teaches the background). The
// weights decay by weight_decay (decoupled, AdamW); biases do not.
//
// Background sampling: a step reads every cell near an object (heat > 0 in
// some class) and, when a frame has more than negative_cells background
// cells, a uniform sample of negative_cells of them, each weighted by
// background / negative_cells. The gradient is then an unbiased estimate
// of the whole frame's, at a cost proportional to the cells read: on the
// stride-4 map (6,912 cells at 384 x 288) the step is about ten times
// cheaper (docs/learning.md, "Training budget"). Loss and Gradient read
// every cell.
//
// Deterministic for a seed; its state (weights, moments, step, random
// state) round-trips through SaveCheckpoint/LoadCheckpoint, so a run
// stopped and resumed takes the same steps as one that never stopped.
// Thread-safety: one thread.
#pragma once

#include <random>
#include <span>
#include <string>
#include <vector>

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
  // Background cells a step reads per frame; 0: every cell.
  int negative_cells = 0;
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
  // The loss over `examples` and its gradient over every cell.
  double Gradient(std::span<const Example> examples, Eigen::MatrixXf& grad_w,
                  Eigen::VectorXf& grad_b) const;
  // The same with the background sampled as Step samples it, drawing from
  // `rng` (tests check that it is unbiased).
  double SampledGradient(std::span<const Example> examples, Eigen::MatrixXf& grad_w,
                         Eigen::VectorXf& grad_b, std::mt19937_64& rng) const;

  int step() const { return step_; }
  const DetectionHead& head() const { return head_; }

  Status SaveCheckpoint(const std::string& path) const;
  // The checkpoint must fit the head this trainer was made with (same
  // classes and channels): resuming onto another head is an error.
  Status LoadCheckpoint(const std::string& path);

 private:
  // One frame's loss, and its gradient added to grad_w/grad_b when they
  // are set; background sampled from `sample` when it is set.
  double Accumulate(const Example& e, Eigen::MatrixXf* grad_w, Eigen::VectorXf* grad_b,
                    std::mt19937_64* sample) const;
  double GradientOf(std::span<const Example> examples, Eigen::MatrixXf& grad_w,
                    Eigen::VectorXf& grad_b, std::mt19937_64* sample) const;

  DetectionHead head_;
  TrainOptions options_;
  int step_ = 0;
  Eigen::MatrixXf m_w_, v_w_;
  Eigen::VectorXf m_b_, v_b_;
  std::mt19937_64 rng_;
  // Scratch reused across steps.
  mutable HeadScratch scratch_;
  mutable Eigen::MatrixXf grad_z_;
  mutable std::vector<int> cells_, background_;  // a sampled step's cells
};

}  // namespace framescope::learning
