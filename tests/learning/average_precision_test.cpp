#include "framescope/learning/average_precision.h"

#include <gtest/gtest.h>

namespace framescope::learning {
namespace {

Box B(float x1, float y1, float x2, float y2, float score = 1, int cls = 0) {
  return Box{cls, score, x1, y1, x2, y2};
}

TEST(AveragePrecision, PerfectDetectionsGiveOne) {
  std::vector<std::vector<Box>> truth = {{B(0, 0, 10, 10)}, {B(20, 20, 30, 30)}};
  std::vector<std::vector<Box>> dets = {{B(0, 0, 10, 10, 0.9f)}, {B(21, 21, 31, 31, 0.8f)}};
  auto r = AveragePrecision(dets, truth, 0);
  ASSERT_TRUE(r.defined);
  EXPECT_DOUBLE_EQ(r.ap, 1.0);
  EXPECT_EQ(r.true_positives, 2);
}

// Hand-computed: 3 ground-truth boxes; detections by score: TP, FP, TP, FP.
// precision 1, 1/2, 2/3, 2/4; recall 1/3, 1/3, 2/3, 2/3. Envelope from the
// right: 1, 2/3, 2/3, 1/2. AP = 1/3 * 1 + 1/3 * 2/3 = 5/9 (the third box is
// never found, so recall stops at 2/3).
TEST(AveragePrecision, HandComputedAllPointInterpolation) {
  std::vector<std::vector<Box>> truth = {{B(0, 0, 10, 10), B(50, 50, 60, 60)}, {B(0, 0, 10, 10)}};
  std::vector<std::vector<Box>> dets = {
      {B(0, 0, 10, 10, 0.9f), B(100, 100, 110, 110, 0.8f), B(50, 50, 60, 61, 0.7f)},
      {B(30, 30, 40, 40, 0.6f)}};
  auto r = AveragePrecision(dets, truth, 0);
  ASSERT_TRUE(r.defined);
  EXPECT_NEAR(r.ap, 5.0 / 9.0, 1e-12);
  EXPECT_EQ(r.ground_truth, 3);
  EXPECT_EQ(r.detections, 4);
  EXPECT_EQ(r.true_positives, 2);
}

// The envelope matters: FP first, then TP. precision 0, 1/2; recall 0, 1.
// AP = 1 * 1/2.
TEST(AveragePrecision, FalsePositiveAboveTheTruePositiveHalvesIt) {
  std::vector<std::vector<Box>> truth = {{B(0, 0, 10, 10)}};
  std::vector<std::vector<Box>> dets = {{B(40, 40, 50, 50, 0.9f), B(0, 0, 10, 10, 0.5f)}};
  EXPECT_DOUBLE_EQ(AveragePrecision(dets, truth, 0).ap, 0.5);
}

TEST(AveragePrecision, DuplicateOfAMatchedBoxIsAFalsePositive) {
  std::vector<std::vector<Box>> truth = {{B(0, 0, 10, 10)}, {B(0, 0, 10, 10)}};
  // Frame 0: two hits on one box; frame 1: the box found last.
  // TP, FP, TP: precision 1, 1/2, 2/3; recall 1/2, 1/2, 1. AP = 1/2 + 1/2 * 2/3.
  std::vector<std::vector<Box>> dets = {{B(0, 0, 10, 10, 0.9f), B(1, 0, 10, 10, 0.8f)},
                                        {B(0, 0, 10, 10, 0.7f)}};
  EXPECT_NEAR(AveragePrecision(dets, truth, 0).ap, 0.5 + 1.0 / 3.0, 1e-12);
}

TEST(AveragePrecision, IouBelowTheThresholdMisses) {
  std::vector<std::vector<Box>> truth = {{B(0, 0, 10, 10)}};
  // IoU of [0,10]x[0,10] and [5,0]..[15,10] is 50 / 150 = 1/3.
  std::vector<std::vector<Box>> dets = {{B(5, 0, 15, 10, 0.9f)}};
  EXPECT_DOUBLE_EQ(AveragePrecision(dets, truth, 0).ap, 0.0);
  EXPECT_DOUBLE_EQ(AveragePrecision(dets, truth, 0, 0.3f).ap, 1.0);
}

TEST(AveragePrecision, OtherClassesAreIgnoredAndAClassWithoutTruthIsUndefined) {
  std::vector<std::vector<Box>> truth = {{B(0, 0, 10, 10, 1, 2)}};
  std::vector<std::vector<Box>> dets = {{B(0, 0, 10, 10, 0.9f, 0), B(0, 0, 10, 10, 0.8f, 2)}};
  EXPECT_DOUBLE_EQ(AveragePrecision(dets, truth, 2).ap, 1.0);
  auto person = AveragePrecision(dets, truth, 0);
  EXPECT_FALSE(person.defined);
  EXPECT_EQ(person.detections, 1);
}

TEST(AveragePrecision, NoDetectionsIsZero) {
  std::vector<std::vector<Box>> truth = {{B(0, 0, 10, 10)}};
  std::vector<std::vector<Box>> dets = {{}};
  auto r = AveragePrecision(dets, truth, 0);
  EXPECT_TRUE(r.defined);
  EXPECT_DOUBLE_EQ(r.ap, 0.0);
}

}  // namespace
TEST(ObjectChanges, CountsWhatAppearedAndDisappeared) {
  const std::vector<Box> before = {
      {0, 1, 0, 0, 10, 10}, {0, 1, 20, 0, 30, 10}, {2, 1, 50, 50, 90, 80}};
  EXPECT_EQ(ObjectChanges(before, before), 0);
  // The first person moved a little (IoU 0.67 >= 0.5), the second left, the
  // car is now a person at the same place (another class: one gone, one new).
  const std::vector<Box> after = {{0, 1, 2, 0, 12, 10}, {0, 1, 50, 50, 90, 80}};
  EXPECT_EQ(ObjectChanges(before, after), 3);
  EXPECT_EQ(ObjectChanges({}, after), 2);
  EXPECT_EQ(ObjectChanges(before, {}), 3);
  // One to one: two boxes on one earlier box match once.
  const std::vector<Box> one = {{0, 1, 0, 0, 10, 10}};
  const std::vector<Box> two = {{0, 1, 0, 0, 10, 10}, {0, 1, 1, 0, 11, 10}};
  EXPECT_EQ(ObjectChanges(one, two), 1);
}

}  // namespace framescope::learning
