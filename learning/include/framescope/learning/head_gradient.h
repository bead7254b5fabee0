// The head-gradient kernel feature (valuation.kernel = "head-gradient",
// docs/valuation-notes.md, "The head-gradient kernel"): what retraining on a
// frame would change in the on-vehicle head, if the frame's labels were what
// the head itself sees in it.
//
// For one frame: the pseudo-labels are the head's own detections; their
// CenterNet targets (targets.h) and the trainer's focal heatmap loss
// (trainer.h) give dL/dz per cell and class; the feature is dL/dW for the
// heatmap rows of W, the part of the head a label of this frame moves:
//
//   G[k, :] = sum over cells c of dL/dz_k(c) * x(c),   x = (g - mean) .* inv_std
//
// (x is the standardised feature the linear part reads, head.h), laid out
// row-major, classes() x features() values. The head is linear in x, so this
// is the per-frame loss gradient in closed form: one classes x cells x
// features product after the forward pass the daemon already runs. Unlike
// the pooled backbone feature it depends on the head's predictions: a frame
// the head is sure of (confident detections, clear background) has a small,
// nearly fixed gradient; one with objects the head half sees has a large one
// pointing at them (BADGE's idea, Ash et al., ICLR 2020, per cell and class).
//
// Thread-safety: as DetectionHead::Forward (writes only the caller's scratch).
#pragma once

#include <cstddef>
#include <span>
#include <vector>

#include "framescope/learning/box.h"
#include "framescope/learning/feature_map.h"
#include "framescope/learning/head.h"

namespace framescope::learning {

// classes() * features(): the feature's width for `head`.
std::size_t HeadGradientDim(const DetectionHead& head);

// REQUIRES: the last call on `scratch` was head.Forward(map, scratch) or
// head.Detect(map, ...) (its logits, and a lifted head's features, are
// read from it); map.channels == head.channels(); out.size() ==
// HeadGradientDim(head). `pseudo_labels` are boxes in the pixels of a
// frame_width x frame_height frame (Detect's output). Writes G into out.
void HeadGradient(const DetectionHead& head, const FeatureMapView& map,
                  std::span<const Box> pseudo_labels, int frame_width, int frame_height,
                  HeadScratch& scratch, std::span<double> out);

// One pass of the head over a frame's map, as the daemon's valuation stage
// and the evaluation's arms both run it: the head's detections (Detect at
// `options`) and, when `gradient` is not empty, HeadGradient at those
// detections into it. A map whose channels are not head.channels() gives no
// boxes and leaves `gradient` untouched. REQUIRES: gradient is empty or
// HeadGradientDim(head) long.
std::vector<Box> DetectWithGradient(const DetectionHead& head, const FeatureMapView& map,
                                    int frame_width, int frame_height, const DecodeOptions& options,
                                    HeadScratch& scratch, std::span<double> gradient);

}  // namespace framescope::learning
