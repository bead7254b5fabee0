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

// Who may read a written file. kPrivate: 0640 narrowed by the umask, as
// open() does (the unit's UMask=0027 keeps it 0640). kWorldReadable: 0644
// exactly, whatever the umask (an fchmod), for files another user reads
// (node_exporter, a browser, another tool's user).
enum class FileAccess { kPrivate, kWorldReadable };

// Writes `bytes` to dir/name so that after a crash at any moment the file is
// either absent or complete: write to ".name.tmp", fsync, rename, fsync the
// directory. ENOSPC / EDQUOT come back as kUnavailable (try again later).
Status WriteFileDurably(int dir_fd, const std::string& dir_name, const std::string& name,
                        std::span<const std::uint8_t> bytes,
                        FileAccess access = FileAccess::kPrivate);

// Opens a directory for *at() calls, creating it (mode 0750) if missing.
Result<UniqueFd> OpenDir(const std::string& path);

// WriteFileDurably for a whole path: opens the parent directory, writes
// the file there.
Status WriteFileDurably(const std::string& path, std::span<const std::uint8_t> bytes,
                        FileAccess access = FileAccess::kPrivate);
Status WriteFileDurably(const std::string& path, std::string_view text,
                        FileAccess access = FileAccess::kPrivate);

// Replaces `path` atomically (".name.tmp", then rename) without fsync: a
// reader sees the old file or the new one, never a part; after a power
// failure the last version may be the one before. For files rewritten
// every few seconds (the metrics textfile), where an fsync on each write
// would stall the writer on a slow card for nothing.
Status WriteFileAtomically(const std::string& path, std::string_view text,
                           FileAccess access = FileAccess::kPrivate);

inline constexpr const char* kTempPrefix = ".";
inline constexpr const char* kTempSuffix = ".tmp";

}  // namespace framescope
