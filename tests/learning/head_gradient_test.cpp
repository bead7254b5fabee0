#include "framescope/learning/head_gradient.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "framescope/learning/targets.h"
#include "framescope/learning/trainer.h"
#include "lifted_head.h"

namespace framescope::learning {
namespace {

constexpr int kC = 16, kGw = 12, kGh = 9, kFw = 384, kFh = 288;  // 32-pixel cells

std::vector<float> NoiseMap(std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> n(0, 1);
  std::vector<float> map(static_cast<std::size_t>(kC * kGw * kGh));
  for (auto& v : map) v = n(rng);
  return map;
}

DetectionHead RandomHead(std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> n(0, 0.3f), m(0, 0.5f), s(1, 0.2f);
  Eigen::VectorXf mean(kC), stddev(kC);
  for (int c = 0; c < kC; ++c) mean(c) = m(rng), stddev(c) = std::abs(s(rng));
  auto head = DetectionHead::Fresh({0, 2}, mean, stddev, {"synthetic", "map", kFw, kFh});
  for (Eigen::Index i = 0; i < head.weights().size(); ++i) head.weights().data()[i] = n(rng);
  head.Fold();
  return head;
}

// The embedding against the trainer's own gradient (which finite
// differences check in trainer_test) on a frame labelled with the head's
// own detections: the same numbers up to the trainer's 1 / objects.
void ExpectTheTrainersGradient(const DetectionHead& head, const std::vector<float>& data) {
  const FeatureMapView map{data.data(), kC, kGh, kGw};
  HeadScratch scratch;
  DecodeOptions options;
  options.score_threshold = 0.3f;
  const auto boxes = head.Detect(map, kFw, kFh, options, scratch);
  ASSERT_FALSE(boxes.empty()) << "the frame must have pseudo-labels for the check to mean much";
  std::vector<double> g(HeadGradientDim(head));
  ASSERT_EQ(g.size(), static_cast<std::size_t>(head.classes() * head.features()));
  HeadGradient(head, map, boxes, kFw, kFh, scratch, g);

  const Targets targets = EncodeTargets(boxes, head, kGw, kGh, kFw, kFh);
  const Example example{map, &targets};
  Eigen::MatrixXf gw;
  Eigen::VectorXf gb;
  HeadTrainer(head, TrainOptions{}).Gradient({&example, 1}, gw, gb);
  const double objects = std::max(1, targets.positives);
  double norm = 0;
  for (int k = 0; k < head.classes(); ++k)
    for (int j = 0; j < head.features(); ++j) {
      const double mine = g[static_cast<std::size_t>(k * head.features() + j)] / objects;
      const double theirs = gw(k, j);
      EXPECT_NEAR(mine, theirs, 1e-4 + 1e-4 * std::abs(theirs)) << k << "," << j;
      norm += mine * mine;
    }
  EXPECT_GT(norm, 1e-8);
}

TEST(HeadGradient, IsTheTrainersGradientAtTheHeadsOwnDetections) {
  ExpectTheTrainersGradient(RandomHead(3), NoiseMap(4));
}

TEST(HeadGradient, IsTheTrainersGradientForALiftedHead) {
  std::vector<int> source;
  for (int f = 0; f < 2 * kC; ++f) source.push_back(f % kC);
  auto head = testing::LiftedHead({0, 2}, kC, source, 7, "edge-distances", 16);
  ASSERT_TRUE(head.ok()) << head.status().message();
  head->Fold();
  ExpectTheTrainersGradient(*head, NoiseMap(8));
}

// The kernel depends on what the head predicts, as the pooled feature
// cannot: one object the head sees at p = 0.5 moves it far more than the
// same object seen at p = 0.9975, on the same map.
TEST(HeadGradient, IsLargestWhereTheHeadIsUnsure) {
  std::vector<float> data(static_cast<std::size_t>(kC * kGw * kGh), 0.0f);
  const int cell = 4 * kGw + 5;
  data[static_cast<std::size_t>(cell)] = 1;  // channel 0 lights one cell
  auto norm_with_logit = [&](float logit) {
    auto head = DetectionHead::Fresh({0}, Eigen::VectorXf::Zero(kC), Eigen::VectorXf::Ones(kC),
                                     {"synthetic", "map", kFw, kFh});
    head.bias()(0) = -6;  // a clear background: p = 0.0025
    head.weights()(0, 0) = logit + 6;
    head.Fold();
    const FeatureMapView map{data.data(), kC, kGh, kGw};
    HeadScratch scratch;
    const auto boxes = head.Detect(map, kFw, kFh, DecodeOptions{}, scratch);
    EXPECT_EQ(boxes.size(), 1u) << "logit " << logit;
    std::vector<double> g(HeadGradientDim(head));
    HeadGradient(head, map, boxes, kFw, kFh, scratch, g);
    double sq = 0;
    for (double v : g) sq += v * v;
    return std::sqrt(sq);
  };
  const double unsure = norm_with_logit(0), sure = norm_with_logit(6);
  EXPECT_GT(unsure, 20 * sure) << "unsure " << unsure << ", sure " << sure;
}

// The one-pass helper the daemon and the evaluation share: Detect's boxes
// and HeadGradient at them; no gradient asked for, none written; a map of
// another width than the head's gives no boxes and leaves the gradient.
TEST(DetectWithGradient, IsDetectThenHeadGradient) {
  const auto head = RandomHead(3);
  const auto data = NoiseMap(4);
  const FeatureMapView map{data.data(), kC, kGh, kGw};
  DecodeOptions options;
  options.score_threshold = 0.3f;
  HeadScratch apart, together;
  const auto boxes = head.Detect(map, kFw, kFh, options, apart);
  ASSERT_FALSE(boxes.empty());
  std::vector<double> expected(HeadGradientDim(head)), got(HeadGradientDim(head), -1.0);
  HeadGradient(head, map, boxes, kFw, kFh, apart, expected);

  const auto same = DetectWithGradient(head, map, kFw, kFh, options, together, got);
  ASSERT_EQ(same.size(), boxes.size());
  for (std::size_t i = 0; i < boxes.size(); ++i) EXPECT_EQ(same[i].score, boxes[i].score) << i;
  EXPECT_EQ(got, expected);

  EXPECT_EQ(DetectWithGradient(head, map, kFw, kFh, options, together, {}).size(), boxes.size());

  const FeatureMapView narrower{data.data(), kC - 1, kGh, kGw};
  std::vector<double> untouched(HeadGradientDim(head), -1.0);
  EXPECT_TRUE(DetectWithGradient(head, narrower, kFw, kFh, options, together, untouched).empty());
  for (double v : untouched) ASSERT_EQ(v, -1.0);
}

}  // namespace
}  // namespace framescope::learning
