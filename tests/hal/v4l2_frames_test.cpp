// The V4L2 pieces that need no device: format choice, pixel conversion,
// drop counting, timestamps, and the errors of opening what is not a
// camera. The device itself is tested in the edge-box VM (tests/vm) on the
// kernel's vivid driver.
#include "v4l2_frames.h"

#include <gtest/gtest.h>
#include <linux/videodev2.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "../support/jpeg_header.h"
#include "../support/temp_dir.h"
#include "framescope/hal/source.h"

namespace framescope::hal {
namespace {

TEST(ChooseFormat, AutoPrefersMjpegThenYuyvThenNv12) {
  auto f =
      ChooseFormat(config::CaptureFormat::kAuto, {V4L2_PIX_FMT_YUYV, V4L2_PIX_FMT_MJPEG}, "cam");
  ASSERT_TRUE(f.ok());
  EXPECT_EQ(*f, PixelFormat::kMjpeg);
  f = ChooseFormat(config::CaptureFormat::kAuto, {V4L2_PIX_FMT_NV12, V4L2_PIX_FMT_YUYV}, "cam");
  ASSERT_TRUE(f.ok());
  EXPECT_EQ(*f, PixelFormat::kYuyv);
  f = ChooseFormat(config::CaptureFormat::kAuto, {V4L2_PIX_FMT_NV12}, "cam");
  ASSERT_TRUE(f.ok());
  EXPECT_EQ(*f, PixelFormat::kNv12);
  // Older drivers call MJPEG "JPEG".
  f = ChooseFormat(config::CaptureFormat::kMjpeg, {V4L2_PIX_FMT_JPEG}, "cam");
  ASSERT_TRUE(f.ok());
  EXPECT_EQ(*f, PixelFormat::kMjpeg);
}

TEST(ChooseFormat, AMissingFormatNamesTheDeviceAndWhatItOffers) {
  auto f =
      ChooseFormat(config::CaptureFormat::kMjpeg, {V4L2_PIX_FMT_YUYV, V4L2_PIX_FMT_RGB24}, "vivid");
  ASSERT_FALSE(f.ok());
  EXPECT_NE(f.status().message().find("camera.format = \"mjpeg\""), std::string::npos);
  EXPECT_NE(f.status().message().find("vivid offers YUYV, RGB3"), std::string::npos)
      << f.status().message();
  f = ChooseFormat(config::CaptureFormat::kAuto, {V4L2_PIX_FMT_RGB24}, "vivid");
  ASSERT_FALSE(f.ok());
  EXPECT_NE(f.status().message().find("none of MJPEG, YUYV, NV12"), std::string::npos);
}

TEST(JpegReduction, DecodesToTheSmallestScaleAtLeastTheBackboneInput) {
  EXPECT_EQ(JpegReduction({1280, 720}, {224, 224}), 2);   // 640x360; 1/4 is 320x180
  EXPECT_EQ(JpegReduction({1920, 1080}, {224, 224}), 4);  // 480x270
  EXPECT_EQ(JpegReduction({640, 360}, {224, 224}), 1);
  EXPECT_EQ(JpegReduction({4000, 3000}, {224, 224}), 8);
  EXPECT_EQ(JpegReduction({1280, 720}, {0, 0}), 8);
  EXPECT_EQ(ReducedSize({1281, 721}, 2), cv::Size(641, 361));  // libjpeg rounds up
}

// YUYV of a frame whose left half is dark and right half bright, grey
// chroma, each line padded to `stride` with junk the conversion must skip.
std::vector<std::uint8_t> YuyvTwoTone(int w, int h, int stride) {
  std::vector<std::uint8_t> buf(static_cast<std::size_t>(stride) * h, 0xee);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; x += 2) {
      std::uint8_t* p = &buf[static_cast<std::size_t>(y) * stride + 2 * x];
      const std::uint8_t luma = x < w / 2 ? 40 : 220;
      p[0] = luma;
      p[1] = 128;
      p[2] = luma;
      p[3] = 128;
    }
  return buf;
}

TEST(ToBgr, YuyvHonoursTheStrideAndConvertsLuma) {
  const int w = 64, h = 8, stride = 2 * w + 32;
  auto buf = YuyvTwoTone(w, h, stride);
  cv::Mat bgr(h, w, CV_8UC3);
  const std::uint8_t* before = bgr.data;
  ASSERT_TRUE(ToBgr({PixelFormat::kYuyv, buf.data(), buf.size(), {w, h}, stride}, 1, bgr).ok());
  EXPECT_EQ(bgr.data, before) << "converted in place, nothing allocated";
  // BT.601 video range: Y 40 -> ~28, Y 220 -> ~237; grey chroma.
  cv::Vec3b dark = bgr.at<cv::Vec3b>(3, 5), bright = bgr.at<cv::Vec3b>(3, w - 5);
  for (int c = 0; c < 3; ++c) {
    EXPECT_NEAR(dark[c], 28, 6);
    EXPECT_NEAR(bright[c], 237, 6);
  }
}

TEST(ToBgr, ShortOrMisshapenBuffersAreCorruptNotACrash) {
  const int w = 64, h = 8;
  auto buf = YuyvTwoTone(w, h, 2 * w);
  cv::Mat bgr(h, w, CV_8UC3);
  Status s = ToBgr({PixelFormat::kYuyv, buf.data(), buf.size() - 1, {w, h}, 0}, 1, bgr);
  EXPECT_EQ(s.code(), Code::kCorrupt);
  EXPECT_NE(s.message().find("short"), std::string::npos);
  s = ToBgr({PixelFormat::kNv12, buf.data(), w * h, {w, h}, 0}, 1, bgr);  // needs 1.5 w h
  EXPECT_EQ(s.code(), Code::kCorrupt);
  s = ToBgr({PixelFormat::kMjpeg, buf.data(), buf.size(), {w, h}, 0}, 1, bgr);
  EXPECT_EQ(s.code(), Code::kCorrupt);
  EXPECT_NE(s.message().find("SOI"), std::string::npos);
}

TEST(ToBgr, Nv12ConvertsLumaAndChroma) {
  const int w = 32, h = 16, stride = 48;
  std::vector<std::uint8_t> buf(static_cast<std::size_t>(stride) * h * 3 / 2, 0xee);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) buf[y * stride + x] = 128;
  for (int y = 0; y < h / 2; ++y)
    for (int x = 0; x < w; x += 2) {
      buf[(h + y) * stride + x] = 128;      // U
      buf[(h + y) * stride + x + 1] = 240;  // V high: red
    }
  cv::Mat bgr(h, w, CV_8UC3);
  ASSERT_TRUE(ToBgr({PixelFormat::kNv12, buf.data(), buf.size(), {w, h}, stride}, 1, bgr).ok());
  cv::Vec3b p = bgr.at<cv::Vec3b>(7, 7);
  // BT.601: V drives red up and green down; blue follows U, left neutral.
  EXPECT_GT(p[2], 200);
  EXPECT_LT(p[1], 80);
  EXPECT_NEAR(p[0], 130, 10);
}

// MJPEG: the camera's JPEG decoded at a DCT scale straight into the slot.
TEST(ToBgr, MjpegDecodesAtReducedScaleIntoTheSlot) {
  cv::VideoCapture cap("/usr/share/doc/opencv-doc/examples/data/vtest.avi");
  cv::Mat frame;
  ASSERT_TRUE(cap.read(frame));  // 768x576
  std::vector<std::uint8_t> jpeg;
  ASSERT_TRUE(cv::imencode(".jpg", frame, jpeg));
  const cv::Size full = frame.size();
  const int r = JpegReduction(full, {224, 224});
  ASSERT_EQ(r, 2);
  cv::Mat bgr(ReducedSize(full, r), CV_8UC3);
  const std::uint8_t* before = bgr.data;
  ASSERT_TRUE(ToBgr({PixelFormat::kMjpeg, jpeg.data(), jpeg.size(), full, 0}, r, bgr).ok());
  EXPECT_EQ(bgr.data, before);
  cv::Mat expect;
  cv::resize(frame, expect, bgr.size(), 0, 0, cv::INTER_AREA);
  EXPECT_LT(cv::norm(bgr, expect, cv::NORM_L1) / bgr.total() / 3, 4.0);

  // A JPEG of another size than negotiated is refused; the slot keeps its buffer.
  cv::Mat other(cv::Size(full.width / 4, full.height / 4), CV_8UC3);
  Status s =
      ToBgr({PixelFormat::kMjpeg, jpeg.data(), jpeg.size(), {full.width / 2, full.height / 2}, 0},
            r, other);
  EXPECT_EQ(s.code(), Code::kCorrupt);
  EXPECT_NE(s.message().find("not the negotiated"), std::string::npos) << s.message();
  // A frame whose header declares 20000 x 20000 (issue 21: the decoder
  // would allocate 1.2 GB for it) is refused from the header alone.
  auto huge = jpeg;
  ASSERT_TRUE(framescope::testing::DeclareJpegSize(huge, 20000, 20000));
  s = ToBgr({PixelFormat::kMjpeg, huge.data(), huge.size(), full, 0}, r, bgr);
  EXPECT_EQ(s.code(), Code::kCorrupt);
  EXPECT_NE(s.message().find("declares 20000x20000, not the negotiated 768x576"), std::string::npos)
      << s.message();
  EXPECT_EQ(bgr.data, before);
  // A truncated JPEG: libjpeg pads it, or fails; never a crash.
  jpeg.resize(64);
  s = ToBgr({PixelFormat::kMjpeg, jpeg.data(), jpeg.size(), full, 0}, r, bgr);
  EXPECT_TRUE(s.ok() || s.code() == Code::kCorrupt);
}

TEST(SequenceGaps, CountsMissingSequenceNumbersAcrossWrap) {
  SequenceGaps g;
  EXPECT_EQ(g.Observe(10), 0u);  // first frame
  EXPECT_EQ(g.Observe(11), 0u);
  EXPECT_EQ(g.Observe(14), 2u);
  EXPECT_EQ(g.Observe(0xfffffffe), 0u) << "backwards (a restarted stream) is not a drop";
  EXPECT_EQ(g.Observe(0xffffffff), 0u);
  EXPECT_EQ(g.Observe(1), 1u) << "wraps at 2^32";
  g.Reset();
  EXPECT_EQ(g.Observe(100), 0u);
}

TEST(CaptureTime, UsesMonotonicStampsAndRejectsOthers) {
  const auto now = std::chrono::steady_clock::now();
  const auto us = std::chrono::duration_cast<std::chrono::microseconds>(
                      (now - std::chrono::milliseconds(30)).time_since_epoch())
                      .count();
  timeval tv{static_cast<time_t>(us / 1000000), static_cast<suseconds_t>(us % 1000000)};
  auto t = CaptureTime(tv, V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC, now);
  const double age_ms = std::chrono::duration<double, std::milli>(now - t).count();
  EXPECT_NEAR(age_ms, 30.0, 0.01);
  EXPECT_EQ(CaptureTime(tv, V4L2_BUF_FLAG_TIMESTAMP_UNKNOWN, now), now);
  EXPECT_EQ(CaptureTime(tv, V4L2_BUF_FLAG_TIMESTAMP_COPY, now), now);
  timeval future{tv.tv_sec + 5, 0};
  EXPECT_EQ(CaptureTime(future, V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC, now), now);
  timeval ancient{tv.tv_sec - 60, 0};
  EXPECT_EQ(CaptureTime(ancient, V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC, now), now);
}

config::CameraConfig V4l2(const std::string& device) {
  config::CameraConfig c;
  c.source = "v4l2:" + device;
  return c;
}

TEST(V4l2Source, OpeningWhatIsNotACameraIsAClearError) {
  auto src = OpenSource(V4l2("/dev/nonexistent-video9"));
  ASSERT_FALSE(src.ok());
  EXPECT_EQ(src.status().code(), Code::kNotFound);
  EXPECT_NE(src.status().message().find("v4l2:/dev/nonexistent-video9: no such device"),
            std::string::npos)
      << src.status().message();
  src = OpenSource(V4l2("/dev/null"));
  ASSERT_FALSE(src.ok());
  EXPECT_NE(src.status().message().find("/dev/null: not a V4L2 device"), std::string::npos)
      << src.status().message();
  framescope::testing::TempDir dir;
  const std::string file = dir.path() + "/video0";
  std::fclose(std::fopen(file.c_str(), "w"));
  src = OpenSource(V4l2(file));
  ASSERT_FALSE(src.ok());
  EXPECT_NE(src.status().message().find("not a character device"), std::string::npos)
      << src.status().message();
}

}  // namespace
}  // namespace framescope::hal
