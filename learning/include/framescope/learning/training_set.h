// The data of one retrain (docs/valuation.md, "Replay", paper section
// 6), from the labelled frames of every phase so far:
//   validation  every phase's evenly spaced validation_share, held out for
//               good (the same frames each time: EvenlySpaced is a pure
//               function of the phase's frame count, and once retention has
//               marked a phase, its marks say which)
//   new         the rest of the new phase (at most
//               max_train_frames * (1 - replay_share), evenly thinned)
//   replay      ReplayTotal(new, replay_share) frames from phases i < p,
//               split by gamma^(p-i) (ReplayCounts), each phase's share
//               drawn by PickReplay from its training frames by value
// Frames whose JPEG is gone or unreadable are left out and counted.
// Only boxes of `classes` go into the manifest.
#pragma once

#include <cstdint>
#include <random>
#include <vector>

#include "framescope/config/config.h"
#include "framescope/learning/manifest.h"
#include "framescope/store/model_registry.h"

namespace framescope::learning {

struct Phase {
  int number = 0;                           // 1-based
  std::vector<store::LabeledFrame> frames;  // oldest first
  // Retention marked the phase (pipeline/include/framescope/pipeline/retention.h): its held-out
  // frames are the ones marked kValidation, whatever has been evicted since.
  bool marked = false;
};

struct TrainingSet {
  std::vector<ManifestEntry> entries;  // train lines first, then validation
  int new_frames = 0;
  int replay_frames = 0;
  int validation_frames = 0;
  int unreadable_frames = 0;
};

// `phases` are 1..p in order; the last is the new phase p.
TrainingSet BuildTrainingSet(const std::vector<Phase>& phases, const config::LearningConfig& config,
                             std::mt19937_64& rng);

}  // namespace framescope::learning
