#include "framescope/learning/box.h"

#include <algorithm>
#include <tuple>
#include <vector>

#include "framescope/base/boxes.h"

namespace framescope::learning {

float Iou(const Box& a, const Box& b) {
  return BoxIou(a, b);
}

int ObjectChanges(std::span<const Box> before, std::span<const Box> after, float iou) {
  // Every same-class pair above the threshold, best IoU first (ties: earlier
  // boxes), then greedy one-to-one matching.
  std::vector<std::tuple<float, std::size_t, std::size_t>> pairs;
  for (std::size_t i = 0; i < after.size(); ++i)
    for (std::size_t j = 0; j < before.size(); ++j)
      if (after[i].class_id == before[j].class_id)
        if (const float o = Iou(after[i], before[j]); o >= iou) pairs.emplace_back(o, i, j);
  std::sort(pairs.begin(), pairs.end(), [](const auto& a, const auto& b) {
    if (std::get<0>(a) != std::get<0>(b)) return std::get<0>(a) > std::get<0>(b);
    return std::tie(std::get<1>(a), std::get<2>(a)) < std::tie(std::get<1>(b), std::get<2>(b));
  });
  std::vector<bool> used_after(after.size()), used_before(before.size());
  int matched = 0;
  for (const auto& [o, i, j] : pairs) {
    if (used_after[i] || used_before[j]) continue;
    used_after[i] = used_before[j] = true;
    ++matched;
  }
  return static_cast<int>(after.size() + before.size()) - 2 * matched;
}

}  // namespace framescope::learning
