// One arm of an evaluation: a method at a rate with a seed, through every
// phase of a prepared scenario, with the daemon's own parts:
//
//   stream   each phase's frames in order through valuation::TemporalScorer
//            (the method's valuation keys) and valuation::MakeSelector (its
//            policy at the rate; a fresh selector per phase, flushed at the
//            phase's end, so every phase is selected at the rate); event and
//            density read the arm's current head on each frame, as the
//            daemon's valuation thread does
//   label    the selected frames get the oracle's labels (prepared: cached
//            per frame content)
//   retrain  daemon::BuildTrainingSet (new frames, replay by gamma and by
//            value) on every phase so far, then the head trained from the
//            current one by framescope-train's trainer for learning.steps
//   validate the new head on every held-out frame of every phase
//            (learning::ScoreDetections, as the daemon's promotion does)
//
// The new head is always taken (the paper's protocol); the daemon's
// max_regression guard is not applied, so forgetting shows in the rows.
// Thread-safety: RunArm only reads `prepared`; arms may run in parallel.
#pragma once

#include <string>
#include <vector>

#include "framescope/evaluation/prepared_scenario.h"
#include "framescope/evaluation/results.h"
#include "framescope/evaluation/scenario.h"
#include "framescope/learning/box.h"

namespace framescope::evaluation {

struct ArmSpec {
  scenario::Method method;
  double rate = 0.1;
  std::int64_t seed = 1;
  std::string Slug() const;  // "framescope-value_kappa-0.5_r0.1_s1": a file name
};

struct ArmResult {
  std::vector<ResultRow> rows;  // one per phase
  // After the last phase: the head's boxes on every held-out frame, phases
  // in order (the paired bootstrap resamples these).
  std::vector<std::vector<learning::Box>> final_detections;
};

// `arm_dir` receives the head after each phase (head-pN.json).
Result<ArmResult> RunArm(const scenario::Scenario& scenario, const PreparedScenario& prepared,
                         const ArmSpec& arm, const std::string& arm_dir);

}  // namespace framescope::evaluation
