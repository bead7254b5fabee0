// The paired bootstrap interval of the difference in AP@50 between two
// methods on the same held-out frames (the report's significance test,
// docs/evaluation.md, "Reading a report").
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "framescope/learning/box.h"

namespace framescope::evaluation {

// Detections of every held-out frame, one list per frame.
using FrameDetections = std::vector<std::vector<learning::Box>>;

// AP@50 averaged over the `classes` that have ground truth in `truth`
// (detections[i] are frame i's); NaN if none has.
double HeldOutAp50(std::span<const std::vector<learning::Box>> detections,
                   std::span<const std::vector<learning::Box>> truth,
                   const std::vector<int>& classes);

// What the reports resample (report.cpp, pooled_draws.cpp): one draw's
// interval is the same number wherever it is printed.
inline constexpr int kReportResamples = 1000;
inline constexpr std::uint64_t kReportBootstrapSeed = 20251213;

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
// "[low, high] above 0" (or "below 0", "crosses 0"): how the reports print
// an interval.
std::string IntervalText(const BootstrapInterval& bi);

BootstrapInterval PairedBootstrap(const std::vector<FrameDetections>& a,
                                  const std::vector<FrameDetections>& b,
                                  const FrameDetections& truth, const std::vector<int>& classes,
                                  int resamples, std::uint64_t seed,
                                  const std::vector<int>& units = {});

}  // namespace framescope::evaluation
