#include "video_file_source.h"

#include <sys/stat.h>

#include <cerrno>
#include <cmath>
#include <thread>

namespace framescope::hal {
namespace {
// A decoder that fails this many frames in a row is at its end (or the
// rest of the file is unreadable); below that, failures are skipped frames.
constexpr int kMaxConsecutiveFailures = 16;
}  // namespace

Result<std::unique_ptr<Source>> VideoFileSource::Open(const std::string& path,
                                                      const config::CameraConfig& config) {
  struct stat st;
  if (::stat(path.c_str(), &st) != 0)
    return ErrnoStatus("camera.source: cannot open '" + path + "'", errno);
  if (S_ISDIR(st.st_mode))
    return InvalidArgument("camera.source: '" + path + "' is a directory (use \"images:" + path +
                           "\")");
  std::unique_ptr<VideoFileSource> src(new VideoFileSource(path, config));
  FS_RETURN_IF_ERROR(src->Reopen());
  return std::unique_ptr<Source>(std::move(src));
}

Status VideoFileSource::Reopen() {
  try {
    cap_.release();
    if (!cap_.open(path_, cv::CAP_FFMPEG) || !cap_.isOpened())
      return Corrupt("camera.source: '" + path_ + "' is not a video OpenCV can decode");
    size_ = cv::Size(static_cast<int>(cap_.get(cv::CAP_PROP_FRAME_WIDTH)),
                     static_cast<int>(cap_.get(cv::CAP_PROP_FRAME_HEIGHT)));
    double native_fps = cap_.get(cv::CAP_PROP_FPS);
    fps_ = config_.fps > 0 ? config_.fps
                           : (std::isfinite(native_fps) && native_fps > 0 ? native_fps : 30.0);
    frame_count_ = cap_.get(cv::CAP_PROP_FRAME_COUNT);
    if (size_.width <= 0 || size_.height <= 0)
      return Corrupt("camera.source: '" + path_ + "' has no decodable video stream");
  } catch (const cv::Exception& e) {
    return Corrupt("camera.source: '" + path_ + "': " + e.what());
  }
  pacer_.Restart();
  return Status::Ok();
}

Status VideoFileSource::Read(Frame& frame) {
  if (ended_) {
    if (config_.at_end == config::AtEnd::kIdle) {
      // Nothing will come; do not make the caller spin.
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      return Unavailable("camera.source: '" + path_ + "' ended (at_end = \"idle\")");
    }
    return EndOfStream("camera.source: '" + path_ + "' ended");
  }
  int failures = 0;
  while (true) {
    bool ok = false;
    try {
      ok = cap_.read(frame.bgr) && !frame.bgr.empty();
    } catch (const cv::Exception&) {
      ok = false;
    }
    if (ok) break;
    double pos = cap_.get(cv::CAP_PROP_POS_FRAMES);
    bool more_expected = frame_count_ > 0 && pos + 1 < frame_count_;
    if (more_expected && ++failures < kMaxConsecutiveFailures) {
      ++counters_.corrupt;
      ++timeline_index_;
      continue;
    }
    if (config_.at_end == config::AtEnd::kLoop && counters_.delivered > 0) {
      FS_RETURN_IF_ERROR(Reopen());
      ++counters_.loops;
      ++segment_;
      failures = 0;
      continue;
    }
    ended_ = true;
    return Read(frame);
  }
  frame.jpeg.clear();  // raw pixels: the store encodes once if selected
  frame.seq = seq_++;
  frame.segment = segment_;
  pacer_.Deliver(frame, timeline_index_, fps_);
  ++timeline_index_;
  ++counters_.delivered;
  return Status::Ok();
}

}  // namespace framescope::hal
