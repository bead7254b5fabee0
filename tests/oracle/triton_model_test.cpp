// docs/triton/framescope-oracle (the oracle as a Triton Python-backend
// model) against framescope-oracle's own detector: its execute() runs in
// Debian's python3 with python3-opencv and the real centernet.onnx, under
// the stand-in for triton_python_backend_utils in tests/oracle/triton/, on
// the vtest.avi JPEGs the server test uses, and must give the same
// detections (tests/oracle/triton/check_model.py compares).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "../support/process.h"
#include "../support/temp_dir.h"
#include "framescope/oracle/detector.h"
#include "oracle_support.h"

namespace {

namespace fs = std::filesystem;
using framescope::testing::RunShell;
using framescope::testing::TempDir;

const std::string kSource = FRAMESCOPE_SOURCE_DIR;

class TritonModel : public ::testing::Test {
 protected:
  void SetUp() override {
    // A model repository as Triton reads it, the model file linked in.
    const fs::path model = repo_ / "framescope-oracle";
    fs::create_directories(model / "1");
    fs::copy_file(kSource + "/docs/triton/framescope-oracle/config.pbtxt", model / "config.pbtxt");
    fs::copy_file(kSource + "/docs/triton/framescope-oracle/1/model.py", model / "1/model.py");
    fs::create_symlink(std::string(FRAMESCOPE_MODELS_DIR) + "/centernet.onnx",
                       model / "1/centernet.onnx");
    framescope::oracle::DetectorOptions o;
    o.model_path = std::string(FRAMESCOPE_MODELS_DIR) + "/centernet.onnx";
    auto detector = framescope::oracle::Detector::Load(o);
    ASSERT_TRUE(detector.ok()) << detector.status().message();
    expected_["model_version"] = (*detector)->version();
    expected_["images"] = nlohmann::json::array();
    int i = 0;
    for (const auto& jpeg : framescope::testing::VtestJpegs(4)) {
      const std::string path = dir_.path() + "/frame-" + std::to_string(i) + ".jpg";
      std::ofstream(path, std::ios::binary)
          .write(reinterpret_cast<const char*>(jpeg.data()),
                 static_cast<std::streamsize>(jpeg.size()));
      images_ += " " + path;
      auto dets = (*detector)->DetectEncoded(jpeg);
      ASSERT_TRUE(dets.ok()) << dets.status().message();
      nlohmann::json rows = nlohmann::json::array();
      for (const auto& d : *dets) rows.push_back({i, d.class_id, d.score, d.x1, d.y1, d.x2, d.y2});
      detections_ += dets->size();
      expected_["images"].push_back(rows);
      ++i;
    }
  }
  framescope::testing::Ran Check(const nlohmann::json& expected) {
    const std::string path = dir_.path() + "/expected.json";
    std::ofstream(path) << expected.dump();
    // Debian's python3 (python3-opencv, python3-numpy), not another on PATH.
    return RunShell("/usr/bin/python3 " + kSource + "/tests/oracle/triton/check_model.py " +
                        repo_.string() + " " + path + images_ + " 2>&1",
                    dir_.path());
  }

  TempDir dir_{"framescope-triton"};
  fs::path repo_ = fs::path(dir_.path()) / "models";
  nlohmann::json expected_;
  std::string images_;
  std::size_t detections_ = 0;
};

TEST_F(TritonModel, ExecuteGivesTheDetectionsOfFramescopeOracle) {
  ASSERT_GT(detections_, 10u) << "vtest's frames have people in them";
  auto r = Check(expected_);
  EXPECT_EQ(r.exit_code, 0) << r.out;
  EXPECT_NE(r.out.find("4 images, " + std::to_string(detections_) +
                       " detections: same as the C++ detector"),
            std::string::npos)
      << r.out;
}

TEST_F(TritonModel, TheComparisonSeesAMovedBoxAndAMissingDetection) {
  nlohmann::json moved = expected_;
  moved["images"][0][0][3] = moved["images"][0][0][3].get<double>() + 3.0;
  moved["images"][1].erase(moved["images"][1].size() - 1);
  auto r = Check(moved);
  EXPECT_EQ(r.exit_code, 1) << r.out;
  EXPECT_NE(r.out.find("image 0 detection 0:"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("image 1: "), std::string::npos) << r.out;
}

}  // namespace
