#include "model_pruning.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <filesystem>
#include <system_error>

#include "framescope/base/unique_fd.h"

namespace framescope::daemon {
namespace fs = std::filesystem;

bool ModelDirGone(const std::string& store_dir, const store::ModelRecord& record) {
  std::error_code ec;
  return !fs::is_directory(store_dir + "/" + record.dir, ec);
}

Result<PrunedModels> PruneModelDirs(store::ModelRegistry& registry, const std::string& store_dir,
                                    std::int64_t keep) {
  auto list = registry.List();  // oldest first
  if (!list.ok()) return list.status();
  PrunedModels pruned;
  std::int64_t kept = 0;
  // Newest first: the first `keep` versions that may go are kept; the
  // directories to remove are then taken oldest first.
  std::vector<std::size_t> remove;
  for (std::size_t i = list->size(); i-- > 0;) {
    const store::ModelRecord& r = (*list)[i];
    if (r.state == store::ModelState::kActive || r.state == store::ModelState::kCandidate) continue;
    if (kept < keep) {
      ++kept;
      continue;
    }
    if (!ModelDirGone(store_dir, r)) remove.push_back(i);
  }
  std::string parent;  // the directory the removed ones were in
  for (auto it = remove.rbegin(); it != remove.rend(); ++it) {
    const store::ModelRecord& r = (*list)[*it];
    const fs::path dir = fs::path(store_dir) / r.dir;
    std::error_code ec;
    for (const auto& e : fs::recursive_directory_iterator(dir, ec))
      if (std::error_code size_ec; e.is_regular_file(size_ec)) {
        const auto size = e.file_size(size_ec);
        if (!size_ec) pruned.bytes += size;
      }
    fs::remove_all(dir, ec);
    if (ec)
      return Internal("cannot remove model version " + std::to_string(r.version) +
                      "'s directory '" + dir.string() + "': " + ec.message());
    pruned.versions.push_back(r.version);
    parent = dir.parent_path().string();
  }
  if (!parent.empty()) {
    // The removals reach the disk now: a crash must not bring back a
    // directory that the log said was gone.
    UniqueFd fd(::open(parent.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC));
    if (!fd.valid() || ::fsync(fd.get()) != 0)
      return ErrnoStatus("cannot fsync '" + parent + "'", errno);
  }
  return pruned;
}

}  // namespace framescope::daemon
