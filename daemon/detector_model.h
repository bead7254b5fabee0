// A promoted model version as the valuation thread runs it: immutable once
// built, shared by the learning thread (which builds it) and the valuation
// thread (which runs it) through an atomic shared_ptr.
#pragma once

#include <cstdint>

#include "framescope/learning/head.h"

namespace framescope::daemon {

struct DetectorModel {
  std::int64_t version = 0;  // in the store's models table
  learning::DetectionHead head;
};

}  // namespace framescope::daemon
