#include "v4l2_source.h"

#include <cstdio>
#include <opencv2/imgproc.hpp>
#include <thread>

namespace framescope::hal {
namespace {
constexpr std::chrono::milliseconds kPollSlice{100};
constexpr std::chrono::milliseconds kFirstBackoff{100};
}  // namespace

Result<std::unique_ptr<Source>> V4l2Source::Open(const std::string& path,
                                                 const config::CameraConfig& config,
                                                 const SourceOptions& options) {
  FS_ASSIGN_OR_RETURN(auto device, V4l2Device::Open(path, config));
  std::unique_ptr<V4l2Source> src(new V4l2Source(path, config, options));
  src->Adopt(std::move(device));
  return std::unique_ptr<Source>(std::move(src));
}

void V4l2Source::Adopt(std::unique_ptr<V4l2Device> device) {
  device_ = std::move(device);
  granted_ = device_->granted();
  reduction_ = granted_.format == PixelFormat::kMjpeg
                   ? JpegReduction(granted_.size, options_.min_decode_size)
                   : 1;
  const cv::Size decoded = ReducedSize(granted_.size, reduction_);
  if (size_.empty()) {
    size_ = decoded;
    fps_ = granted_.fps > 0 ? granted_.fps : (config_.fps > 0 ? config_.fps : 30.0);
  }
  if (decoded != size_)
    rescale_.create(decoded, CV_8UC3);
  else
    rescale_.release();
  gaps_.Reset();
  last_frame_ = Clock::now();
  backoff_ = std::chrono::milliseconds(0);
}

std::string V4l2Source::description() const {
  char buf[256];
  std::snprintf(buf, sizeof buf, "%s %dx%d at %.2f fps granted by %s (%s), %u mmap buffers%s",
                FormatName(granted_.format), granted_.size.width, granted_.size.height,
                granted_.fps, granted_.card.c_str(), granted_.driver.c_str(), granted_.buffers,
                reduction_ > 1 ? ", decoded at 1/" : "");
  std::string s = buf;
  if (reduction_ > 1) s += std::to_string(reduction_) + " scale";
  return s;
}

void V4l2Source::Lose(const std::string& why) {
  device_.reset();  // streams off, unmaps and closes
  last_loss_ = why;
  ++counters_.lost;
  backoff_ = kFirstBackoff;
  next_reopen_ = Clock::now() + backoff_;
}

Status V4l2Source::Next(Frame& frame, bool decode) {
  if (!device_) {
    const auto now = Clock::now();
    if (now < next_reopen_) {
      std::this_thread::sleep_for(std::min<Clock::duration>(kPollSlice, next_reopen_ - now));
      return Unavailable(name_ + ": lost (" + last_loss_ + "), reopening");
    }
    auto device = V4l2Device::Open(path_, config_);
    if (!device.ok()) {
      backoff_ = std::min(backoff_ * 2, std::chrono::milliseconds(config_.reopen_backoff_max_ms));
      next_reopen_ = Clock::now() + backoff_;
      return Unavailable(device.status().message());
    }
    Adopt(std::move(device).value());
    ++counters_.reopened;
    ++segment_;  // windows never span the time the camera was away
  }
  const int wait_ms =
      static_cast<int>(std::min<std::int64_t>(kPollSlice.count(), config_.timeout_ms));
  V4l2Buffer buffer;
  Status s = device_->Dequeue(wait_ms, buffer);
  const auto now = Clock::now();
  if (s.code() == Code::kUnavailable) {
    if (now - last_frame_ > std::chrono::milliseconds(config_.timeout_ms)) {
      Lose("no frame for " + std::to_string(config_.timeout_ms) + " ms (camera.timeout_ms)");
    }
    return s;
  }
  if (s.code() == Code::kCorrupt) {
    last_frame_ = now;
    ++counters_.corrupt;
    return s;
  }
  if (!s.ok()) {
    Lose(s.message());
    return Unavailable(name_ + ": " + s.message());
  }
  last_frame_ = now;
  counters_.dropped += gaps_.Observe(buffer.sequence);
  Status decoded = decode ? Decode(buffer, frame) : Status::Ok();
  // The pixels are converted (or copied) out of the driver's buffer before
  // it goes back; a requeue that fails means the device is gone, and the
  // frame in hand is still good.
  Status requeued = device_->Requeue(buffer);
  if (!requeued.ok()) Lose(requeued.message());
  if (!decoded.ok()) {
    ++counters_.corrupt;
    return decoded;
  }
  frame.captured_mono = CaptureTime(buffer.timestamp, buffer.flags, now);
  frame.captured_wall =
      std::chrono::system_clock::now() -
      std::chrono::duration_cast<std::chrono::system_clock::duration>(now - frame.captured_mono);
  if (!first_capture_) first_capture_ = frame.captured_mono;
  frame.stream_time = frame.captured_mono - *first_capture_;
  frame.seq = seq_++;
  frame.segment = segment_;
  ++counters_.delivered;
  return Status::Ok();
}

Status V4l2Source::Decode(const V4l2Buffer& buffer, Frame& frame) {
  if (granted_.format == PixelFormat::kMjpeg) {
    // The camera's own bytes, stored unchanged if the frame is selected.
    // assign() reuses the vector's capacity: it grows to the largest frame
    // once, then stays.
    frame.jpeg.assign(buffer.raw.data, buffer.raw.data + buffer.raw.bytes);
  } else {
    frame.jpeg.clear();
  }
  if (rescale_.empty()) return ToBgr(buffer.raw, reduction_, frame.bgr);
  FS_RETURN_IF_ERROR(ToBgr(buffer.raw, reduction_, rescale_));
  cv::resize(rescale_, frame.bgr, size_, 0, 0, cv::INTER_AREA);
  return Status::Ok();
}

}  // namespace framescope::hal
