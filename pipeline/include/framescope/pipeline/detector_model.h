// A promoted model version as the valuation thread runs it: immutable once
// built, shared by the learning thread (which builds it) and the valuation
// thread (which runs it) through an atomic shared_ptr.
#pragma once

#include <cstdint>
#include <string>

#include "framescope/base/status.h"
#include "framescope/config/config.h"
#include "framescope/learning/head.h"

namespace framescope::pipeline {

struct DetectorModel {
  std::int64_t version = 0;  // in the store's models table
  learning::DetectionHead head;
};

// learning.head's head.json (relative: in `models_dir`), narrowed to
// learning.classes when it has them all (a COCO head has all 80; a head
// from bootstrap keeps its own). The learner imports it as the first
// version; the valuation thread sizes the head-gradient kernel from it.
// Errors name learning.head.
Result<learning::DetectionHead> ReadInitialHead(const config::LearningConfig& learning,
                                                const std::string& models_dir);

}  // namespace framescope::pipeline
