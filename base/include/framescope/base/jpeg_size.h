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

// JpegSize for bytes about to be decoded that came from elsewhere (an
// oracle's clients, a camera): also kCorrupt when the image has more than
// `max_pixels` pixels (a 220-byte file can declare 20000 x 20000, which a
// decoder would allocate 1.2 GB for) or when the data does not end with the
// end-of-image marker, zero padding aside (a truncated file, which a
// decoder would fill with grey and return as an image).
Result<ImageSize> CheckedJpegSize(std::span<const std::uint8_t> bytes, std::int64_t max_pixels);

}  // namespace framescope
