#include "framescope/valuation/reference_loader.h"

#include "framescope/valuation/feature_csv.h"

namespace framescope::valuation {

Result<MmdReference> LoadReference(const config::MmdConfig& config, const std::string& profile_path,
                                   std::size_t dim, const std::vector<double>& saved_rows) {
  const std::string path = !profile_path.empty() ? profile_path : config.profile;
  // A rolling reference refills from the stream; saved rows are a "first"
  // reservoir's and stay unused.
  if (path.empty() && config.reference == config::MmdReferenceSource::kRolling)
    return MmdReference::Rolling(config, dim);
  if (path.empty() && saved_rows.empty()) return MmdReference::Reservoir(config, dim);
  std::vector<double> rows = saved_rows;
  std::string what = "the saved reservoir";
  if (!path.empty()) {
    std::size_t width = dim;
    Status s = ReadFeatureRows(path, rows, width);
    if (!s.ok()) return s.WithContext("valuation.mmd.profile");
    what = path;
  }
  auto set = ReferenceSet::FromRows(rows, dim);
  if (!set.ok()) return set.status().WithContext(what);
  return MmdReference::FromProfile(config, *set);
}

}  // namespace framescope::valuation
