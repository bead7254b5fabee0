// AP@IoU per class, all-point interpolated (PASCAL VOC 2010 on, the paper's
// AP@50):
//   1. every detection of the class over the whole set, best score first
//      (ties: earlier frame, then earlier in the frame's list);
//   2. each is a true positive if its best-IoU ground-truth box of that class
//      in the same frame has IoU >= iou and is not yet matched, else a
//      false positive (a second hit on a matched box is a false positive);
//   3. precision is made monotone from the right, and AP is the area under
//      it: sum over recall steps of (r_k - r_{k-1}) * max_{j >= k} p_j.
// A class with no ground truth has no AP (`defined` false), whatever was
// detected: it is left out of means, never counted as 0 or 1.
#pragma once

#include <span>
#include <vector>

#include "framescope/learning/box.h"

namespace framescope::learning {

struct ApResult {
  bool defined = false;
  double ap = 0;
  int ground_truth = 0;
  int detections = 0;
  int true_positives = 0;
};

// detections[f] and truth[f] are frame f's boxes; sizes must match (else the
// shorter is used).
ApResult AveragePrecision(std::span<const std::vector<Box>> detections,
                          std::span<const std::vector<Box>> truth, int class_id, float iou = 0.5f);

}  // namespace framescope::learning
