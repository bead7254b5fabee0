// Boxes as the on-vehicle head sees them: the project's one box type
// (base/boxes.h) and what changes between two frames' detections.
#pragma once

#include <span>

#include "framescope/base/boxes.h"

namespace framescope::learning {

using Box = ::framescope::Box;

// Intersection over union; 0 when either box is empty.
float Iou(const Box& a, const Box& b);

// Objects that appeared or disappeared between two frames' detections (the
// event baseline's input): boxes of `after` matched greedily, best IoU
// first, to unmatched boxes of the same class in `before` with IoU >= iou;
// the unmatched of both sides count. Identical lists give 0.
int ObjectChanges(std::span<const Box> before, std::span<const Box> after, float iou = 0.5f);

}  // namespace framescope::learning
