// The on-vehicle detector's trainable part: a CenterNet-style head that is
// linear, per grid cell, in features of a frozen backbone map
// (docs/learning.md):
//
//   z(cell) = W * ((g(cell) - mean) .* inv_std) + b
//
// where g is the map itself, or its frozen depthwise lift: each lifted
// feature is a 3x3 depthwise convolution (zero padding) of one map channel.
// The lift is how a pretrained CenterNet's output layers fit this form:
// their separable convolutions are a depthwise 3x3 (frozen here) followed
// by a pointwise layer (W), so a head imported from them is that detector's
// own head, and retraining adapts its last layer.
//
// The outputs per cell are K heatmap logits, one per class of interest
// (sigmoid: "an object of class k is centred in this cell"), then four box
// outputs in one of two encodings (BoxEncoding). mean and inv_std
// standardise the features; they are fixed when a head is made and kept by
// every warm start, so the head stays affine in them.
//
// Decoding: a cell is a peak of class k when its probability is the largest
// in its 3x3 neighbourhood and >= score_threshold; its box comes from the
// four box outputs at that cell, scaled to the frame; then class-wise NMS at
// nms_iou; at most max_detections, best first.
//
// Thread-safety: a const DetectionHead may be shared by threads (Forward
// and Detect write only into the caller's HeadScratch).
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
  std::string model;   // file name, relative to the models directory, or absolute
  std::string output;  // the map the head reads (it need not be the pooled output)
  int input_width = 0;
  int input_height = 0;
};

// How the four box outputs of a cell encode its box.
enum class BoxEncoding {
  // log width and log height in cells, then the centre's offset inside the
  // cell (x, y): framescope's own heads.
  kLogSizeOffset,
  // distances from the cell's corner point (x * stride, y * stride) to the
  // box's left, top, right and bottom edges, in units of box_unit_px input
  // pixels: CenterNet-MobileNetV3's `wh` output (its unit is 16 pixels).
  kEdgeDistances,
};

// "log-size-offset", "edge-distances" (the head file's `box_encoding`).
const char* BoxEncodingName(BoxEncoding e);

struct DecodeOptions {
  float score_threshold = 0.3f;
  float nms_iou = 0.5f;
  int max_detections = 100;
};

// A caller's buffers for Forward and Detect, reused across frames.
struct HeadScratch {
  Eigen::MatrixXf logits;    // outputs x cells
  Eigen::MatrixXf lifted;    // cells x features (lifted heads only)
  Eigen::MatrixXf gathered;  // cells.size() x features (ForwardAt)
  Eigen::MatrixXf grad_z;    // cells x classes (head_gradient.h)
  Eigen::MatrixXf gradient;  // classes x features (head_gradient.h)
};

class DetectionHead {
 public:
  static constexpr int kRegressions = 4;  // the box outputs
  static constexpr int kLiftKernel = 3;   // the lift's depthwise kernel, 3x3
  // Heatmap bias of a fresh head: sigmoid(-2.19) = 0.1 (CenterNet's prior),
  // so the focal loss of the empty background starts small.
  static constexpr float kPriorLogit = -2.19f;

  // A fresh head: zero weights, prior biases, standardisation from `mean`
  // and `stddev` (per channel; a stddev below 1e-3 counts as 1e-3), no
  // lift, log-size-offset boxes.
  static DetectionHead Fresh(std::vector<int> classes, const Eigen::VectorXf& mean,
                             const Eigen::VectorXf& stddev, BackboneInfo backbone);
  // A fresh head standardised by the mean and standard deviation of each
  // channel over every cell of `maps` (framescope-train's first head).
  // REQUIRES: maps non-empty, all of the same channel count.
  static DetectionHead FreshFromMaps(std::vector<int> classes, std::span<const FeatureMapView> maps,
                                     BackboneInfo backbone);

  // Reads and checks a head file (JSON, docs/learning.md; versions 1 and
  // 2): every error names the file and the field.
  static Result<DetectionHead> Load(const std::string& path);
  // Writes atomically (temporary file, fsync, rename, fsync of the directory).
  Status Save(const std::string& path) const;

  // The same head for `classes` only, in that order (their heatmap rows,
  // the box rows unchanged): how a head pretrained on COCO's 80 classes
  // becomes the vehicle's. A class this head lacks is an error naming it.
  Result<DetectionHead> WithClasses(const std::vector<int>& classes) const;

  int classes() const { return static_cast<int>(classes_.size()); }
  int outputs() const { return classes() + kRegressions; }
  // Channels of the map it reads.
  int channels() const { return map_channels_; }
  // Features the linear part reads per cell: channels(), or the lift's.
  int features() const { return static_cast<int>(mean_.size()); }
  bool lifted() const { return lift_weights_.size() > 0; }
  const std::vector<int>& class_ids() const { return classes_; }
  const BackboneInfo& backbone() const { return backbone_; }
  BoxEncoding box_encoding() const { return box_encoding_; }
  float box_unit_px() const { return box_unit_px_; }

  // The features the linear part reads, cells x features(), column-major:
  // for a lifted head they are computed into scratch.lifted; otherwise the
  // map itself. REQUIRES: map.channels == channels().
  Eigen::Map<const Eigen::MatrixXf> Features(const FeatureMapView& map, HeadScratch& scratch) const;
  // Logits into scratch.logits, outputs() x cells (column = cell,
  // row-major over the grid). REQUIRES: map.channels == channels().
  void Forward(const FeatureMapView& map, HeadScratch& scratch) const;
  // Forward at the given cells only: their features into scratch.gathered
  // (row j = cells[j]; what Features holds in that row) and their logits
  // into scratch.logits, outputs() x cells.size(). The cost is
  // proportional to cells.size(): the trainer's sampled cells
  // (trainer.h). REQUIRES: map.channels == channels(), each cell in
  // [0, map.cells()).
  void ForwardAt(const FeatureMapView& map, std::span<const int> cells, HeadScratch& scratch) const;
  // Boxes in the pixels of a frame_width x frame_height frame, best first.
  std::vector<Box> Decode(const Eigen::MatrixXf& logits, int grid_width, int grid_height,
                          int frame_width, int frame_height, const DecodeOptions& options) const;
  // Forward then Decode. A map of another width than channels() (a head
  // made for another backbone) gives no boxes rather than reading out of
  // bounds; callers check channels() when they pair a head with a backbone.
  std::vector<Box> Detect(const FeatureMapView& map, int frame_width, int frame_height,
                          const DecodeOptions& options, HeadScratch& scratch) const;

  // The trainer's view: weights (outputs x features) act on standardised
  // features. After changing them, call Fold() before the next Forward.
  Eigen::MatrixXf& weights() { return weights_; }
  Eigen::VectorXf& bias() { return bias_; }
  const Eigen::MatrixXf& weights() const { return weights_; }
  const Eigen::VectorXf& bias() const { return bias_; }
  const Eigen::VectorXf& mean() const { return mean_; }
  const Eigen::VectorXf& inv_std() const { return inv_std_; }
  // Folds the standardisation into the weights Forward uses, so a frame
  // costs one matrix product and allocates nothing but the scratch.
  void Fold();

 private:
  void Lift(const FeatureMapView& map, Eigen::MatrixXf& lifted) const;
  void FeaturesAt(const FeatureMapView& map, std::span<const int> cells,
                  Eigen::MatrixXf& out) const;

  std::vector<int> classes_;
  BackboneInfo backbone_;
  BoxEncoding box_encoding_ = BoxEncoding::kLogSizeOffset;
  float box_unit_px_ = 1;
  int map_channels_ = 0;
  // The frozen lift: feature f is the 3x3 depthwise convolution of map
  // channel lift_source_[f] with lift_weights_.row(f) (row-major taps).
  // Empty for a head on the map itself.
  std::vector<int> lift_source_;
  Eigen::MatrixXf lift_weights_;  // features x 9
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
