#include "framescope/evaluation/paired_bootstrap.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <random>
#include <span>

#include "framescope/evaluation/result_index.h"
#include "framescope/learning/average_precision.h"

namespace framescope::evaluation {

double HeldOutAp50(std::span<const std::vector<learning::Box>> detections,
                   std::span<const std::vector<learning::Box>> truth,
                   const std::vector<int>& classes) {
  double sum = 0;
  int n = 0;
  for (int c : classes) {
    const auto r = learning::AveragePrecision(detections, truth, c, 0.5f);
    if (!r.defined) continue;
    sum += r.ap;
    ++n;
  }
  return n ? sum / n : std::nan("");
}

namespace {

// The units to draw from, each a list of frame indices: whole units when
// `units` names one per frame, else every frame its own.
std::vector<std::vector<std::size_t>> Groups(const std::vector<int>& units, std::size_t frames) {
  std::vector<std::vector<std::size_t>> groups;
  if (units.size() == frames) {
    std::map<int, std::size_t> at;
    for (std::size_t i = 0; i < units.size(); ++i) {
      auto [it, fresh] = at.emplace(units[i], groups.size());
      if (fresh) groups.emplace_back();
      groups[it->second].push_back(i);
    }
  } else {
    for (std::size_t i = 0; i < frames; ++i) groups.push_back({i});
  }
  return groups;
}

}  // namespace

BootstrapInterval PairedBootstrap(const std::vector<FrameDetections>& a,
                                  const std::vector<FrameDetections>& b,
                                  const FrameDetections& truth, const std::vector<int>& classes,
                                  int resamples, std::uint64_t seed,
                                  const std::vector<int>& units) {
  BootstrapInterval bi;
  const std::size_t pairs = std::min(a.size(), b.size());
  if (pairs == 0 || truth.empty()) return bi;
  double delta = 0;
  for (std::size_t s = 0; s < pairs; ++s)
    delta += HeldOutAp50(a[s], truth, classes) - HeldOutAp50(b[s], truth, classes);
  bi.delta = delta / static_cast<double>(pairs);
  const auto groups = Groups(units, truth.size());
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<std::size_t> pick(0, groups.size() - 1);
  std::vector<std::size_t> idx;
  FrameDetections ra, rb, rt;
  std::vector<double> diffs;
  for (int k = 0; k < resamples; ++k) {
    idx.clear();
    for (std::size_t g = 0; g < groups.size(); ++g)
      for (std::size_t i : groups[pick(rng)]) idx.push_back(i);
    rt.resize(idx.size());
    ra.resize(idx.size());
    rb.resize(idx.size());
    for (std::size_t i = 0; i < idx.size(); ++i) rt[i] = truth[idx[i]];
    double d = 0;
    for (std::size_t s = 0; s < pairs; ++s) {
      for (std::size_t i = 0; i < idx.size(); ++i) {
        ra[i] = a[s][idx[i]];
        rb[i] = b[s][idx[i]];
      }
      d += HeldOutAp50(ra, rt, classes) - HeldOutAp50(rb, rt, classes);
    }
    if (!std::isnan(d)) diffs.push_back(d / static_cast<double>(pairs));
  }
  if (diffs.empty()) return bi;
  std::sort(diffs.begin(), diffs.end());
  auto at = [&](double q) {
    return diffs[std::min(diffs.size() - 1,
                          static_cast<std::size_t>(q * (diffs.size() - 1) + 0.5))];
  };
  bi.low = at(0.025);
  bi.high = at(0.975);
  bi.resamples = static_cast<int>(diffs.size());
  return bi;
}

std::string IntervalText(const BootstrapInterval& bi) {
  return "[" + F3(bi.low) + ", " + F3(bi.high) + "]" +
         (bi.low > 0    ? " above 0"
          : bi.high < 0 ? " below 0"
                        : " crosses 0");
}

}  // namespace framescope::evaluation
