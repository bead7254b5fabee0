// Test helper: a small dataset in the BDD100K MOT 2020 layout, built on the
// spot (scenario/bdd100k.h): ROOT/images/track/val/VIDEO/VIDEO-000000N.jpg
// and ROOT/labels/box_track_20/val/VIDEO.json in the Scalabel format, one
// attribute value per video. Frames are plain images, or frames of a real
// recording when `footage` is given; boxes are what `boxes` says for each
// frame.
#pragma once

#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <string>
#include <vector>

namespace framescope::testing {

struct FixtureBox {
  std::string category;
  float x1, y1, x2, y2;
};

struct FixtureVideo {
  std::string name;
  std::string key;    // "timeofday", "weather" or "scene"; empty: no attributes
  std::string value;  // its value
};

// Writes the fixture; `boxes(video, frame, image)` gives each frame's boxes.
inline void WriteBdd100kFixture(
    const std::string& root, const std::vector<FixtureVideo>& videos, int frames_per_video,
    const std::string& footage = "", cv::Size size = {128, 72},
    const std::function<std::vector<FixtureBox>(int, int, const cv::Mat&)>& boxes = {}) {
  namespace fs = std::filesystem;
  const fs::path labels = fs::path(root) / "labels" / "box_track_20" / "val";
  fs::create_directories(labels);
  cv::VideoCapture cap;
  if (!footage.empty()) cap.open(footage);
  for (std::size_t v = 0; v < videos.size(); ++v) {
    const fs::path dir = fs::path(root) / "images" / "track" / "val" / videos[v].name;
    fs::create_directories(dir);
    nlohmann::json frames = nlohmann::json::array();
    for (int f = 0; f < frames_per_video; ++f) {
      char name[128];
      std::snprintf(name, sizeof name, "%s-%07d.jpg", videos[v].name.c_str(), f + 1);
      cv::Mat image;
      if (cap.isOpened() && cap.read(image)) {
        cv::resize(image, image, size);
      } else {
        image = cv::Mat(size, CV_8UC3, cv::Scalar(40.0 * (v % 5), 20.0 * f, 100));
      }
      cv::imwrite((dir / name).string(), image);
      nlohmann::json labels_json = nlohmann::json::array();
      if (boxes)
        for (const auto& b : boxes(static_cast<int>(v), f, image))
          labels_json.push_back(
              {{"id", std::to_string(labels_json.size())},
               {"category", b.category},
               {"attributes", {{"occluded", false}, {"truncated", false}}},
               {"box2d", {{"x1", b.x1}, {"y1", b.y1}, {"x2", b.x2}, {"y2", b.y2}}}});
      nlohmann::json frame = {{"name", name},
                              {"videoName", videos[v].name},
                              {"frameIndex", f},
                              {"labels", labels_json}};
      if (!videos[v].key.empty()) frame["attributes"] = {{videos[v].key, videos[v].value}};
      frames.push_back(frame);
    }
    std::ofstream(labels / (videos[v].name + ".json")) << frames.dump();
  }
}

}  // namespace framescope::testing
