// Private: camera.source = "file:PATH", any video OpenCV's FFmpeg backend reads.
#pragma once

#include <opencv2/videoio.hpp>

#include "framescope/hal/source.h"
#include "pacer.h"

namespace framescope::hal {

class VideoFileSource final : public Source {
 public:
  static Result<std::unique_ptr<Source>> Open(const std::string& path,
                                              const config::CameraConfig& config);
  Status Read(Frame& frame) override;
  cv::Size frame_size() const override { return size_; }
  double fps() const override { return fps_; }
  std::uint64_t frames_expected() const override {
    return config_.at_end == config::AtEnd::kExit && frame_count_ > 0
               ? static_cast<std::uint64_t>(frame_count_)
               : 0;
  }
  const SourceCounters& counters() const override { return counters_; }
  const std::string& name() const override { return name_; }

 private:
  VideoFileSource(std::string path, const config::CameraConfig& config)
      : path_(std::move(path)),
        name_("file:" + path_),
        config_(config),
        pacer_(config.pace == config::Pace::kNative) {}
  Status Reopen();

  std::string path_;
  std::string name_;
  config::CameraConfig config_;
  cv::VideoCapture cap_;
  cv::Size size_;
  double fps_ = 0;
  double frame_count_ = 0;
  // The frame's place in the source's timeline, in frames (skipped corrupt
  // ones included). A loop continues it rather than starting again, so
  // stream time never goes back and a budget per hour of stream time keeps
  // refilling on a looped file (frame.h).
  std::uint64_t timeline_index_ = 0;
  std::uint64_t seq_ = 0;
  std::uint64_t segment_ = 0;
  bool ended_ = false;
  Pacer pacer_;
  SourceCounters counters_;
};

}  // namespace framescope::hal
