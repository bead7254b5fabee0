#include "image_dir_source.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <thread>

#include "framescope/base/read_file.h"

namespace framescope::hal {
namespace {

bool IsImageName(const std::string& name) {
  auto dot = name.rfind('.');
  if (dot == std::string::npos) return false;
  std::string ext = name.substr(dot + 1);
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return std::tolower(c); });
  for (const char* e : {"jpg", "jpeg", "png", "bmp", "ppm", "pgm", "pnm", "tif", "tiff", "webp"})
    if (ext == e) return true;
  return false;
}

bool IsJpeg(const std::vector<std::uint8_t>& b) {
  return b.size() >= 3 && b[0] == 0xFF && b[1] == 0xD8 && b[2] == 0xFF;
}

}  // namespace

Result<std::unique_ptr<Source>> ImageDirSource::Open(const std::string& dir,
                                                     const config::CameraConfig& config) {
  std::unique_ptr<ImageDirSource> src(new ImageDirSource(dir, config));
  std::error_code ec;
  std::filesystem::directory_iterator it(dir, ec);
  if (ec)
    return Status(ec == std::errc::no_such_file_or_directory ? Code::kNotFound : Code::kIo,
                  "camera.source: cannot read folder '" + dir + "': " + ec.message());
  for (const auto& entry : it) {
    std::string name = entry.path().filename().string();
    if (entry.is_regular_file(ec) && IsImageName(name))
      src->files_.push_back(entry.path().string());
  }
  std::sort(src->files_.begin(), src->files_.end());
  if (src->files_.empty())
    return NotFound("camera.source: no image files (jpg, png, bmp, ppm, tiff, webp) in '" + dir +
                    "'");
  src->fps_ = config.fps > 0 ? config.fps : 10.0;
  // The first decodable image sets the frame size.
  Frame probe;
  for (std::size_t i = 0; i < src->files_.size() && src->size_.empty(); ++i)
    if (src->Load(i, probe).ok()) src->size_ = probe.bgr.size();
  if (src->size_.empty()) return Corrupt("camera.source: no decodable image in '" + dir + "'");
  return std::unique_ptr<Source>(std::move(src));
}

Status ImageDirSource::Load(std::size_t i, Frame& frame) {
  const std::string& path = files_[i];
  // Reuses the slot's capacity once warmed up.
  if (Status s = ReadFileInto(path, frame.jpeg); !s.ok()) return s;
  try {
    // Not the in-place overload: on a decode failure it leaves the previous
    // frame's pixels in place and returns them as if decoded.
    cv::Mat decoded = cv::imdecode(frame.jpeg, cv::IMREAD_COLOR);
    if (decoded.empty()) return Corrupt("'" + path + "' is not a decodable image");
    frame.bgr = decoded;
  } catch (const cv::Exception& e) {
    return Corrupt("'" + path + "': " + e.what());
  }
  if (!IsJpeg(frame.jpeg)) frame.jpeg.clear();  // only a JPEG passes through untouched
  return Status::Ok();
}

Status ImageDirSource::Read(Frame& frame) {
  while (true) {
    if (next_ == files_.size()) {
      if (config_.at_end == config::AtEnd::kLoop) {
        next_ = 0;
        ++segment_;
        ++counters_.loops;
        pacer_.Restart();
      } else if (config_.at_end == config::AtEnd::kIdle) {
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
        return Unavailable("camera.source: '" + dir_ + "' ended (at_end = \"idle\")");
      } else {
        return EndOfStream("camera.source: '" + dir_ + "' ended");
      }
    }
    std::size_t i = next_++;
    std::uint64_t index = timeline_index_++;
    Status s = Load(i, frame);
    if (!s.ok()) {
      ++counters_.corrupt;
      if (s.code() == Code::kCorrupt || s.code() == Code::kIo || s.code() == Code::kNotFound)
        continue;
      return s;
    }
    frame.seq = seq_++;
    frame.segment = segment_;
    pacer_.Deliver(frame, index, fps_);
    ++counters_.delivered;
    return Status::Ok();
  }
}

}  // namespace framescope::hal
