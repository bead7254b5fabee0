// The learning loop's rules for model versions (docs/learning.md, "The
// daemon's loop"): where one phase of labelled frames ends and the next
// begins, and whether a validated candidate replaces the active model.
// Pure functions: the learner (daemon/learner.cpp) reads the registry and
// acts on what they decide.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "framescope/store/model_registry.h"

namespace framescope::learning {

// The phase boundaries so far: each retrain covers the labelled frames up
// to its version's last_upload_id, so the distinct ids, ascending, end
// phases 1, 2, ...; the frames labelled after the last one are the next,
// open phase.
std::vector<std::int64_t> PhaseCuts(const std::vector<store::ModelRecord>& versions);

struct Promotion {
  bool promote = false;
  std::string reason;  // for the journal and the registry's note
};

// A candidate that validated with AP@50 `candidate_map50` (empty: the
// validation frames hold no ground truth of the learning classes) against
// the active model's `active_map50` (empty: none to compare, or no active
// model when !has_active). It is promoted unless it loses more than
// `max_regression` (learning.max_regression) or cannot be judged.
Promotion DecidePromotion(std::optional<double> candidate_map50, bool has_active,
                          std::optional<double> active_map50, int validation_frames,
                          double max_regression);

}  // namespace framescope::learning
