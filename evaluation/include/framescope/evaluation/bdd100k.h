// The paper's own protocol on BDD100K MOT 2020 (section 6, Table 1), for a
// user who has the dataset:
//
//   ROOT/images/track/SPLIT/VIDEO/VIDEO-0000001.jpg ...    the frames
//   ROOT/labels/box_track_20/SPLIT/VIDEO.json             Scalabel frames:
//     [{"name": "VIDEO-0000001.jpg", "videoName": "VIDEO", "frameIndex": 0,
//       "attributes": {"weather": "clear", "scene": "highway",
//                      "timeofday": "daytime"},
//       "labels": [{"category": "car",
//                   "box2d": {"x1": 1, "y1": 2, "x2": 3, "y2": 4}}, ...]}, ...]
//
// Every video of the split is one record. Its scene, weather or time of
// day (the domain's attribute; the first frame that has it) orders the
// records from easy to hard, as the paper's Table 1 reads:
//   scene    highway, residential, city street, then the others (tunnel,
//            parking lot, gas stations), then undefined
//   weather  clear, partly cloudy, overcast, rainy, snowy, foggy, undefined
//   time     daytime, dawn/dusk, night, undefined
// (records of one value in name order). `validation_videos` records are
// held out first, drawn evenly over that order so that they follow the
// whole set's distribution; the rest are split into `phases` groups of
// consecutive records. A held-out record counts for the phase its place in
// the order falls into. Boxes become ground truth with the detector's
// COCO ids: pedestrian and rider 0 (person), bicycle 1, car 2,
// motorcycle 3, bus 5, train 6, truck 7; other categories are dropped.
//
// Errors name the file (and the frame) at fault.
#pragma once

#include <string>
#include <vector>

#include "framescope/base/status.h"
#include "framescope/evaluation/scenario.h"

namespace framescope::scenario {

struct Bdd100kOptions {
  std::string root;
  std::string split = "val";
  std::string domain = "time";  // scene | weather | time
  int phases = 6;
  int validation_videos = 20;
  int max_videos = 0;  // 0: every video of the split (in name order before ordering)
};

struct Bdd100kRecord {
  std::string video;
  std::string attribute;  // the domain's value
  int phase = 0;          // 1-based; for a held-out record, the phase it counts for
};

struct Bdd100kScenario {
  std::vector<Phase> phases;
  std::vector<ValidationSegment> validation;
  std::vector<Bdd100kRecord> records;  // in order, held-out ones included
};

Result<Bdd100kScenario> LoadBdd100k(const Bdd100kOptions& options);

// The detector's COCO id of a BDD100K category, or -1.
int Bdd100kCategoryToCoco(const std::string& category);

}  // namespace framescope::scenario
