// Reading a whole file into memory, with an upper bound on its size and
// errors that name the file and the cause: "cannot read config file
// '/etc/framescope.toml': No such file or directory" (kNotFound when it
// does not exist, kIo otherwise, ErrnoStatus), "... is 70000000 bytes, over
// the limit of 67108864" (kTooLarge). Reads until end of file, so files
// whose size stat does not know (/proc, pipes) read whole too.
//
// Thread-safety: plain functions; no shared state.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "framescope/base/status.h"

namespace framescope {

// Big enough for every file the project reads whole (configs, JSON heads
// and manifests, JPEG frames, PEM files), small enough that a path given
// by mistake (a device, a video) fails instead of filling memory.
inline constexpr std::size_t kReadFileMaxBytes = std::size_t{64} << 20;

// `what` names the file's role in messages ("config file", "tokens file");
// empty for just the path.
Result<std::string> ReadFile(const std::string& path, std::string_view what = {},
                             std::size_t max_bytes = kReadFileMaxBytes);

// The same into `out`, reusing its capacity (a camera's image folder reads
// one file per frame). On error `out`'s contents are unspecified.
Status ReadFileInto(const std::string& path, std::vector<std::uint8_t>& out,
                    std::string_view what = {}, std::size_t max_bytes = kReadFileMaxBytes);

}  // namespace framescope
