// The pixel size of a JPEG from its frame header (SOFn), without decoding:
// the training manifest carries every frame's size, and a spool holds
// thousands of JPEGs.
#pragma once

#include <cstdint>
#include <span>
#include <string>

#include "framescope/base/status.h"

namespace framescope {

struct ImageSize {
  int width = 0;
  int height = 0;
};

// kCorrupt (naming what is wrong) when `bytes` is not a JPEG or its header
// ends before a frame header.
Result<ImageSize> JpegSize(std::span<const std::uint8_t> bytes);
// The same from a file, reading only the segment headers up to the frame
// header; kNotFound when it cannot be opened or read.
Result<ImageSize> JpegFileSize(const std::string& path);

}  // namespace framescope
