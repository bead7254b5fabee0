#include "framescope/learning/head.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <fstream>

#include "framescope/learning/targets.h"

namespace framescope::learning {
namespace {

BackboneInfo Info() {
  return {"centernet-backbone.onnx", "feature_map", 384, 288};
}

std::string TempDir() {
  char tmpl[] = "/tmp/head_test.XXXXXX";
  return mkdtemp(tmpl);
}

TEST(Targets, PeakAtTheCentreCellWithItsRegression) {
  // A 120 x 60 box centred at (250, 150) on a 400 x 300 frame, grid 8 x 6:
  // 50-pixel cells; centre (5.0, 3.0) in cells; size 2.4 x 1.2 cells.
  std::vector<Box> boxes = {{0, 1, 190, 120, 310, 180}};
  const std::vector<int> classes = {0, 2};
  auto t = EncodeTargets(boxes, classes, 8, 6, 400, 300);
  ASSERT_EQ(t.heat.rows(), 2);
  ASSERT_EQ(t.heat.cols(), 48);
  EXPECT_EQ(t.positives, 1);
  EXPECT_FLOAT_EQ(t.heat(0, 3 * 8 + 5), 1.0f);
  EXPECT_EQ(t.heat.row(1).maxCoeff(), 0.0f) << "no car";
  ASSERT_EQ(t.regression.size(), 1u);
  EXPECT_EQ(t.regression[0].cell, 29);
  EXPECT_NEAR(t.regression[0].value[0], std::log(2.4f), 1e-5);
  EXPECT_NEAR(t.regression[0].value[1], std::log(1.2f), 1e-5);
  EXPECT_NEAR(t.regression[0].value[2], 0.0f, 1e-5);
  EXPECT_NEAR(t.regression[0].value[3], 0.0f, 1e-5);
  // Ignored: a class the head lacks, a sub-pixel box.
  std::vector<Box> others = {{1, 1, 0, 0, 100, 100}, {0, 1, 10, 10, 10.5f, 30}};
  EXPECT_EQ(EncodeTargets(others, classes, 8, 6, 400, 300).positives, 0);
}

TEST(Targets, GaussianRadiusMatchesCenterNet) {
  // CenterNet's gaussian_radius((10, 20), 0.7) = 3.6779 (its third case).
  EXPECT_NEAR(GaussianRadius(10, 20), 3.6779, 1e-3);
  EXPECT_EQ(GaussianRadius(0, 0), 0.0f);
}

TEST(Head, DecodesAPlantedPeakIntoItsBox) {
  Eigen::VectorXf mean = Eigen::VectorXf::Zero(3), sd = Eigen::VectorXf::Ones(3);
  auto head = DetectionHead::Fresh({0, 2}, mean, sd, Info());
  // Output 0 (person) reads channel 0 with weight 10; log sizes from
  // channels 1 and 2; offsets 0.5.
  head.weights()(0, 0) = 10;
  head.weights()(2, 1) = 1;
  head.weights()(3, 2) = 1;
  head.bias()(4) = 0.5f;
  head.bias()(5) = 0.5f;
  head.Fold();
  // Grid 4 x 3, channels x cells row-major.
  std::vector<float> map(3 * 12, 0.0f);
  const int cell = 1 * 4 + 2;
  map[0 * 12 + cell] = 1.0f;  // person here
  for (int c = 0; c < 12; ++c) map[1 * 12 + c] = std::log(2.0f), map[2 * 12 + c] = std::log(1.5f);
  FeatureMapView view{map.data(), 3, 3, 4};
  Eigen::MatrixXf scratch;
  auto boxes = head.Detect(view, 400, 300, DecodeOptions{}, scratch);
  ASSERT_EQ(boxes.size(), 1u);
  EXPECT_EQ(boxes[0].class_id, 0);
  EXPECT_GT(boxes[0].score, 0.99f);
  // Cells are 100 x 100; centre (2.5, 1.5) cells = (250, 150); size 200 x 150.
  EXPECT_NEAR(boxes[0].x1, 150, 1e-3);
  EXPECT_NEAR(boxes[0].y1, 75, 1e-3);
  EXPECT_NEAR(boxes[0].x2, 350, 1e-3);
  EXPECT_NEAR(boxes[0].y2, 225, 1e-3);
  // Below the threshold: nothing.
  DecodeOptions strict;
  strict.score_threshold = 0.9999999f;
  EXPECT_TRUE(head.Detect(view, 400, 300, strict, scratch).empty());
}

TEST(Head, StandardisationIsPartOfTheHead) {
  Eigen::VectorXf mean(2), sd(2);
  mean << 5, -1;
  sd << 2, 0.5;
  auto head = DetectionHead::Fresh({0}, mean, sd, Info());
  head.weights()(0, 0) = 1;  // z = (f0 - 5) / 2 - 2.19
  head.weights()(0, 1) = 3;  // + 3 (f1 + 1) / 0.5
  head.Fold();
  std::vector<float> map = {9, 0};  // one cell: f0 = 9, f1 = 0
  Eigen::MatrixXf z;
  head.Forward({map.data(), 2, 1, 1}, z);
  EXPECT_NEAR(z(0, 0), 2.0f + 6.0f + DetectionHead::kPriorLogit, 1e-5);
}

TEST(Head, SaveAndLoadRoundTripExactly) {
  Eigen::VectorXf mean = Eigen::VectorXf::LinSpaced(5, -1, 1),
                  sd = Eigen::VectorXf::Constant(5, 0.3f);
  auto head = DetectionHead::Fresh({0, 2}, mean, sd, Info());
  head.weights().setRandom();
  head.bias().setRandom();
  head.Fold();
  const std::string dir = TempDir();
  ASSERT_TRUE(head.Save(dir + "/head.json").ok());
  auto back = DetectionHead::Load(dir + "/head.json");
  ASSERT_TRUE(back.ok()) << back.status().message();
  EXPECT_EQ(back->class_ids(), head.class_ids());
  EXPECT_EQ(back->weights(), head.weights());
  EXPECT_EQ(back->bias(), head.bias());
  EXPECT_EQ(back->mean(), head.mean());
  EXPECT_EQ(back->inv_std(), head.inv_std());
  EXPECT_EQ(back->backbone().input_width, 384);
  std::system(("rm -rf " + dir).c_str());
}

TEST(Head, LoadNamesTheFileAndTheField) {
  const std::string dir = TempDir();
  auto write = [&](const std::string& text) {
    std::ofstream(dir + "/h.json") << text;
    return DetectionHead::Load(dir + "/h.json");
  };
  auto r = write("not json");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find(dir + "/h.json"), std::string::npos);
  r = write(R"({"format":"framescope-head","version":1,"classes":[0],"channels":2,
    "backbone":{"model":"m","output":"o","input_width":8,"input_height":8},
    "mean":[0,0],"inv_std":[1,1],"bias":[0,0,0,0,0],"weights":[1,2,3]})");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("'weights' has 3 numbers, expected 10"), std::string::npos)
      << r.status().message();
  r = write(R"({"format":"framescope-head","version":1,"classes":[0],"channels":2,
    "backbone":{"model":"m","output":"o","input_width":8,"input_height":8},
    "mean":[0,"x"],"inv_std":[1,1],"bias":[0,0,0,0,0],"weights":[0,0,0,0,0,0,0,0,0,0]})");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("'mean'[1] is not a finite number"), std::string::npos);
  EXPECT_FALSE(DetectionHead::Load(dir + "/missing.json").ok());
  std::system(("rm -rf " + dir).c_str());
}

TEST(Nms, DropsOverlapsOfTheSameClassOnly) {
  std::vector<Box> boxes = {{0, 0.5f, 0, 0, 10, 10},
                            {0, 0.9f, 1, 0, 11, 10},
                            {2, 0.8f, 0, 0, 10, 10},
                            {0, 0.7f, 50, 50, 60, 60}};
  auto kept = Nms(boxes, 0.5f, 100);
  ASSERT_EQ(kept.size(), 3u);
  EXPECT_FLOAT_EQ(kept[0].score, 0.9f);
  EXPECT_EQ(kept[1].class_id, 2);
  EXPECT_FLOAT_EQ(kept[2].score, 0.7f);
  EXPECT_EQ(Nms(boxes, 0.5f, 1).size(), 1u);
}

}  // namespace
}  // namespace framescope::learning
