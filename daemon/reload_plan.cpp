#include "reload_plan.h"

#include <algorithm>

namespace framescope::daemon {

bool IsLiveKey(std::string_view path) {
  return path.starts_with("selection.") || path.starts_with("oracle.") || path == "log.level" ||
         path == "store.quota_bytes" || path == "store.reserve_bytes" ||
         path.starts_with("store.retain_");
}

ReloadPlan PlanReload(const std::vector<config::KeyChange>& changes) {
  ReloadPlan plan;
  for (const config::KeyChange& ch : changes) {
    const std::string_view path = ch.path;
    if (!IsLiveKey(path)) {
      plan.restart.push_back(ch.path);
      continue;
    }
    plan.live.push_back(ch.path);
    plan.selection |= path.starts_with("selection.");
    plan.oracle |= path.starts_with("oracle.");
    plan.store_limits |= path.starts_with("store.");
    plan.log_level |= path == "log.level";
  }
  return plan;
}

void ReloadPlan::Defer(std::string_view section) {
  auto moved = std::stable_partition(live.begin(), live.end(), [&](const std::string& path) {
    return !std::string_view(path).starts_with(section);
  });
  restart.insert(restart.end(), moved, live.end());
  live.erase(moved, live.end());
}

}  // namespace framescope::daemon
