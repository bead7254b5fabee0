// Which model versions keep their directories (docs/learning.md, "Model
// versions on disk"): every retrain leaves one, about 250 kB, so without a
// bound they would fill the disk outside the spool's quota over months.
// The active version and the newest learning.keep_models others keep
// theirs (the versions `framescopectl model rollback` can go back to);
// older directories are removed. Their rows stay: a version's
// last_upload_id is a phase cut, and the history is small (one row a
// retrain).
//
// Crash-safety: a directory is removed only for a version that is neither
// active nor a candidate, so a crash halfway leaves a damaged directory of
// a version nothing loads; a rollback to it fails with the reason, as for
// any damaged version.
//
// Thread-safety: the learning thread (it owns the registry).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "framescope/base/status.h"
#include "framescope/store/model_registry.h"

namespace framescope::daemon {

struct PrunedModels {
  std::vector<std::int64_t> versions;  // whose directories went, oldest first
  std::uint64_t bytes = 0;             // the files' sizes
};

// Removes the directories under `store_dir` of every version but the
// active one, candidates and the newest `keep` others. A directory that is
// already gone is skipped. REQUIRES: keep >= 0.
Result<PrunedModels> PruneModelDirs(store::ModelRegistry& registry, const std::string& store_dir,
                                    std::int64_t keep);

// Whether `record`'s directory was removed (or never existed).
bool ModelDirGone(const std::string& store_dir, const store::ModelRecord& record);

}  // namespace framescope::daemon
