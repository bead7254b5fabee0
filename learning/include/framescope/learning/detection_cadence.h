// What the on-vehicle detector tells the event and density baselines
// (valuation/selector.h) about each frame: the head runs on every
// learning.detect_every-th frame; a frame it skips keeps the count of the
// last one and has no change; changes are counted within a camera segment
// only (after a gap, loop or reopen the scene before is not the scene now).
// The daemon's pipeline and the evaluation's arms use this one rule, so the
// baselines select in the evaluation what they would on the vehicle.
//
// Memory: the last detected frame's boxes (at most what the head decodes).
// Thread-safety: one thread.
#pragma once

#include <cstdint>
#include <vector>

#include "framescope/learning/box.h"

namespace framescope::learning {

struct FrameObjects {
  int objects = 0;  // boxes the head found (or, skipped, the last count)
  int changes = 0;  // objects appeared or disappeared since the last detected frame
};

class DetectionCadence {
 public:
  // REQUIRES: detect_every >= 1.
  explicit DetectionCadence(std::int64_t detect_every) : detect_every_(detect_every) {}

  // Whether the head is due on this frame. It stays due until Detected is
  // called: a due frame without a usable head does not use up the turn.
  bool due() const { return countdown_ == 0; }
  // This frame is not the head's turn. REQUIRES: !due().
  void CountDown() { --countdown_; }
  // The head ran on a frame of camera segment `segment` and found `boxes`.
  FrameObjects Detected(std::vector<Box> boxes, std::uint64_t segment);
  // A frame the head did not run on.
  FrameObjects Skipped() const { return {last_objects_, 0}; }

 private:
  std::int64_t detect_every_;
  std::int64_t countdown_ = 0;
  std::vector<Box> previous_;
  std::uint64_t previous_segment_ = ~std::uint64_t{0};  // none yet
  int last_objects_ = 0;
};

}  // namespace framescope::learning
