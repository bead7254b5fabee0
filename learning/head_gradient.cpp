#include "framescope/learning/head_gradient.h"

#include "focal_loss.h"
#include "framescope/learning/targets.h"

namespace framescope::learning {

std::size_t HeadGradientDim(const DetectionHead& head) {
  return static_cast<std::size_t>(head.classes()) * static_cast<std::size_t>(head.features());
}

void HeadGradient(const DetectionHead& head, const FeatureMapView& map,
                  std::span<const Box> pseudo_labels, int frame_width, int frame_height,
                  HeadScratch& scratch, std::span<double> out) {
  const int k_count = head.classes();
  const auto cells = static_cast<Eigen::Index>(map.cells());
  const Targets targets =
      EncodeTargets(pseudo_labels, head, map.width, map.height, frame_width, frame_height);
  // grad_z is cells x classes, so each class's column is contiguous and
  // the product below is one dot product per (class, feature) over two
  // contiguous columns: a general product packed all of F (cells x
  // features, 7 MB for centernet-head) for two rows of output.
  scratch.grad_z.resize(cells, k_count);
  for (int k = 0; k < k_count; ++k)
    for (Eigen::Index c = 0; c < cells; ++c)
      scratch.grad_z(c, k) = FocalHeat(scratch.logits(k, c), targets.heat(k, c)).grad;
  // As the trainer (trainer.cpp): dL/dW = (dZ F - (dZ 1) m^T) diag(s), so the
  // standardised features are never formed. F is what Forward read.
  const Eigen::Map<const Eigen::MatrixXf> f =
      head.lifted()
          ? Eigen::Map<const Eigen::MatrixXf>(scratch.lifted.data(), cells, head.features())
          : Eigen::Map<const Eigen::MatrixXf>(map.data, cells, map.channels);
  scratch.gradient.resize(k_count, head.features());
  for (int k = 0; k < k_count; ++k)
    scratch.gradient.row(k).noalias() = scratch.grad_z.col(k).transpose() * f;
  for (int k = 0; k < k_count; ++k) {
    const float row_sum = scratch.grad_z.col(k).sum();
    for (Eigen::Index j = 0; j < scratch.gradient.cols(); ++j) {
      const float g = (scratch.gradient(k, j) - row_sum * head.mean()(j)) * head.inv_std()(j);
      out[static_cast<std::size_t>(k) * static_cast<std::size_t>(head.features()) +
          static_cast<std::size_t>(j)] = static_cast<double>(g);
    }
  }
}

std::vector<Box> DetectWithGradient(const DetectionHead& head, const FeatureMapView& map,
                                    int frame_width, int frame_height, const DecodeOptions& options,
                                    HeadScratch& scratch, std::span<double> gradient) {
  std::vector<Box> boxes = head.Detect(map, frame_width, frame_height, options, scratch);
  if (!gradient.empty() && map.channels == head.channels())
    HeadGradient(head, map, boxes, frame_width, frame_height, scratch, gradient);
  return boxes;
}

}  // namespace framescope::learning
