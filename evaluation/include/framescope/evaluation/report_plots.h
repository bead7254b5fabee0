// The report's plots (AP@50 after each phase per rate, AP@50 against the
// rate, bytes per phase) as PNG through gnuplot, into DIR/plots/ with the
// data and script beside each. Runs gnuplot as a child process, one plot
// at a time.
#pragma once

#include <string>

#include "framescope/evaluation/result_index.h"

namespace framescope::evaluation {

// Writes the plots and returns the report's "## Plots" section: an image
// link for each plot made, or why there are none (gnuplot not installed,
// or failed: see plots/*.log).
std::string WritePlots(const std::string& dir, const std::string& scenario, const ResultIndex& ix);

}  // namespace framescope::evaluation
