// The conditions' steps (evaluation/transform.h), each against its formula.
#include "framescope/evaluation/transform.h"

#include <gtest/gtest.h>

#include <opencv2/core.hpp>

namespace {

using framescope::scenario::Transform;

cv::Mat Grey(int level) {
  return cv::Mat(60, 80, CV_8UC3, cv::Scalar::all(level));
}

cv::Mat Applied(const std::string& text, cv::Mat m, std::uint64_t seed = 1) {
  auto t = Transform::Parse(text);
  EXPECT_TRUE(t.ok()) << t.status().message();
  std::mt19937_64 rng(seed);
  EXPECT_TRUE(t->Apply(m, rng).ok());
  return m;
}

TEST(Transform, EachStepFollowsItsFormula) {
  EXPECT_EQ(Applied("gain:0.5", Grey(200)).at<cv::Vec3b>(0, 0)[0], 100);
  EXPECT_EQ(Applied("gain:2", Grey(200)).at<cv::Vec3b>(0, 0)[0], 255);  // saturates
  EXPECT_EQ(Applied("gamma:2", Grey(128)).at<cv::Vec3b>(0, 0)[0], 64);  // 255 * (128/255)^2
  EXPECT_EQ(Applied("haze:0.5", Grey(0)).at<cv::Vec3b>(0, 0)[0], 90);   // towards 180
  EXPECT_EQ(Applied("haze:1", Grey(20)).at<cv::Vec3b>(5, 5)[2], 180);
  const cv::Vec3b tinted = Applied("tint:0.5/1/1.5", Grey(100)).at<cv::Vec3b>(0, 0);
  EXPECT_EQ(tinted, cv::Vec3b(50, 100, 150));
  // In order: gain then haze differs from haze then gain.
  EXPECT_EQ(Applied("gain:0.5,haze:0.5", Grey(200)).at<cv::Vec3b>(0, 0)[0], 140);
  EXPECT_EQ(Applied("haze:0.5,gain:0.5", Grey(200)).at<cv::Vec3b>(0, 0)[0], 95);
  EXPECT_TRUE(Transform::Parse("").value().identity());
}

TEST(Transform, NoiseHasItsSigmaAndFollowsTheSeed) {
  const cv::Mat a = Applied("noise:10", Grey(128), 7);
  cv::Scalar mean, sd;
  cv::meanStdDev(a.reshape(1), mean, sd);
  EXPECT_NEAR(mean[0], 128, 0.5);
  EXPECT_NEAR(sd[0], 10, 0.5);
  EXPECT_EQ(cv::norm(a, Applied("noise:10", Grey(128), 7), cv::NORM_INF), 0);
  EXPECT_GT(cv::norm(a, Applied("noise:10", Grey(128), 8), cv::NORM_INF), 0);
}

TEST(Transform, BlurAndJpegChangeDetailOnly) {
  cv::Mat stripes = Grey(0);
  for (int x = 0; x < stripes.cols; x += 2) stripes.col(x).setTo(cv::Scalar::all(255));
  cv::Scalar m0, s0, m1, s1;
  cv::meanStdDev(stripes.reshape(1), m0, s0);
  cv::meanStdDev(Applied("blur:2", stripes.clone()).reshape(1), m1, s1);
  EXPECT_LT(s1[0], s0[0] / 4);
  EXPECT_NEAR(m1[0], m0[0], 2);
  // JPEG at quality 10 quantises noise away (perfect stripes would survive
  // it: they are one of its 8x8 basis patterns).
  const cv::Mat noisy = Applied("noise:30", Grey(128));
  const cv::Mat q = Applied("jpeg:10", noisy.clone());
  cv::Scalar m2, s2, m3, s3;
  cv::meanStdDev(noisy.reshape(1), m2, s2);
  cv::meanStdDev(q.reshape(1), m3, s3);
  EXPECT_LT(s3[0], s2[0] * 0.8);
  EXPECT_EQ(q.size(), noisy.size());
}

TEST(Transform, CropAndFlipMoveThePixels) {
  cv::Mat m(40, 100, CV_8UC3, cv::Scalar::all(0));
  m(cv::Rect(50, 0, 50, 40)).setTo(cv::Scalar(255, 0, 0));  // right half blue
  const cv::Mat right = Applied("crop:0.5/0/0.5/1", m.clone());
  EXPECT_EQ(right.size(), cv::Size(50, 40));
  EXPECT_EQ(right.at<cv::Vec3b>(20, 0), cv::Vec3b(255, 0, 0));
  EXPECT_EQ(right.at<cv::Vec3b>(39, 49), cv::Vec3b(255, 0, 0));
  const cv::Mat top_left = Applied("crop:0/0/0.25/0.5", m.clone());
  EXPECT_EQ(top_left.size(), cv::Size(25, 20));
  EXPECT_EQ(cv::countNonZero(top_left.reshape(1)), 0);
  const cv::Mat mirrored = Applied("flip:h", m.clone());
  EXPECT_EQ(mirrored.at<cv::Vec3b>(0, 0), cv::Vec3b(255, 0, 0));
  EXPECT_EQ(mirrored.at<cv::Vec3b>(0, 99), cv::Vec3b(0, 0, 0));
  cv::Mat rows(40, 100, CV_8UC3, cv::Scalar::all(0));
  rows.row(0).setTo(cv::Scalar::all(9));
  EXPECT_EQ(Applied("flip:v", rows).at<cv::Vec3b>(39, 5), cv::Vec3b(9, 9, 9));
}

TEST(Transform, GeometricKeepsOnlyCropAndFlip) {
  const Transform t = Transform::Parse("gain:0.5,crop:0.5/0/0.5/1,noise:9,flip:h").value();
  const Transform g = t.Geometric();
  EXPECT_EQ(g.text(), "crop:0.5/0/0.5/1,flip:h");
  cv::Mat m(40, 100, CV_8UC3, cv::Scalar::all(200));
  std::mt19937_64 rng(1);
  ASSERT_TRUE(g.Apply(m, rng).ok());
  EXPECT_EQ(m.size(), cv::Size(50, 40));
  EXPECT_EQ(m.at<cv::Vec3b>(3, 3), cv::Vec3b(200, 200, 200));  // no gain, no noise
  EXPECT_TRUE(Transform::Parse("gain:2,noise:3").value().Geometric().identity());
}

TEST(Transform, RainAddsBrightStreaksAtItsDensity) {
  const cv::Mat rained = Applied("rain:4", Grey(100), 3);
  EXPECT_EQ(rained.size(), Grey(100).size());
  // 4 streaks per 10,000 px on 4,800 px: 2 streaks of 8..20 px (+70 each, so
  // 170 or, where they cross, 240); nothing gets darker.
  const int bright = cv::countNonZero(rained.reshape(1) > 100) / 3;
  EXPECT_GE(bright, 2 * 8);
  EXPECT_LE(bright, 2 * 21);
  double lo = 0, hi = 0;
  cv::minMaxLoc(rained.reshape(1), &lo, &hi);
  EXPECT_EQ(lo, 100);
  EXPECT_GE(hi, 170);
  EXPECT_EQ(cv::norm(rained, Applied("rain:4", Grey(100), 3), cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(Applied("rain:0", Grey(100)), Grey(100), cv::NORM_INF), 0);
}

TEST(Transform, ErrorsNameTheStep) {
  auto expect = [](const std::string& text, const std::string& part) {
    auto t = Transform::Parse(text);
    ASSERT_FALSE(t.ok()) << text;
    EXPECT_NE(t.status().message().find(part), std::string::npos) << t.status().message();
  };
  expect("gamma:x", "transform 'gamma:x' (step 1 of \"gamma:x\"): gamma needs a number");
  expect("gain:1,gamma:0", "(step 2 of \"gain:1,gamma:0\"): gamma needs a number > 0");
  expect("fog:1", "unknown step 'fog'");
  expect("haze:2", "haze needs an amount in [0, 1]");
  expect("jpeg:0", "jpeg needs a quality 1..100");
  expect("tint:1/1", "tint needs three gains");
  expect("blur", "expected name:value");
  expect("crop:0.5/0/0.6/1", "crop region must be inside the frame");
  expect("crop:0/0/1", "crop needs X/Y/W/H");
  expect("flip:x", "flip needs h (left-right) or v (top-bottom)");
  expect("rain:-1", "rain needs a density");
}

}  // namespace
