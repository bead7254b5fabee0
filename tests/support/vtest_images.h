// The first frames of vtest.avi as JPEG files, for tests that want a short
// "images:" source.
#pragma once

#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <string>

namespace framescope::testing {

inline constexpr const char* kVtestPath = "/usr/share/doc/opencv-doc/examples/data/vtest.avi";

// Writes frames 0..frames-1 as DIR/0000.jpg, ... (creating DIR); returns DIR.
inline std::string WriteVtestJpegs(const std::string& dir, int frames) {
  std::filesystem::create_directories(dir);
  cv::VideoCapture cap(kVtestPath);
  cv::Mat f;
  char name[32];
  for (int i = 0; i < frames && cap.read(f); ++i) {
    std::snprintf(name, sizeof name, "/%04d.jpg", i);
    cv::imwrite(dir + name, f);
  }
  return dir;
}

}  // namespace framescope::testing
