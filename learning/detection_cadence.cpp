#include "framescope/learning/detection_cadence.h"

#include <utility>

namespace framescope::learning {

FrameObjects DetectionCadence::Detected(std::vector<Box> boxes, std::uint64_t segment) {
  countdown_ = detect_every_ - 1;
  const int changes = segment == previous_segment_ ? ObjectChanges(previous_, boxes) : 0;
  last_objects_ = static_cast<int>(boxes.size());
  previous_ = std::move(boxes);
  previous_segment_ = segment;
  return {last_objects_, changes};
}

}  // namespace framescope::learning
