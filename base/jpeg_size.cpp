#include "framescope/base/jpeg_size.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <vector>

#include "framescope/base/unique_fd.h"

namespace framescope {

Result<ImageSize> JpegSize(std::span<const std::uint8_t> b) {
  if (b.size() < 4 || b[0] != 0xFF || b[1] != 0xD8) return Corrupt("not a JPEG (no SOI marker)");
  std::size_t i = 2;
  while (i + 4 <= b.size()) {
    if (b[i] != 0xFF) return Corrupt("JPEG: no marker at byte " + std::to_string(i));
    const std::uint8_t m = b[i + 1];
    if (m == 0xFF) {  // fill byte
      ++i;
      continue;
    }
    if (m == 0xD9 || m == 0xDA) break;  // end of image, start of scan: no frame header came
    if ((m >= 0xD0 && m <= 0xD7) || m == 0x01) {  // markers without a length
      i += 2;
      continue;
    }
    const std::size_t len = (static_cast<std::size_t>(b[i + 2]) << 8) | b[i + 3];
    if (len < 2) return Corrupt("JPEG: segment length " + std::to_string(len));
    // SOF0..SOF15 but DHT (C4), JPG (C8) and DAC (CC).
    if (m >= 0xC0 && m <= 0xCF && m != 0xC4 && m != 0xC8 && m != 0xCC) {
      if (i + 9 > b.size()) break;
      ImageSize s;
      s.height = (b[i + 5] << 8) | b[i + 6];
      s.width = (b[i + 7] << 8) | b[i + 8];
      if (s.width == 0 || s.height == 0) return Corrupt("JPEG: frame header with size 0");
      return s;
    }
    i += 2 + len;
  }
  return Corrupt("JPEG: no frame header (SOF) before the scan or the end of the data");
}

Result<ImageSize> CheckedJpegSize(std::span<const std::uint8_t> b, std::int64_t max_pixels) {
  auto size = JpegSize(b);
  if (!size.ok()) return size.status();
  const std::int64_t pixels = std::int64_t{size->width} * size->height;
  if (pixels > max_pixels)
    return Corrupt("JPEG of " + std::to_string(size->width) + "x" + std::to_string(size->height) +
                   " pixels: over the limit of " + std::to_string(max_pixels));
  std::size_t end = b.size();
  while (end > 2 && b[end - 1] == 0x00) --end;  // some encoders pad with zeros
  if (end < 4 || b[end - 2] != 0xFF || b[end - 1] != 0xD9)
    return Corrupt("truncated JPEG: " + std::to_string(b.size()) +
                   " bytes without the end-of-image marker");
  return size;
}

Result<ImageSize> JpegFileSize(const std::string& path) {
  UniqueFd fd(::open(path.c_str(), O_RDONLY | O_CLOEXEC));
  if (!fd.valid()) return NotFound("cannot open '" + path + "': " + std::strerror(errno));
  // Walks the markers with small reads, skipping segment bodies (an EXIF
  // thumbnail can be 64 KiB): a few hundred bytes read per file, however
  // large the JPEG, for the thousands a training set names.
  std::vector<std::uint8_t> head;
  std::uint8_t buf[16];
  off_t at = 0;
  for (int markers = 0; markers < 256; ++markers) {
    const ssize_t n = ::pread(fd.get(), buf, sizeof buf, at);
    if (n < 0) return NotFound("cannot read '" + path + "': " + std::strerror(errno));
    if (at == 0) {
      if (n < 4 || buf[0] != 0xFF || buf[1] != 0xD8)
        return Corrupt(path + ": not a JPEG (no SOI marker)");
      at = 2;
      continue;
    }
    if (n < 4) break;
    if (buf[0] != 0xFF) return Corrupt(path + ": JPEG: no marker at byte " + std::to_string(at));
    const std::uint8_t m = buf[1];
    if (m == 0xFF) {  // fill byte
      ++at;
      continue;
    }
    if (m == 0xD9 || m == 0xDA) break;
    if ((m >= 0xD0 && m <= 0xD7) || m == 0x01) {
      at += 2;
      continue;
    }
    if (m >= 0xC0 && m <= 0xCF && m != 0xC4 && m != 0xC8 && m != 0xCC) {
      // The frame header: SOI, then this segment, parsed by JpegSize.
      head = {0xFF, 0xD8};
      head.insert(head.end(), buf, buf + n);
      auto s = JpegSize(head);
      if (!s.ok()) return Corrupt(path + ": " + s.status().message());
      return s;
    }
    const off_t len = (static_cast<off_t>(buf[2]) << 8) | buf[3];
    if (len < 2) return Corrupt(path + ": JPEG: segment length " + std::to_string(len));
    at += 2 + len;
  }
  return Corrupt(path + ": JPEG: no frame header (SOF) before the scan or the end of the data");
}

}  // namespace framescope
