#include "framescope/learning/head.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>

#include "framescope/learning/targets.h"
#include "lifted_head.h"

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
  HeadScratch scratch;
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
  HeadScratch z;
  head.Forward({map.data(), 2, 1, 1}, z);
  EXPECT_NEAR(z.logits(0, 0), 2.0f + 6.0f + DetectionHead::kPriorLogit, 1e-5);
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

// The lift is a 3x3 depthwise convolution with zero padding: against a
// direct sum over the taps, on a map with every border.
TEST(LiftedHead, LiftIsADepthwiseConvolutionWithZeroPadding) {
  constexpr int kC = 3, kH = 4, kW = 5;
  const auto head = testing::LiftedHead({0}, kC, {2, 0, 1, 2}, 7, "edge-distances");
  ASSERT_TRUE(head.ok()) << head.status().message();
  ASSERT_TRUE(head->lifted());
  EXPECT_EQ(head->channels(), kC);
  EXPECT_EQ(head->features(), 4);
  std::vector<float> map(kC * kH * kW);
  for (std::size_t i = 0; i < map.size(); ++i) map[i] = std::sin(static_cast<float>(i) * 0.7f);
  HeadScratch scratch;
  const auto f = head->Features({map.data(), kC, kH, kW}, scratch);
  ASSERT_EQ(f.rows(), kH * kW);
  ASSERT_EQ(f.cols(), 4);
  const int source[4] = {2, 0, 1, 2};
  for (int feat = 0; feat < 4; ++feat)
    for (int y = 0; y < kH; ++y)
      for (int x = 0; x < kW; ++x) {
        double want = 0;
        for (int ky = 0; ky < 3; ++ky)
          for (int kx = 0; kx < 3; ++kx) {
            const int yy = y + ky - 1, xx = x + kx - 1;
            if (yy < 0 || xx < 0 || yy >= kH || xx >= kW) continue;
            want += static_cast<double>(testing::LiftTap(feat, ky * 3 + kx)) *
                    static_cast<double>(
                        map[static_cast<std::size_t>((source[feat] * kH + yy) * kW + xx)]);
          }
        EXPECT_NEAR(f(y * kW + x, feat), want, 1e-5) << feat << " " << y << " " << x;
      }
}

// Edge distances: the box is (x*stride - l*u, y*stride - t*u, x*stride +
// r*u, y*stride + b*u) in input pixels, scaled to the frame; the targets
// are the inverse, so decoding the targets at their cell gives the box back.
TEST(LiftedHead, EdgeDistancesDecodeAndEncodeAreInverse) {
  // Input 64 x 48, grid 16 x 12 (stride 4), frame 640 x 480 (x10), unit 2 px.
  auto head = testing::LiftedHead({0, 2}, 2, {0, 1}, 3, "edge-distances", 2.0f, 64, 48);
  ASSERT_TRUE(head.ok()) << head.status().message();
  const std::vector<Box> boxes = {{2, 1, 203, 118, 371, 260}};
  const Targets t = EncodeTargets(boxes, *head, 16, 12, 640, 480);
  ASSERT_EQ(t.regression.size(), 1u);
  EXPECT_EQ(t.regression[0].class_index, 1);
  // Centre (287, 189) frame px = cell (7.175, 4.725): cell (7, 4), its
  // corner (280, 160) frame px; 1 unit = 2 input px = 20 frame px.
  EXPECT_EQ(t.regression[0].cell, 4 * 16 + 7);
  EXPECT_NEAR(t.regression[0].value[0], (280 - 203) / 20.0, 1e-4);
  EXPECT_NEAR(t.regression[0].value[1], (160 - 118) / 20.0, 1e-4);
  EXPECT_NEAR(t.regression[0].value[2], (371 - 280) / 20.0, 1e-4);
  EXPECT_NEAR(t.regression[0].value[3], (260 - 160) / 20.0, 1e-4);
  // Logits that are the targets, a confident car at that cell only.
  Eigen::MatrixXf logits = Eigen::MatrixXf::Constant(head->outputs(), 16 * 12, -9);
  logits(1, t.regression[0].cell) = 5;
  for (int i = 0; i < 4; ++i) logits(2 + i, t.regression[0].cell) = t.regression[0].value[i];
  const auto out = head->Decode(logits, 16, 12, 640, 480, DecodeOptions{});
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].class_id, 2);
  EXPECT_NEAR(out[0].x1, 203, 1e-3);
  EXPECT_NEAR(out[0].y1, 118, 1e-3);
  EXPECT_NEAR(out[0].x2, 371, 1e-3);
  EXPECT_NEAR(out[0].y2, 260, 1e-3);
  // Negative distances make an inside-out box: no detection, not a crash.
  for (int i = 0; i < 4; ++i) logits(2 + i, t.regression[0].cell) = -1;
  EXPECT_TRUE(head->Decode(logits, 16, 12, 640, 480, DecodeOptions{}).empty());
}

TEST(LiftedHead, SavesAsVersion2AndLoadsBackExactly) {
  auto head = testing::LiftedHead({0, 2, 7}, 3, {0, 1, 2, 0, 1, 2}, 11, "edge-distances", 16.0f);
  ASSERT_TRUE(head.ok()) << head.status().message();
  const std::string dir = TempDir();
  ASSERT_TRUE(head->Save(dir + "/head.json").ok());
  std::string text(1 << 20, '\0');
  std::FILE* in = std::fopen((dir + "/head.json").c_str(), "rb");
  ASSERT_NE(in, nullptr);
  text.resize(std::fread(text.data(), 1, text.size(), in));
  std::fclose(in);
  EXPECT_NE(text.find("\"version\":2"), std::string::npos);
  auto back = DetectionHead::Load(dir + "/head.json");
  ASSERT_TRUE(back.ok()) << back.status().message();
  EXPECT_EQ(back->box_encoding(), BoxEncoding::kEdgeDistances);
  EXPECT_EQ(back->box_unit_px(), 16.0f);
  EXPECT_EQ(back->features(), 6);
  EXPECT_EQ(back->channels(), 3);
  EXPECT_EQ(back->weights(), head->weights());
  std::vector<float> map(3 * 2 * 3);
  for (std::size_t i = 0; i < map.size(); ++i) map[i] = static_cast<float>(i % 5) - 2;
  HeadScratch a, b;
  head->Forward({map.data(), 3, 2, 3}, a);
  back->Forward({map.data(), 3, 2, 3}, b);
  EXPECT_EQ(a.logits, b.logits);
  std::system(("rm -rf " + dir).c_str());
}

TEST(LiftedHead, WithClassesKeepsThoseRowsInThatOrder) {
  auto head = testing::LiftedHead({0, 1, 2}, 2, {0, 1}, 5, "edge-distances");
  ASSERT_TRUE(head.ok());
  auto narrowed = head->WithClasses({2, 0});
  ASSERT_TRUE(narrowed.ok()) << narrowed.status().message();
  EXPECT_EQ(narrowed->class_ids(), (std::vector<int>{2, 0}));
  EXPECT_EQ(narrowed->weights().row(0), head->weights().row(2));
  EXPECT_EQ(narrowed->weights().row(1), head->weights().row(0));
  EXPECT_EQ(narrowed->weights().bottomRows(4), head->weights().bottomRows(4));
  EXPECT_EQ(narrowed->bias()(0), head->bias()(2));
  auto missing = head->WithClasses({0, 5});
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.status().message().find("class 5"), std::string::npos);
}

TEST(LiftedHead, Version2FieldsAreChecked) {
  const std::string dir = TempDir();
  auto load = [&](const std::string& extra, int features = 2) {
    std::ofstream(dir + "/h.json") << R"({"format":"framescope-head","version":2,"classes":[0],
      "channels":1,"features":)" << features
                                   << R"(,"backbone":{"model":"m","output":"o",
      "input_width":8,"input_height":8},"mean":[0,0],"inv_std":[1,1],"bias":[0,0,0,0,0],
      "weights":[0,0,0,0,0,0,0,0,0,0])"
                                   << extra << "}";
    return DetectionHead::Load(dir + "/h.json");
  };
  auto r = load(R"(,"box_encoding":"corners","box_unit_px":1)");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("'box_encoding'"), std::string::npos) << r.status().message();
  r = load(R"(,"box_encoding":"edge-distances","box_unit_px":0)");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("'box_unit_px'"), std::string::npos);
  r = load(R"(,"box_encoding":"edge-distances","box_unit_px":4)");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("no 'lift'"), std::string::npos) << r.status().message();
  r = load(R"(,"box_encoding":"edge-distances","box_unit_px":4,
      "lift":{"source":[0,3],"weights":[0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0]})");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("'lift.source'"), std::string::npos) << r.status().message();
  r = load(R"(,"box_encoding":"edge-distances","box_unit_px":4,
      "lift":{"source":[0,0],"weights":[0,0,0]})");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("'weights'"), std::string::npos) << r.status().message();
  r = load(R"(,"box_encoding":"edge-distances","box_unit_px":4,
      "lift":{"source":[0,0],"weights":[0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0]})");
  EXPECT_TRUE(r.ok()) << r.status().message();
  std::system(("rm -rf " + dir).c_str());
}

}  // namespace
}  // namespace framescope::learning
