#include "framescope/learning/average_precision.h"

#include <algorithm>

namespace framescope::learning {

ApResult AveragePrecision(std::span<const std::vector<Box>> detections,
                          std::span<const std::vector<Box>> truth, int class_id, float iou) {
  const std::size_t frames = std::min(detections.size(), truth.size());
  struct Hit {
    float score;
    std::size_t frame, index;
  };
  std::vector<Hit> hits;
  std::vector<std::vector<bool>> matched(frames);
  ApResult r;
  for (std::size_t f = 0; f < frames; ++f) {
    matched[f].assign(truth[f].size(), false);
    for (const Box& t : truth[f]) r.ground_truth += t.class_id == class_id;
    for (std::size_t i = 0; i < detections[f].size(); ++i)
      if (detections[f][i].class_id == class_id) hits.push_back({detections[f][i].score, f, i});
  }
  r.detections = static_cast<int>(hits.size());
  if (r.ground_truth == 0) return r;
  r.defined = true;
  std::stable_sort(hits.begin(), hits.end(),
                   [](const Hit& a, const Hit& b) { return a.score > b.score; });
  // precision[k], recall[k] after the k-th detection.
  std::vector<double> precision, recall;
  precision.reserve(hits.size());
  recall.reserve(hits.size());
  int tp = 0;
  for (std::size_t k = 0; k < hits.size(); ++k) {
    const Box& d = detections[hits[k].frame][hits[k].index];
    const auto& gts = truth[hits[k].frame];
    float best = -1;
    std::size_t best_j = 0;
    for (std::size_t j = 0; j < gts.size(); ++j) {
      if (gts[j].class_id != class_id) continue;
      const float o = Iou(d, gts[j]);
      if (o > best) best = o, best_j = j;
    }
    if (best >= iou && !matched[hits[k].frame][best_j]) {
      matched[hits[k].frame][best_j] = true;
      ++tp;
    }
    precision.push_back(static_cast<double>(tp) / static_cast<double>(k + 1));
    recall.push_back(static_cast<double>(tp) / r.ground_truth);
  }
  r.true_positives = tp;
  // Monotone envelope from the right, then the area over recall steps.
  for (std::size_t k = precision.size(); k-- > 1;)
    precision[k - 1] = std::max(precision[k - 1], precision[k]);
  double ap = 0, last_recall = 0;
  for (std::size_t k = 0; k < recall.size(); ++k) {
    if (recall[k] > last_recall) {
      ap += (recall[k] - last_recall) * precision[k];
      last_recall = recall[k];
    }
  }
  r.ap = ap;
  return r;
}

}  // namespace framescope::learning
