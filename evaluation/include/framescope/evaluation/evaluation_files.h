// The files an evaluation keeps besides results.csv, so that `merge` and
// the report can recompute anything from many runs' directories:
//   validation.json        the held-out frames (phase, segment, frame) and
//                          their ground truth, with where it came from
//   arms/SLUG/detections.json  one arm's last head's boxes on those frames,
//                          in the same order
#pragma once

#include <string>
#include <vector>

#include "framescope/base/status.h"
#include "framescope/evaluation/prepared_scenario.h"
#include "framescope/evaluation/scenario.h"
#include "framescope/learning/box.h"

namespace framescope::evaluation {

struct ValidationSet {
  std::string scenario;
  std::string truth_source;  // "oracle" or "dataset"
  std::string oracle_version;
  std::string reference;              // scenario.reference
  std::uint64_t pixel_seed = 0;       // PrepareOptions::pixel_seed
  std::string train_labels = "sent";  // PrepareOptions::labels (TrainLabelsName)
  std::int64_t block_frames = 300;    // the scenario's selection.block_frames
  std::vector<int> classes;
  std::vector<std::string> phase_names;
  std::vector<int> phases;  // per frame, 1-based
  std::vector<int> units;   // per frame: its run of consecutive held-out frames
  std::vector<std::vector<learning::Box>> truth;
};

// The class column names of a scenario (its learning.classes).
std::vector<std::string> ClassNames(const scenario::Scenario& scenario);

Status WriteValidation(const std::string& path, const scenario::Scenario& scenario,
                       const PreparedScenario& prepared);
Result<ValidationSet> ReadValidation(const std::string& path);

Status WriteDetections(const std::string& path,
                       const std::vector<std::vector<learning::Box>>& detections);
Result<std::vector<std::vector<learning::Box>>> ReadDetections(const std::string& path);

}  // namespace framescope::evaluation
