#include "v4l2_frames.h"

#include <linux/videodev2.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <span>

#include "framescope/base/jpeg_size.h"

namespace framescope::hal {

std::uint32_t FourCc(PixelFormat f) {
  switch (f) {
    case PixelFormat::kMjpeg:
      return V4L2_PIX_FMT_MJPEG;
    case PixelFormat::kYuyv:
      return V4L2_PIX_FMT_YUYV;
    case PixelFormat::kNv12:
      return V4L2_PIX_FMT_NV12;
  }
  return 0;
}

const char* FormatName(PixelFormat f) {
  switch (f) {
    case PixelFormat::kMjpeg:
      return "MJPEG";
    case PixelFormat::kYuyv:
      return "YUYV";
    case PixelFormat::kNv12:
      return "NV12";
  }
  return "?";
}

std::string FourCcName(std::uint32_t fourcc) {
  std::string s;
  for (int i = 0; i < 4; ++i) {
    char c = static_cast<char>((fourcc >> (8 * i)) & 0xff);
    if (c < 0x20 || c > 0x7e) {
      char hex[16];
      std::snprintf(hex, sizeof hex, "0x%08x", fourcc);
      return hex;
    }
    s += c;
  }
  while (!s.empty() && s.back() == ' ') s.pop_back();
  return s;
}

Result<PixelFormat> ChooseFormat(config::CaptureFormat wanted,
                                 const std::vector<std::uint32_t>& offered,
                                 const std::string& device) {
  auto has = [&](PixelFormat f) {
    for (std::uint32_t o : offered)
      if (o == FourCc(f)) return true;
    // JPEG is MJPEG under another name on some older drivers.
    if (f == PixelFormat::kMjpeg)
      for (std::uint32_t o : offered)
        if (o == V4L2_PIX_FMT_JPEG) return true;
    return false;
  };
  std::vector<PixelFormat> order;
  switch (wanted) {
    case config::CaptureFormat::kAuto:
      order = {PixelFormat::kMjpeg, PixelFormat::kYuyv, PixelFormat::kNv12};
      break;
    case config::CaptureFormat::kMjpeg:
      order = {PixelFormat::kMjpeg};
      break;
    case config::CaptureFormat::kYuyv:
      order = {PixelFormat::kYuyv};
      break;
    case config::CaptureFormat::kNv12:
      order = {PixelFormat::kNv12};
      break;
  }
  for (PixelFormat f : order)
    if (has(f)) return f;
  std::string list;
  for (std::uint32_t o : offered) list += (list.empty() ? "" : ", ") + FourCcName(o);
  return InvalidArgument(
      "camera.format = \"" + std::string(config::Name(wanted)) + "\": " + device + " offers " +
      (list.empty() ? "no capture formats" : list) +
      (wanted == config::CaptureFormat::kAuto ? " (none of MJPEG, YUYV, NV12)" : ""));
}

cv::Size ReducedSize(cv::Size size, int reduction) {
  return {(size.width + reduction - 1) / reduction, (size.height + reduction - 1) / reduction};
}

int JpegReduction(cv::Size size, cv::Size min_size) {
  int best = 1;
  for (int r : {2, 4, 8}) {
    cv::Size s = ReducedSize(size, r);
    if (s.width >= min_size.width && s.height >= min_size.height) best = r;
  }
  return best;
}

Status ToBgr(const RawFrame& raw, int reduction, cv::Mat& bgr) {
  const int w = raw.size.width, h = raw.size.height;
  switch (raw.format) {
    case PixelFormat::kYuyv: {
      const std::size_t stride = raw.bytes_per_line ? raw.bytes_per_line : 2u * w;
      if (stride < 2u * w || raw.bytes < stride * (h - 1) + 2u * w)
        return Corrupt("YUYV frame of " + std::to_string(raw.bytes) + " bytes is short for " +
                       std::to_string(w) + "x" + std::to_string(h));
      if (bgr.size() != raw.size || bgr.type() != CV_8UC3)
        return Internal("YUYV: destination is not " + std::to_string(w) + "x" + std::to_string(h));
      cv::Mat src(h, w, CV_8UC2, const_cast<std::uint8_t*>(raw.data), stride);
      cv::cvtColor(src, bgr, cv::COLOR_YUV2BGR_YUYV);
      return Status::Ok();
    }
    case PixelFormat::kNv12: {
      // Single-planar NV12: h lines of Y, then h/2 lines of interleaved UV,
      // both with the same stride.
      const std::size_t stride =
          raw.bytes_per_line ? raw.bytes_per_line : static_cast<std::size_t>(w);
      if (w % 2 || h % 2) return Corrupt("NV12 frame size must be even");
      if (stride < static_cast<std::size_t>(w) || raw.bytes < stride * (h * 3 / 2 - 1) + w)
        return Corrupt("NV12 frame of " + std::to_string(raw.bytes) + " bytes is short for " +
                       std::to_string(w) + "x" + std::to_string(h));
      if (bgr.size() != raw.size || bgr.type() != CV_8UC3)
        return Internal("NV12: destination is not " + std::to_string(w) + "x" + std::to_string(h));
      cv::Mat src(h * 3 / 2, w, CV_8UC1, const_cast<std::uint8_t*>(raw.data), stride);
      cv::cvtColor(src, bgr, cv::COLOR_YUV2BGR_NV12);
      return Status::Ok();
    }
    case PixelFormat::kMjpeg: {
      if (raw.bytes < 4 || raw.data[0] != 0xff || raw.data[1] != 0xd8)
        return Corrupt("MJPEG frame does not start with a JPEG SOI marker");
      // The header first: a frame of another size would make the decoder
      // allocate for whatever it declares (issue 21). No end-of-image check:
      // some cameras send bytes after it.
      auto declared = JpegSize(std::span<const std::uint8_t>(raw.data, raw.bytes));
      if (!declared.ok()) return Corrupt("MJPEG frame: " + declared.status().message());
      if (declared->width != w || declared->height != h)
        return Corrupt("MJPEG frame declares " + std::to_string(declared->width) + "x" +
                       std::to_string(declared->height) + ", not the negotiated " +
                       std::to_string(w) + "x" + std::to_string(h));
      const cv::Size want = ReducedSize(raw.size, reduction);
      if (bgr.size() != want || bgr.type() != CV_8UC3)
        return Internal("MJPEG: destination is not the reduced size");
      const int flags = reduction == 8   ? cv::IMREAD_REDUCED_COLOR_8
                        : reduction == 4 ? cv::IMREAD_REDUCED_COLOR_4
                        : reduction == 2 ? cv::IMREAD_REDUCED_COLOR_2
                                         : cv::IMREAD_COLOR;
      // Camera frames are stored as captured; EXIF rotation would also
      // reallocate the destination.
      const int decode_flags = flags | cv::IMREAD_IGNORE_ORIENTATION;
      const cv::Mat buf(1, static_cast<int>(raw.bytes), CV_8UC1,
                        const_cast<std::uint8_t*>(raw.data));
      // imdecode into a Mat of the right size and type writes in place; a
      // frame of another size would reallocate it, so decode into a header
      // sharing bgr's pixels and check before trusting it.
      cv::Mat out = bgr;
      try {
        cv::imdecode(buf, decode_flags, &out);
      } catch (const cv::Exception& e) {
        return Corrupt(std::string("MJPEG frame does not decode: ") + e.what());
      }
      if (out.empty()) return Corrupt("MJPEG frame does not decode");
      if (out.data != bgr.data)
        return Corrupt("MJPEG frame decodes to " + std::to_string(out.cols) + "x" +
                       std::to_string(out.rows) + ", not the negotiated " + std::to_string(w) +
                       "x" + std::to_string(h));
      return Status::Ok();
    }
  }
  return Internal("unknown pixel format");
}

std::uint64_t SequenceGaps::Observe(std::uint32_t sequence) {
  std::uint64_t dropped = 0;
  // Unsigned difference: wraps correctly at 2^32.
  const std::uint32_t step = sequence - last_;
  if (started_ && step >= 1 && step < (1u << 31)) dropped = step - 1;
  started_ = true;
  last_ = sequence;
  return dropped;
}

std::chrono::steady_clock::time_point CaptureTime(const timeval& stamp, std::uint32_t buffer_flags,
                                                  std::chrono::steady_clock::time_point now) {
  if ((buffer_flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) != V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC)
    return now;
  const auto t = std::chrono::steady_clock::time_point(std::chrono::seconds(stamp.tv_sec) +
                                                       std::chrono::microseconds(stamp.tv_usec));
  if (t > now || now - t > std::chrono::seconds(10)) return now;
  return t;
}

}  // namespace framescope::hal
