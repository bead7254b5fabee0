// Private: camera.source = "images:DIR", the folder's image files in name order.
#pragma once

#include <string>
#include <vector>

#include "framescope/hal/source.h"
#include "pacer.h"

namespace framescope::hal {

class ImageDirSource final : public Source {
 public:
  static Result<std::unique_ptr<Source>> Open(const std::string& dir,
                                              const config::CameraConfig& config);
  Status Read(Frame& frame) override;
  cv::Size frame_size() const override { return size_; }
  double fps() const override { return fps_; }
  std::uint64_t frames_expected() const override {
    return config_.at_end == config::AtEnd::kExit ? files_.size() : 0;
  }
  const SourceCounters& counters() const override { return counters_; }
  const std::string& name() const override { return name_; }

 private:
  ImageDirSource(std::string dir, const config::CameraConfig& config)
      : dir_(std::move(dir)),
        name_("images:" + dir_),
        config_(config),
        pacer_(config.pace == config::Pace::kNative) {}
  // Reads file `i` into frame.jpeg (the file's bytes) and decodes it.
  Status Load(std::size_t i, Frame& frame);

  std::string dir_;
  std::string name_;
  config::CameraConfig config_;
  std::vector<std::string> files_;  // fixed at open
  cv::Size size_;
  double fps_ = 10;
  std::size_t next_ = 0;
  std::uint64_t timeline_index_ = 0;  // continued by a loop (video_file_source.h)
  std::uint64_t seq_ = 0;
  std::uint64_t segment_ = 0;
  Pacer pacer_;
  SourceCounters counters_;
};

}  // namespace framescope::hal
