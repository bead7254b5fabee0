// Test helper: rewrite the size a JPEG's frame header (SOF0-SOF2) declares,
// keeping every other byte, for the tests of what a decoder would allocate
// for a tiny file that claims to be huge (base/jpeg_size.h, issue 21).
#pragma once

#include <cstdint>
#include <vector>

namespace framescope::testing {

// True if a frame header was found and rewritten.
inline bool DeclareJpegSize(std::vector<std::uint8_t>& jpeg, int width, int height) {
  for (std::size_t i = 2; i + 9 < jpeg.size(); ++i)
    if (jpeg[i] == 0xFF && jpeg[i + 1] >= 0xC0 && jpeg[i + 1] <= 0xC2) {
      jpeg[i + 5] = static_cast<std::uint8_t>(height >> 8);
      jpeg[i + 6] = static_cast<std::uint8_t>(height & 0xFF);
      jpeg[i + 7] = static_cast<std::uint8_t>(width >> 8);
      jpeg[i + 8] = static_cast<std::uint8_t>(width & 0xFF);
      return true;
    }
  return false;
}

}  // namespace framescope::testing
