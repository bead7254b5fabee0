#include "framescope/learning/box.h"

#include "framescope/base/boxes.h"

namespace framescope::learning {

float Iou(const Box& a, const Box& b) {
  return BoxIou(a, b);
}

}  // namespace framescope::learning
