// The on-vehicle detector's trainable part: a CenterNet-style head that is
// linear in the backbone's stride-16 feature map, per grid cell:
//
//   z(cell) = W * ((f(cell) - mean) .* inv_std) + b        (docs/learning.md)
//
// with K + 4 outputs per cell: one heatmap logit per class of interest
// (sigmoid: "an object of class k is centred in this cell"), then log width
// and log height in cells, then the centre's offset inside the cell (x, y).
// mean and inv_std standardise the channels; they are fixed when the first
// head is made and kept by every warm start, so the head stays affine in
// the features. Its NTK with respect to W, for the frame-averaged output,
// is the Gram of the standardised pooled features: the feature the
// valuation pools is this map (VALUATION.md; the valuation uses unit
// vectors of the unstandardised pool).
//
// Decoding: a cell is a peak of class k when its probability is the largest
// in its 3x3 neighbourhood and >= score_threshold; the box is centred at
// (x + dx, y + dy) cells with size (exp(lw), exp(lh)) cells, scaled to the
// frame; then class-wise NMS at nms_iou; at most max_detections, best first.
//
// Thread-safety: a const DetectionHead may be shared by threads (Detect
// writes only into the caller's scratch).
#pragma once

#include <Eigen/Core>
#include <span>
#include <string>
#include <vector>

#include "framescope/base/status.h"
#include "framescope/learning/box.h"
#include "framescope/learning/feature_map.h"

namespace framescope::learning {

// What a head was trained on: a head only fits the backbone it read.
struct BackboneInfo {
  std::string model;  // file name, relative to the models directory, or absolute
  std::string output;
  int input_width = 0;
  int input_height = 0;
};

struct DecodeOptions {
  float score_threshold = 0.3f;
  float nms_iou = 0.5f;
  int max_detections = 100;
};

class DetectionHead {
 public:
  static constexpr int kRegressions = 4;  // log w, log h, dx, dy
  // Heatmap bias of a fresh head: sigmoid(-2.19) = 0.1 (CenterNet's prior),
  // so the focal loss of the empty background starts small.
  static constexpr float kPriorLogit = -2.19f;

  // A fresh head: zero weights, prior biases, standardisation from `mean`
  // and `stddev` (per channel; a stddev below 1e-3 counts as 1e-3).
  static DetectionHead Fresh(std::vector<int> classes, const Eigen::VectorXf& mean,
                             const Eigen::VectorXf& stddev, BackboneInfo backbone);
  // A fresh head standardised by the mean and standard deviation of each
  // channel over every cell of `maps` (framescope-train's first head).
  // REQUIRES: maps non-empty, all of the same channel count.
  static DetectionHead FreshFromMaps(std::vector<int> classes, std::span<const FeatureMapView> maps,
                                     BackboneInfo backbone);

  // Reads and checks a head file (JSON, docs/learning.md): every error names
  // the file and the field.
  static Result<DetectionHead> Load(const std::string& path);
  // Writes atomically (temporary file, fsync, rename, fsync of the directory).
  Status Save(const std::string& path) const;

  int classes() const { return static_cast<int>(classes_.size()); }
  int outputs() const { return classes() + kRegressions; }
  int channels() const { return static_cast<int>(mean_.size()); }
  const std::vector<int>& class_ids() const { return classes_; }
  const BackboneInfo& backbone() const { return backbone_; }

  // Logits, outputs() x cells (column = cell, row-major over the grid).
  // REQUIRES: map.channels == channels().
  void Forward(const FeatureMapView& map, Eigen::MatrixXf& logits) const;
  // Boxes in the pixels of a frame_width x frame_height frame, best first.
  std::vector<Box> Decode(const Eigen::MatrixXf& logits, int grid_width, int grid_height,
                          int frame_width, int frame_height, const DecodeOptions& options) const;
  // Forward then Decode. A map of another width than channels() (a head
  // made for another backbone) gives no boxes rather than reading out of
  // bounds; callers check channels() when they pair a head with a backbone.
  std::vector<Box> Detect(const FeatureMapView& map, int frame_width, int frame_height,
                          const DecodeOptions& options, Eigen::MatrixXf& scratch) const;

  // The trainer's view: weights (outputs x channels) act on standardised
  // features. After changing them, call Fold() before the next Forward.
  Eigen::MatrixXf& weights() { return weights_; }
  Eigen::VectorXf& bias() { return bias_; }
  const Eigen::MatrixXf& weights() const { return weights_; }
  const Eigen::VectorXf& bias() const { return bias_; }
  const Eigen::VectorXf& mean() const { return mean_; }
  const Eigen::VectorXf& inv_std() const { return inv_std_; }
  // Folds the standardisation into the weights Forward uses, so a frame
  // costs one matrix product and allocates nothing but `logits`.
  void Fold();

 private:
  std::vector<int> classes_;
  BackboneInfo backbone_;
  Eigen::MatrixXf weights_;
  Eigen::VectorXf bias_;
  Eigen::VectorXf mean_;
  Eigen::VectorXf inv_std_;
  Eigen::MatrixXf folded_weights_;  // weights_ * diag(inv_std_)
  Eigen::VectorXf folded_bias_;     // bias_ - folded_weights_ * mean_
};

// Class-wise greedy NMS: keeps the best box and drops same-class boxes with
// IoU > iou against a kept one; input in any order, output best first.
std::vector<Box> Nms(std::vector<Box> boxes, float iou, int max_boxes);

}  // namespace framescope::learning
