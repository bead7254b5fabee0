#include "framescope/learning/promotion.h"

#include <set>

#include "framescope/base/human_format.h"

namespace framescope::learning {

std::vector<std::int64_t> PhaseCuts(const std::vector<store::ModelRecord>& versions) {
  std::set<std::int64_t> cuts;
  for (const auto& v : versions)
    if (v.last_upload_id > 0) cuts.insert(v.last_upload_id);
  return {cuts.begin(), cuts.end()};
}

Promotion DecidePromotion(std::optional<double> candidate_map50, bool has_active,
                          std::optional<double> active_map50, int validation_frames,
                          double max_regression) {
  if (!candidate_map50)
    return {false, "no ground truth of the learning classes in the " +
                       std::to_string(validation_frames) + " validation frames: cannot judge it"};
  if (!has_active) return {true, "no active model"};
  if (!active_map50) return {true, "the active model has no AP@50 to compare"};
  const bool promote = *candidate_map50 >= *active_map50 - max_regression;
  const std::string compared = "mAP@50 " + FormatFixed(*candidate_map50, 3) +
                               (promote ? " >= " : " < ") + FormatFixed(*active_map50, 3) + " - " +
                               FormatFixed(max_regression, 3);
  return {promote, promote ? compared : compared + " (learning.max_regression)"};
}

}  // namespace framescope::learning
