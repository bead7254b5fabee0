// The report of an evaluation directory (results.csv, validation.json,
// arms/*/detections.json): DIR/report.md with
//   - the harness's own invariants (every method saw the same frames, each
//     phase selected at the stated rate, the 100% arm the same for all);
//   - AP@50 after the last phase, mean +- standard deviation over seeds,
//     per rate (the paper's Table 2), and the paired bootstrap 95% interval
//     of the difference between each FrameScope variant and the best other
//     method at that rate (B = 1000 resamples of the held-out frames);
//   - AP@50 after each phase (Fig. 6) and against the rate (Fig. 7), with
//     the share of the 100% arm's accuracy;
//   - bytes per phase: on-vehicle selection, filter-on-cloud, train-on-cloud
//     (Table 3);
// and the plots as PNG through gnuplot (DIR/plots/), when it is installed.
#pragma once

#include <string>
#include <vector>

#include "framescope/base/status.h"
#include "framescope/learning/box.h"
#include "results.h"

namespace framescope::tools {

Status WriteReport(const std::string& dir);

// The invariants, one line each, "ok: ..." or "VIOLATED: ..." (the test
// suite checks them; the report prints them). `block_frames`: the
// scenario's selection.block_frames.
std::vector<std::string> CheckInvariants(const std::vector<ResultRow>& rows,
                                         std::int64_t block_frames);

struct BootstrapInterval {
  double delta = 0;  // AP(a) - AP(b) on the held-out set, averaged over seeds
  double low = 0, high = 0;
  int resamples = 0;
};
// Paired bootstrap of mean AP@50 over `classes`: `resamples` draws
// (seeded) with replacement, the same draw for both methods and every seed
// pair; a[s] and b[s] are detections of seed s. `units` empty: frames are
// drawn (the paper's test). Else units[i] is frame i's unit (a run of
// consecutive held-out frames, a held-out recording) and whole units are
// drawn: neighbouring frames are nearly the same picture, and drawing them
// one by one would count one observation many times.
BootstrapInterval PairedBootstrap(const std::vector<std::vector<std::vector<learning::Box>>>& a,
                                  const std::vector<std::vector<std::vector<learning::Box>>>& b,
                                  const std::vector<std::vector<learning::Box>>& truth,
                                  const std::vector<int>& classes, int resamples,
                                  std::uint64_t seed, const std::vector<int>& units = {});

}  // namespace framescope::tools
