// The one box type: what the oracle's detector returns, the store keeps
// as labels, a dataset ships as truth and the on-vehicle head detects; and
// the geometry on it (header-only templates, for any type with these
// fields).
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace framescope {

// A box in the pixels of the frame it belongs to (x1 <= x2, y1 <= y2).
struct Box {
  std::int32_t class_id = 0;  // COCO id (0 person, 2 car)
  float score = 1;            // detector confidence; 1 for ground truth
  float x1 = 0, y1 = 0, x2 = 0, y2 = 0;
};

// Intersection over union; 0 when the boxes do not overlap or either is empty.
template <class Box>
float BoxIou(const Box& a, const Box& b) {
  const float iw = std::min(a.x2, b.x2) - std::max(a.x1, b.x1);
  const float ih = std::min(a.y2, b.y2) - std::max(a.y1, b.y1);
  if (iw <= 0 || ih <= 0) return 0;
  const float inter = iw * ih;
  const float uni = (a.x2 - a.x1) * (a.y2 - a.y1) + (b.x2 - b.x1) * (b.y2 - b.y1) - inter;
  return uni > 0 ? inter / uni : 0;
}

// Class-wise greedy NMS in place. REQUIRES: `boxes` best first. Keeps a box
// unless a kept box of its class overlaps it by more than `iou`; stops after
// `max_kept`.
template <class Box>
void ClassWiseNms(std::vector<Box>& boxes, float iou, std::size_t max_kept) {
  std::size_t kept = 0;
  for (std::size_t i = 0; i < boxes.size() && kept < max_kept; ++i) {
    bool keep = true;
    for (std::size_t k = 0; k < kept && keep; ++k)
      keep = !(boxes[k].class_id == boxes[i].class_id && BoxIou(boxes[k], boxes[i]) > iou);
    if (keep) boxes[kept++] = boxes[i];
  }
  boxes.resize(kept);
}

}  // namespace framescope
