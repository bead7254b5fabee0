// Runs of one scenario under several draws of its noise and rain
// (framescope-eval run --pixel-seed), read as one experiment: OUT/pooled.md
// (docs/evaluation.md, "Pooling draws").
//
// Every draw shares the held-out frames and their truth (the truth is
// labelled before the condition); only the pixels the heads saw differ. So
// the draws' held-out sets are laid end to end, a seed's detections with
// them, and AP@50 is taken over the whole: one observation per held-out
// frame and draw. The interval draws whole held-out runs, each run's frames
// in every draw together (the same footage is one observation however many
// times its noise is drawn). Beside the pooled figure, each draw's own
// difference and interval, so a pooled lead carried by one draw shows.
#pragma once

#include <string>
#include <vector>

#include "framescope/base/status.h"

namespace framescope::evaluation {

// `runs`: run or merge directories (results.csv, validation.json,
// arms/*/detections.json), at least two, each a different draw of the same
// scenario's held-out frames and truth; an arm counts where every run has
// it. Writes `out`/pooled.md. Errors name the run and what differs.
Status WritePooledDraws(const std::vector<std::string>& runs, const std::string& out);

}  // namespace framescope::evaluation
