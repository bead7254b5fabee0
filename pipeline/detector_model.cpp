#include "framescope/pipeline/detector_model.h"

#include "framescope/valuation/backbone.h"

namespace framescope::pipeline {

Result<learning::DetectionHead> ReadInitialHead(const config::LearningConfig& learning,
                                                const std::string& models_dir) {
  auto head = learning::DetectionHead::Load(valuation::ResolveModelPath(learning.head, models_dir) +
                                            "/head.json");
  if (!head.ok())
    return InvalidArgument("learning.head = \"" + learning.head + "\": " + head.status().message());
  const std::vector<int> classes(learning.classes.begin(), learning.classes.end());
  if (auto narrowed = head->WithClasses(classes); narrowed.ok()) return narrowed;
  return head;
}

}  // namespace framescope::pipeline
