#include "framescope/learning/replay.h"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace framescope::learning {

std::vector<int> ReplayCounts(int phase, double gamma, int n_replay) {
  if (phase <= 1) return {};
  const std::size_t n = static_cast<std::size_t>(phase - 1);
  std::vector<double> share(n);
  double sum = 0;
  for (std::size_t i = 0; i < n; ++i) {
    // Phase i + 1, p - (i + 1) phases back.
    share[i] = std::pow(gamma, static_cast<double>(phase - static_cast<int>(i) - 1));
    sum += share[i];
  }
  std::vector<int> counts(n);
  int given = 0;
  for (std::size_t i = 0; i < n; ++i) {
    share[i] = n_replay * share[i] / sum;
    counts[i] = static_cast<int>(std::floor(share[i]));
    given += counts[i];
  }
  // Largest remainder; stable over the reversed order so that ties go to
  // the more recent phase.
  std::vector<std::size_t> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::reverse(order.begin(), order.end());
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return share[a] - counts[a] > share[b] - counts[b];
  });
  for (std::size_t k = 0; given < n_replay; ++k, ++given) ++counts[order[k % n]];
  return counts;
}

int ReplayTotal(int n_new, double replay_share) {
  if (n_new <= 0 || replay_share <= 0) return 0;
  if (replay_share >= 1) return 0;
  return static_cast<int>(std::lround(n_new * replay_share / (1 - replay_share)));
}

std::vector<std::int64_t> PickReplay(std::span<const ReplayCandidate> candidates, int count,
                                     std::mt19937_64& rng) {
  std::vector<ReplayCandidate> pool(candidates.begin(), candidates.end());
  std::stable_sort(
      pool.begin(), pool.end(),
      [](const ReplayCandidate& a, const ReplayCandidate& b) { return a.value > b.value; });
  if (count <= 0) return {};
  pool.resize(std::min(pool.size(), 2 * static_cast<std::size_t>(count)));
  std::shuffle(pool.begin(), pool.end(), rng);
  pool.resize(std::min(pool.size(), static_cast<std::size_t>(count)));
  std::vector<std::int64_t> ids;
  for (const auto& c : pool) ids.push_back(c.frame_id);
  return ids;
}

std::vector<std::size_t> EvenlySpaced(std::size_t n, double share) {
  std::vector<std::size_t> out;
  if (n == 0 || share <= 0) return out;
  if (share >= 1) {
    for (std::size_t i = 0; i < n; ++i) out.push_back(i);
    return out;
  }
  const double step = 1.0 / share;
  for (double x = step / 2; x < static_cast<double>(n); x += step)
    out.push_back(static_cast<std::size_t>(x));
  return out;
}

}  // namespace framescope::learning
