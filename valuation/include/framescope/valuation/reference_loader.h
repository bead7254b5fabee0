// Where the FL-MMD reference comes from, in order: an explicit profile file
// (a feature CSV: `--reference`, or valuation.mmd.profile), rows saved by an
// earlier run (the frozen "first" reservoir), else a new reservoir:
// valuation.mmd.reference "rolling" (the default; saved rows are not used)
// or "first" (the first valuation.mmd.reservoir frames).
#pragma once

#include <string>
#include <vector>

#include "framescope/base/status.h"
#include "framescope/config/config.h"
#include "framescope/valuation/mmd.h"

namespace framescope::valuation {

// `profile_path` empty: use config.profile. `saved_rows`: unit rows of width
// `dim` from the store (may be empty).
Result<MmdReference> LoadReference(const config::MmdConfig& config, const std::string& profile_path,
                                   std::size_t dim, const std::vector<double>& saved_rows = {});

}  // namespace framescope::valuation
