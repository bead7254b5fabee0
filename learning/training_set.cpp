#include "framescope/learning/training_set.h"

#include <algorithm>
#include <unordered_set>

#include "framescope/base/jpeg_size.h"
#include "framescope/learning/replay.h"

namespace framescope::learning {
namespace {

// The entry for a frame, or false when its JPEG cannot be read.
bool Entry(const store::LabeledFrame& f, int phase, learning::Split split, bool replay,
           const std::vector<std::int64_t>& classes, learning::ManifestEntry& e) {
  auto size = JpegFileSize(f.jpeg_path);
  if (!size.ok()) return false;
  e = {};
  e.frame_id = f.id;
  e.image = f.jpeg_path;
  e.split = split;
  e.phase = phase;
  e.replay = replay;
  e.value = f.value;
  e.width = size->width;
  e.height = size->height;
  for (const store::Label& l : f.labels) {
    if (std::find(classes.begin(), classes.end(), l.class_id) == classes.end()) continue;
    e.boxes.push_back(l);
  }
  return true;
}

}  // namespace

TrainingSet BuildTrainingSet(const std::vector<Phase>& phases, const config::LearningConfig& config,
                             std::mt19937_64& rng) {
  TrainingSet set;
  if (phases.empty()) return set;
  const int p = phases.back().number;
  std::vector<learning::ManifestEntry> validation;
  // Per phase: which frames are held out, which may be trained on.
  std::vector<std::vector<const store::LabeledFrame*>> trainable(phases.size());
  for (std::size_t k = 0; k < phases.size(); ++k) {
    const auto& frames = phases[k].frames;
    std::unordered_set<std::size_t> held_set;
    if (phases[k].marked) {
      for (std::size_t i = 0; i < frames.size(); ++i)
        if (frames[i].keep == store::Keep::kValidation) held_set.insert(i);
    } else {
      const auto held = learning::EvenlySpaced(frames.size(), config.validation_share);
      held_set.insert(held.begin(), held.end());
    }
    for (std::size_t i = 0; i < frames.size(); ++i) {
      if (!held_set.count(i)) {
        trainable[k].push_back(&frames[i]);
        continue;
      }
      learning::ManifestEntry e;
      if (Entry(frames[i], phases[k].number, learning::Split::kValidation, false, config.classes,
                e))
        validation.push_back(std::move(e));
      else
        ++set.unreadable_frames;
    }
  }

  // The new phase, thinned evenly when it exceeds its part of the cap.
  const auto cap_new = static_cast<std::size_t>(
      std::max(1.0, static_cast<double>(config.max_train_frames) * (1 - config.replay_share)));
  auto& fresh = trainable.back();
  std::vector<const store::LabeledFrame*> chosen;
  if (fresh.size() > cap_new) {
    for (std::size_t i = 0; i < cap_new; ++i) chosen.push_back(fresh[i * fresh.size() / cap_new]);
  } else {
    chosen = fresh;
  }
  for (const auto* f : chosen) {
    learning::ManifestEntry e;
    if (Entry(*f, p, learning::Split::kTrain, false, config.classes, e)) {
      set.entries.push_back(std::move(e));
      ++set.new_frames;
    } else {
      ++set.unreadable_frames;
    }
  }

  // Replay from the earlier phases.
  if (phases.size() > 1 && config.replay_share > 0) {
    const int total = learning::ReplayTotal(set.new_frames, config.replay_share);
    const auto counts = learning::ReplayCounts(p, config.replay_gamma, total);
    for (std::size_t k = 0; k + 1 < phases.size(); ++k) {
      // ReplayCounts indexes phases 1..p-1; a phase without labels (none
      // stored for it) simply gives fewer frames.
      const int number = phases[k].number;
      if (number < 1 || number > static_cast<int>(counts.size())) continue;
      std::vector<learning::ReplayCandidate> candidates;
      for (const auto* f : trainable[k]) candidates.push_back({f->id, f->value});
      const auto picks = learning::PickReplay(candidates, counts[number - 1], rng);
      std::unordered_set<std::int64_t> picked(picks.begin(), picks.end());
      for (const auto* f : trainable[k]) {
        if (!picked.count(f->id)) continue;
        learning::ManifestEntry e;
        if (Entry(*f, number, learning::Split::kTrain, true, config.classes, e)) {
          set.entries.push_back(std::move(e));
          ++set.replay_frames;
        } else {
          ++set.unreadable_frames;
        }
      }
    }
  }
  set.validation_frames = static_cast<int>(validation.size());
  for (auto& e : validation) set.entries.push_back(std::move(e));
  return set;
}

}  // namespace framescope::learning
