// A labelled or detected box, in the pixels of the frame it belongs to.
#pragma once

#include <cstdint>
#include <span>

namespace framescope::learning {

struct Box {
  std::int32_t class_id = 0;  // COCO id (0 person, 2 car)
  float score = 1;            // detector confidence; 1 for ground truth
  float x1 = 0, y1 = 0, x2 = 0, y2 = 0;
};

// Intersection over union; 0 when either box is empty.
float Iou(const Box& a, const Box& b);

// Objects that appeared or disappeared between two frames' detections (the
// event baseline's input): boxes of `after` matched greedily, best IoU
// first, to unmatched boxes of the same class in `before` with IoU >= iou;
// the unmatched of both sides count. Identical lists give 0.
int ObjectChanges(std::span<const Box> before, std::span<const Box> after, float iou = 0.5f);

}  // namespace framescope::learning
