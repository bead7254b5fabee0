// The dataset manifest the daemon hands a trainer (docs/learning.md): JSON
// lines, one labelled frame per line:
//
//   {"frame_id": 17, "image": "/var/lib/framescope/spool/....jpg",
//    "split": "train", "phase": 3, "replay": false, "value": -12.5,
//    "width": 768, "height": 576,
//    "boxes": [{"class": 0, "score": 0.91, "x1": 10, "y1": 20, "x2": 50, "y2": 120}]}
//
// split is "train" or "validation"; a trainer must never learn from
// validation lines (they are there so that a trainer may report on them).
// Reading is strict: every error names the file, the line and the field.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "framescope/base/status.h"
#include "framescope/learning/box.h"

namespace framescope::learning {

enum class Split { kTrain, kValidation };

struct ManifestEntry {
  std::int64_t frame_id = 0;
  std::string image;  // absolute path of the JPEG
  Split split = Split::kTrain;
  int phase = 0;  // 1-based learning phase the frame was labelled in
  bool replay = false;
  double value = 0;  // the frame's value when it was selected
  int width = 0, height = 0;
  std::vector<Box> boxes;
};

std::string FormatManifestLine(const ManifestEntry& e);
Status WriteManifest(const std::string& path, const std::vector<ManifestEntry>& entries);
Result<std::vector<ManifestEntry>> ReadManifest(const std::string& path);

}  // namespace framescope::learning
