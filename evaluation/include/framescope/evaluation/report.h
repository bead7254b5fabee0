// The report of an evaluation directory (results.csv, validation.json,
// arms/*/detections.json): DIR/report.md with
//   - the harness's own invariants (invariants.h);
//   - AP@50 after the last phase, mean +- standard deviation over seeds,
//     per rate (the paper's Table 2), and the paired bootstrap 95% interval
//     of the difference between each FrameScope variant and the best other
//     method at that rate (paired_bootstrap.h; B = 1000 resamples), and
//     between each other variant and the default, framescope:paper, when
//     it ran;
//   - AP@50 after each phase (Fig. 6) and against the rate (Fig. 7), with
//     the share of the 100% arm's accuracy;
//   - bytes per phase: on-vehicle selection, filter-on-cloud, train-on-cloud
//     (Table 3);
//   - the selection's diagnostics (docs/evaluation.md, "Diagnostics");
// and the plots as PNG through gnuplot (report_plots.h), when it is
// installed. This file lays out the sections; the statistics and plots
// live in the files named.
#pragma once

#include <string>

#include "framescope/base/status.h"

namespace framescope::evaluation {

Status WriteReport(const std::string& dir);

}  // namespace framescope::evaluation
