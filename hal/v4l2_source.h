// Private: camera.source = "v4l2:DEVICE". A V4L2 capture device that
// survives being unplugged: a device that fails (ENODEV, EIO) or delivers
// nothing for camera.timeout_ms is closed, counted once in
// counters().lost (with last_loss()), and reopened with exponential
// back-off up to camera.reopen_backoff_max_ms; frames after a reopen start a
// new segment. Read never blocks longer than about 100 ms, so the capture
// thread keeps beating while the device is away.
//
// The frame size is fixed by the first open (the pool's slots are sized to
// it): a device that comes back at another size is scaled to it.
#pragma once

#include <chrono>
#include <memory>
#include <optional>

#include "framescope/hal/source.h"
#include "v4l2_device.h"

namespace framescope::hal {

class V4l2Source final : public Source {
 public:
  static Result<std::unique_ptr<Source>> Open(const std::string& path,
                                              const config::CameraConfig& config,
                                              const SourceOptions& options);
  Status Read(Frame& frame) override { return Next(frame, true); }
  Status Skip(Frame& scratch) override { return Next(scratch, false); }
  cv::Size frame_size() const override { return size_; }
  double fps() const override { return fps_; }
  const SourceCounters& counters() const override { return counters_; }
  const std::string& name() const override { return name_; }
  std::string description() const override;
  std::string last_loss() const override { return last_loss_; }

 private:
  using Clock = std::chrono::steady_clock;
  V4l2Source(std::string path, const config::CameraConfig& config, const SourceOptions& options)
      : path_(std::move(path)), name_("v4l2:" + path_), config_(config), options_(options) {}
  Status Next(Frame& frame, bool decode);
  // Adopts a freshly opened device: decoded size, reduction, rate.
  void Adopt(std::unique_ptr<V4l2Device> device);
  Status Decode(const V4l2Buffer& buffer, Frame& frame);
  void Lose(const std::string& why);

  std::string path_;
  std::string name_;
  config::CameraConfig config_;
  SourceOptions options_;
  std::unique_ptr<V4l2Device> device_;  // null while the device is lost
  V4l2Granted granted_;                 // the last open's
  cv::Size size_;                       // decoded size of the first open: the slots' size
  int reduction_ = 1;                   // MJPEG DCT scaling of the current open
  cv::Mat rescale_;  // a device back at another size decodes here, then scales to size_
  double fps_ = 30;
  SequenceGaps gaps_;
  Clock::time_point last_frame_{};
  Clock::time_point next_reopen_{};
  std::chrono::milliseconds backoff_{0};
  std::optional<Clock::time_point> first_capture_;  // stream time counts from here
  std::uint64_t seq_ = 0;
  std::uint64_t segment_ = 0;
  std::string last_loss_;
  SourceCounters counters_;
};

}  // namespace framescope::hal
