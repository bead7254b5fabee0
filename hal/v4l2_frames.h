// Private: the parts of V4L2 capture that need no device (format choice,
// pixel conversion, sequence gaps, timestamps), so they are unit-tested on
// machines without a camera. v4l2_device and v4l2_source use them.
#pragma once

#include <sys/time.h>

#include <chrono>
#include <cstdint>
#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

#include "framescope/base/status.h"
#include "framescope/config/choices.h"

namespace framescope::hal {

enum class PixelFormat { kMjpeg, kYuyv, kNv12 };

std::uint32_t FourCc(PixelFormat f);
const char* FormatName(PixelFormat f);         // "MJPEG", "YUYV", "NV12"
std::string FourCcName(std::uint32_t fourcc);  // "YUYV", or hex for unprintable codes

// The format for camera.format (`wanted`) among the fourccs the device
// offers. kAuto prefers MJPEG (selected frames are stored as the camera
// encoded them), then YUYV, then NV12. An error names the device and what it
// offers.
Result<PixelFormat> ChooseFormat(config::CaptureFormat wanted,
                                 const std::vector<std::uint32_t>& offered,
                                 const std::string& device);

// The libjpeg DCT scaling denominator (1, 2, 4 or 8) that decodes a `size`
// MJPEG frame straight to the smallest size still at least `min_size` on
// both sides: the backbone's input is far smaller than most cameras.
int JpegReduction(cv::Size size, cv::Size min_size);
// The size libjpeg decodes `size` to at 1/`reduction` (it rounds up).
cv::Size ReducedSize(cv::Size size, int reduction);

// One captured buffer as the driver filled it.
struct RawFrame {
  PixelFormat format;
  const std::uint8_t* data;
  std::size_t bytes;             // bytesused
  cv::Size size;                 // as negotiated
  std::uint32_t bytes_per_line;  // stride of raw formats (0: tightly packed)
};

// Converts `raw` to 8-bit BGR in `bgr`, which must already have the decoded
// size (raw.size, or ReducedSize for MJPEG at `reduction`) so that nothing
// is allocated. kCorrupt for a short buffer or an undecodable or
// wrong-sized JPEG.
Status ToBgr(const RawFrame& raw, int reduction, cv::Mat& bgr);

// Counts the frames the driver dropped from its buffer sequence numbers.
class SequenceGaps {
 public:
  // The frames missing between the previous sequence number and `sequence`
  // (0 for the first frame after Reset, or a sequence that went backwards:
  // a restarted stream is not a drop).
  std::uint64_t Observe(std::uint32_t sequence);
  void Reset() { started_ = false; }

 private:
  bool started_ = false;
  std::uint32_t last_ = 0;
};

// The buffer's capture time on the steady clock. The kernel stamps buffers
// with CLOCK_MONOTONIC when V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC is set, which
// is the clock steady_clock reads on Linux; any other stamp (unknown, or
// copied from an output device) is replaced by `now`, and so is a stamp in
// the future or more than 10 s old (a driver bug must not move windows).
std::chrono::steady_clock::time_point CaptureTime(const timeval& stamp, std::uint32_t buffer_flags,
                                                  std::chrono::steady_clock::time_point now);

}  // namespace framescope::hal
