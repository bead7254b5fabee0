// Crash-safe file writes in a directory (the store's spool, the model
// registry, the trainer's checkpoints).
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <string_view>

#include "framescope/base/status.h"
#include "framescope/base/unique_fd.h"

namespace framescope {

// Writes `bytes` to dir/name so that after a crash at any moment the file is
// either absent or complete: write to ".name.tmp", fsync, rename, fsync the
// directory. ENOSPC / EDQUOT come back as kUnavailable (try again later).
Status WriteFileDurably(int dir_fd, const std::string& dir_name, const std::string& name,
                        std::span<const std::uint8_t> bytes);

// Opens a directory for *at() calls, creating it (mode 0750) if missing.
Result<UniqueFd> OpenDir(const std::string& path);

// WriteFileDurably for a whole path: opens the parent directory, writes
// the file there.
Status WriteFileDurably(const std::string& path, std::span<const std::uint8_t> bytes);
Status WriteFileDurably(const std::string& path, std::string_view text);

inline constexpr const char* kTempPrefix = ".";
inline constexpr const char* kTempSuffix = ".tmp";

}  // namespace framescope
