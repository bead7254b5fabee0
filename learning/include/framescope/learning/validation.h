// Validation of a candidate head against the active one (docs/learning.md,
// "Promotion"; the daemon's learning thread and framescope-eval bootstrap):
// both run on the same held-out frames, through the same
// frozen backbone; AP@50 per class (learning/average_precision.h), then the
// mean over the classes that have ground truth, overall and per phase.
// Thread-safety: one thread per `backbone` (the caller owns it).
#pragma once

#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <span>
#include <vector>

#include "framescope/base/status.h"
#include "framescope/learning/head.h"
#include "framescope/learning/manifest.h"
#include "framescope/valuation/backbone.h"

namespace framescope::learning {

struct HeadScores {
  std::map<int, double> ap50;         // class -> AP@50, classes with ground truth only
  std::optional<double> map50;        // mean of ap50; nullopt when no class has ground truth
  std::map<int, double> phase_map50;  // phase -> mean AP@50 on its validation frames
  nlohmann::json ToJson() const;
};

struct ValidationReport {
  int frames = 0;
  HeadScores candidate;
  std::optional<HeadScores> active;  // nullopt when there is no active model
};

// AP@50 of detections against truth, frame by frame (the same index in
// both), per class of `classes` with ground truth, their mean, and the mean
// per phase (phases[i] is frame i's). What Validate computes once it has
// run the heads; the evaluation calls it on detections from cached maps.
HeadScores ScoreDetections(std::span<const std::vector<Box>> detections,
                           std::span<const std::vector<Box>> truth, std::span<const int> phases,
                           const std::vector<int>& classes);

// `frames` are validation lines (others are ignored). `keep_going` is
// called between frames (the caller's heartbeat and stop check): false
// stops with kUnavailable. A frame whose JPEG cannot be read is an error
// that names it.
Result<ValidationReport> Validate(const std::vector<ManifestEntry>& frames,
                                  const DetectionHead& candidate, const DetectionHead* active,
                                  valuation::Backbone& backbone, float score_threshold,
                                  const std::function<bool()>& keep_going);

}  // namespace framescope::learning
