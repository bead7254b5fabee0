// Private: one open V4L2 capture device streaming into mmap buffers.
//
// Open() checks the capabilities (video capture + streaming I/O), picks and
// sets the pixel format, size and frame rate (reporting what the driver
// granted, which may differ), maps `buffers` driver buffers, queues them all
// and starts streaming. The destructor stops streaming, unmaps and closes:
// every resource is owned here.
//
// Thread-safety: one thread (the capture thread).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "framescope/base/status.h"
#include "framescope/base/unique_fd.h"
#include "framescope/config/config.h"
#include "v4l2_frames.h"

namespace framescope::hal {

// What the driver granted.
struct V4l2Granted {
  std::string driver;  // "vivid"
  std::string card;    // "vivid", "HD Pro Webcam C920"
  PixelFormat format = PixelFormat::kYuyv;
  cv::Size size;
  std::uint32_t bytes_per_line = 0;
  std::uint32_t size_image = 0;
  double fps = 0;  // 0 when the driver does not report a frame interval
  std::uint32_t buffers = 0;
};

// A dequeued buffer; valid until Requeue.
struct V4l2Buffer {
  std::uint32_t index = 0;
  RawFrame raw{};
  std::uint32_t sequence = 0;
  std::uint32_t flags = 0;
  timeval timestamp{};
};

class V4l2Device {
 public:
  static Result<std::unique_ptr<V4l2Device>> Open(const std::string& path,
                                                  const config::CameraConfig& config);
  ~V4l2Device();
  V4l2Device(const V4l2Device&) = delete;
  V4l2Device& operator=(const V4l2Device&) = delete;

  // Waits up to `wait_ms` for a filled buffer. ok: `out` holds one (hand it
  // back with Requeue); kUnavailable: none yet; anything else: the device
  // is gone or broken (ENODEV on unplug, EIO), and this object is done.
  // Buffers the driver flags V4L2_BUF_FLAG_ERROR come back as kCorrupt
  // (already requeued).
  Status Dequeue(int wait_ms, V4l2Buffer& out);
  Status Requeue(const V4l2Buffer& buffer);

  const V4l2Granted& granted() const { return granted_; }

 private:
  struct Mapping {
    void* addr = nullptr;
    std::size_t length = 0;
  };
  V4l2Device(std::string path, UniqueFd fd) : path_(std::move(path)), fd_(std::move(fd)) {}
  Status Negotiate(const config::CameraConfig& config);
  Status MapAndStream(std::uint32_t count);
  // ioctl, retried on EINTR a bounded number of times; -1 with errno set.
  int Ioctl(unsigned long request, void* arg);

  std::string path_;
  UniqueFd fd_;
  V4l2Granted granted_;
  std::vector<Mapping> mappings_;
  bool streaming_ = false;
};

}  // namespace framescope::hal
