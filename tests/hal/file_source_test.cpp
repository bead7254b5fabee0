#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "../support/temp_dir.h"
#include "framescope/hal/source.h"

namespace framescope::hal {
namespace {

using framescope::testing::TempDir;

const char* kVtest = "/usr/share/doc/opencv-doc/examples/data/vtest.avi";

config::CameraConfig Camera(const std::string& source) {
  config::CameraConfig c;
  c.source = source;
  c.pace = config::Pace::kMax;
  c.at_end = config::AtEnd::kExit;
  return c;
}

TEST(VideoFileSource, DeliversEveryFrameOfVtestInOrder) {
  auto src = OpenSource(Camera(std::string("file:") + kVtest));
  ASSERT_TRUE(src.ok()) << src.status().message();
  EXPECT_EQ((*src)->frame_size(), cv::Size(768, 576));
  EXPECT_NEAR((*src)->fps(), 10.0, 0.01);
  Frame f;
  std::uint64_t n = 0;
  std::chrono::nanoseconds last{-1};
  Status s;
  while ((s = (*src)->Read(f)).ok()) {
    ASSERT_EQ(f.seq, n);
    ASSERT_EQ(f.segment, 0u);
    ASSERT_GT(f.stream_time, last);
    ASSERT_EQ(f.bgr.type(), CV_8UC3);
    ASSERT_TRUE(f.jpeg.empty());  // raw pixels from a video: encoded once if selected
    last = f.stream_time;
    ++n;
  }
  EXPECT_EQ(s.code(), Code::kEndOfStream) << s.message();
  EXPECT_EQ(n, 795u);
  EXPECT_EQ((*src)->counters().delivered, 795u);
  EXPECT_EQ((*src)->Read(f).code(), Code::kEndOfStream);  // stays ended
}

TEST(VideoFileSource, LoopStartsANewSegmentAndContinuesTheTimeline) {
  auto cam = Camera(std::string("file:") + kVtest);
  cam.at_end = config::AtEnd::kLoop;
  auto src = OpenSource(cam);
  ASSERT_TRUE(src.ok());
  Frame f;
  for (int i = 0; i < 800; ++i) ASSERT_TRUE((*src)->Read(f).ok());
  EXPECT_EQ(f.seq, 799u);
  EXPECT_EQ(f.segment, 1u);
  EXPECT_EQ((*src)->counters().loops, 1u);
  // The 800th frame at 10 fps, not the loop's 5th: a budget per hour of
  // stream time must keep refilling on a looped file (it once froze after
  // the first loop, and a looped soak selected only its first burst).
  EXPECT_EQ(f.stream_time, std::chrono::milliseconds(79900));
}

TEST(VideoFileSource, NativePaceHoldsRealTime) {
  auto cam = Camera(std::string("file:") + kVtest);
  cam.pace = config::Pace::kNative;
  cam.fps = 50;  // 5 frames = 80 ms after the first
  auto src = OpenSource(cam);
  ASSERT_TRUE(src.ok());
  Frame f;
  auto start = std::chrono::steady_clock::now();
  for (int i = 0; i < 5; ++i) ASSERT_TRUE((*src)->Read(f).ok());
  // A lower bound only: pacing may be late on a busy machine, never early.
  EXPECT_GE(std::chrono::steady_clock::now() - start, std::chrono::milliseconds(75));
}

TEST(VideoFileSource, MissingFileIsAClearError) {
  auto src = OpenSource(Camera("file:/nonexistent/video.avi"));
  ASSERT_FALSE(src.ok());
  EXPECT_EQ(src.status().code(), Code::kNotFound);
  EXPECT_EQ(src.status().message(),
            "camera.source: cannot open '/nonexistent/video.avi': No such file or directory");
}

TEST(VideoFileSource, CorruptFileIsAClearError) {
  TempDir dir;
  std::string path = dir.path() + "/broken.avi";
  std::ofstream(path) << "RIFF this is not a video at all, just text pretending to be one";
  auto src = OpenSource(Camera("file:" + path));
  ASSERT_FALSE(src.ok());
  EXPECT_EQ(src.status().code(), Code::kCorrupt);
  EXPECT_NE(src.status().message().find("is not a video OpenCV can decode"), std::string::npos)
      << src.status().message();
}

TEST(VideoFileSource, TruncatedVideoEndsCleanly) {
  TempDir dir;
  std::string path = dir.path() + "/half.avi";
  {
    std::ifstream in(kVtest, std::ios::binary);
    std::vector<char> bytes((std::istreambuf_iterator<char>(in)), {});
    bytes.resize(bytes.size() / 2);
    std::ofstream(path, std::ios::binary)
        .write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  }
  auto src = OpenSource(Camera("file:" + path));
  ASSERT_TRUE(src.ok()) << src.status().message();
  Frame f;
  Status s;
  int n = 0;
  while ((s = (*src)->Read(f)).ok()) ++n;
  EXPECT_EQ(s.code(), Code::kEndOfStream);
  EXPECT_GT(n, 100);
  EXPECT_LT(n, 795);
}

TEST(ImageDirSource, ReadsSortedImagesSkipsCorruptOnesPassesJpegThrough) {
  TempDir dir;
  cv::Mat img(48, 64, CV_8UC3, cv::Scalar(10, 20, 30));
  ASSERT_TRUE(cv::imwrite(dir.path() + "/b.png", img));
  ASSERT_TRUE(cv::imwrite(dir.path() + "/a.jpg", img));
  ASSERT_TRUE(cv::imwrite(dir.path() + "/d.jpg", img));
  std::ofstream(dir.path() + "/c.jpg") << "not a jpeg";
  std::ofstream(dir.path() + "/notes.txt") << "ignored";
  auto cam = Camera("images:" + dir.path());
  cam.fps = 4;
  auto src = OpenSource(cam);
  ASSERT_TRUE(src.ok()) << src.status().message();
  EXPECT_EQ((*src)->frame_size(), cv::Size(64, 48));
  Frame f;
  ASSERT_TRUE((*src)->Read(f).ok());  // a.jpg
  EXPECT_EQ(f.seq, 0u);
  std::ifstream a(dir.path() + "/a.jpg", std::ios::binary);
  std::vector<std::uint8_t> a_bytes((std::istreambuf_iterator<char>(a)), {});
  EXPECT_EQ(f.jpeg, a_bytes);         // byte for byte, as it came
  ASSERT_TRUE((*src)->Read(f).ok());  // b.png
  EXPECT_TRUE(f.jpeg.empty());
  EXPECT_EQ(f.stream_time, std::chrono::milliseconds(250));
  ASSERT_TRUE((*src)->Read(f).ok());  // c.jpg is corrupt: skipped, d.jpg delivered
  EXPECT_EQ(f.seq, 2u);
  EXPECT_EQ(f.stream_time, std::chrono::milliseconds(750));  // its place in the timeline is kept
  EXPECT_EQ((*src)->counters().corrupt, 1u);
  EXPECT_EQ((*src)->Read(f).code(), Code::kEndOfStream);
  // Looped, the folder's second pass continues the timeline: a.jpg again,
  // in a new segment, one frame period after d.jpg.
  cam.at_end = config::AtEnd::kLoop;
  auto looped = OpenSource(cam);
  ASSERT_TRUE(looped.ok()) << looped.status().message();
  for (int i = 0; i < 4; ++i) ASSERT_TRUE((*looped)->Read(f).ok()) << i;
  EXPECT_EQ(f.seq, 3u);
  EXPECT_EQ(f.segment, 1u);
  EXPECT_EQ(f.jpeg, a_bytes);
  EXPECT_EQ(f.stream_time, std::chrono::milliseconds(1000));
}

TEST(ImageDirSource, EmptyOrMissingFolderIsAClearError) {
  TempDir dir;
  auto empty = OpenSource(Camera("images:" + dir.path()));
  ASSERT_FALSE(empty.ok());
  EXPECT_NE(empty.status().message().find("no image files"), std::string::npos);
  auto missing = OpenSource(Camera("images:/nonexistent/dir"));
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), Code::kNotFound);
}

TEST(OpenSource, UnknownSchemeIsRejected) {
  auto s = OpenSource(Camera("rtsp://camera"));
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.status().code(), Code::kInvalidArgument);
}

}  // namespace
}  // namespace framescope::hal
