// Frames to JPEG (hal/jpeg_encoder.h): OpenCV's encoder at the asked
// quality, the camera's own JPEG passed through, and a clear error.
#include "framescope/hal/jpeg_encoder.h"

#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

namespace framescope::hal {
namespace {

cv::Mat Gradient() {
  cv::Mat bgr(48, 64, CV_8UC3);
  for (int y = 0; y < bgr.rows; ++y)
    for (int x = 0; x < bgr.cols; ++x) bgr.at<cv::Vec3b>(y, x) = cv::Vec3b(x * 4, y * 5, 128);
  return bgr;
}

TEST(EncodeJpeg, WritesWhatOpenCvWritesAtThatQuality) {
  std::vector<std::uint8_t> ours, theirs;
  ASSERT_TRUE(EncodeJpeg(Gradient(), 75, ours).ok());
  ASSERT_TRUE(cv::imencode(".jpg", Gradient(), theirs, {cv::IMWRITE_JPEG_QUALITY, 75}));
  EXPECT_EQ(ours, theirs);
  std::vector<std::uint8_t> low;
  ASSERT_TRUE(EncodeJpeg(Gradient(), 10, low).ok());
  EXPECT_LT(low.size(), ours.size());
  const cv::Mat back = cv::imdecode(ours, cv::IMREAD_COLOR);
  EXPECT_EQ(back.cols, 64);
  EXPECT_EQ(back.rows, 48);
}

TEST(EncodeJpeg, AnEmptyImageIsAnError) {
  std::vector<std::uint8_t> out;
  Status s = EncodeJpeg(cv::Mat(), 90, out);
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message().find("JPEG encoding failed"), std::string::npos) << s.message();
}

TEST(EncodeFrame, TheCamerasJpegPassesThroughByteForByte) {
  Frame f;
  f.bgr = Gradient();
  f.jpeg = {0xff, 0xd8, 0xff, 0xe0, 1, 2, 3, 0xff, 0xd9};
  std::vector<std::uint8_t> out = {9, 9};
  ASSERT_TRUE(EncodeFrame(f, 90, out).ok());
  EXPECT_EQ(out, f.jpeg);
  f.jpeg.clear();
  ASSERT_TRUE(EncodeFrame(f, 90, out).ok());
  std::vector<std::uint8_t> direct;
  ASSERT_TRUE(EncodeJpeg(f.bgr, 90, direct).ok());
  EXPECT_EQ(out, direct);
}

}  // namespace
}  // namespace framescope::hal
