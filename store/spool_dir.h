// Private: the store's directory layout (store.dir/framescope.db, spool/,
// quarantine/) and the reads of the spool directory that opening and
// reconciling share.
#pragma once

#include <cstddef>
#include <functional>
#include <string>

#include "framescope/base/status.h"

namespace framescope::store {

inline constexpr const char* kDbName = "framescope.db";
inline constexpr const char* kSpoolDir = "spool";
inline constexpr const char* kQuarantineDir = "quarantine";

// Calls `fn` with every name in the directory `dir_fd` (not "." or ".."),
// read from a duplicate of the fd so the caller's stays usable. `fn` may
// remove the entry it is given. Errors name `dir_name`.
Status ForEachName(int dir_fd, const std::string& dir_name,
                   const std::function<void(const std::string&)>& fn);

// JPEGs in the spool directory (not temp files, not quarantine).
Result<std::size_t> CountSpoolJpegs(int spool_fd, const std::string& spool_name);

}  // namespace framescope::store
