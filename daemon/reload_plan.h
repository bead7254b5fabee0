// Private: what a config reload can change while the daemon runs, as a pure
// plan from config::Diff (docs/operations.md, "Reloading"). Service::Reload
// carries it out: it swaps the selector, restarts the uplink, sets the
// store's limits and the log level, and moves a part that could not be
// applied (Defer) to the keys that need a restart.
// Thread-safety: a plain value.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "framescope/config/config.h"

namespace framescope::daemon {

struct ReloadPlan {
  // Changed keys, in schema order: those applied live, and those that take
  // effect at the next start.
  std::vector<std::string> live;
  std::vector<std::string> restart;
  // Which live parts changed.
  bool selection = false;     // selection.*: a new selector
  bool oracle = false;        // oracle.*: a new uplink
  bool store_limits = false;  // store.quota_bytes, store.reserve_bytes, store.retain_*
  bool log_level = false;     // log.level

  // The live keys under `section` ("selection.", "oracle.") move to restart:
  // that part could not be applied.
  void Defer(std::string_view section);
};

// Whether a change of `path` is applied without a restart.
bool IsLiveKey(std::string_view path);

ReloadPlan PlanReload(const std::vector<config::KeyChange>& changes);

}  // namespace framescope::daemon
