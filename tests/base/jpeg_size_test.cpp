// The JPEG frame-header reader (base/jpeg_size.h) on JPEGs libjpeg made,
// with and without a large APP1 segment before the frame header.
#include "framescope/base/jpeg_size.h"

#include <gtest/gtest.h>

#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "../support/jpeg_header.h"
#include "../support/temp_dir.h"

namespace {

using framescope::CheckedJpegSize;
using framescope::JpegFileSize;
using framescope::JpegSize;

std::vector<std::uint8_t> Jpeg(int width, int height) {
  std::vector<std::uint8_t> out;
  EXPECT_TRUE(cv::imencode(".jpg", cv::Mat(height, width, CV_8UC3, cv::Scalar(10, 200, 90)), out));
  return out;
}

std::string Write(const framescope::testing::TempDir& dir, const std::string& name,
                  const std::vector<std::uint8_t>& bytes) {
  const std::string path = dir.path() + "/" + name;
  std::ofstream(path, std::ios::binary)
      .write(reinterpret_cast<const char*>(bytes.data()),
             static_cast<std::streamsize>(bytes.size()));
  return path;
}

// The checks before decoding bytes from elsewhere (issue 21): a header
// declaring more pixels than allowed, and a file cut short, are refused
// with what is wrong; a complete one, zero padding after it included, passes.
TEST(JpegSize, CheckedRefusesTooManyPixelsAndTruncatedData) {
  auto jpeg = Jpeg(64, 48);
  auto ok = CheckedJpegSize(jpeg, 64 * 48);
  ASSERT_TRUE(ok.ok()) << ok.status().message();
  EXPECT_EQ(ok->width, 64);
  auto padded = jpeg;
  padded.insert(padded.end(), 100, 0x00);
  EXPECT_TRUE(CheckedJpegSize(padded, 64 * 48).ok());

  auto fewer = CheckedJpegSize(jpeg, 64 * 48 - 1);
  ASSERT_FALSE(fewer.ok());
  EXPECT_EQ(fewer.status().message(), "JPEG of 64x48 pixels: over the limit of 3071");

  // The same bytes, the frame header saying 20000 x 20000.
  auto huge = jpeg;
  ASSERT_TRUE(framescope::testing::DeclareJpegSize(huge, 20000, 20000));
  ASSERT_EQ(JpegSize(huge)->width, 20000);
  auto refused = CheckedJpegSize(huge, 40000000);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().message(), "JPEG of 20000x20000 pixels: over the limit of 40000000");

  const auto big = Jpeg(320, 240);
  const std::vector<std::uint8_t> cut(big.begin(), big.begin() + static_cast<long>(big.size() / 2));
  auto truncated = CheckedJpegSize(cut, 40000000);
  ASSERT_FALSE(truncated.ok());
  EXPECT_EQ(truncated.status().message(), "truncated JPEG: " + std::to_string(cut.size()) +
                                              " bytes without the end-of-image marker");
}

TEST(JpegSize, ReadsTheFrameHeader) {
  framescope::testing::TempDir dir;
  const auto jpeg = Jpeg(768, 576);
  auto s = JpegSize(jpeg);
  ASSERT_TRUE(s.ok()) << s.status().message();
  EXPECT_EQ(s->width, 768);
  EXPECT_EQ(s->height, 576);
  auto f = JpegFileSize(Write(dir, "a.jpg", jpeg));
  ASSERT_TRUE(f.ok()) << f.status().message();
  EXPECT_EQ(f->width, 768);
  EXPECT_EQ(f->height, 576);

  // A 60000-byte APP1 (an EXIF thumbnail's size) before the frame header.
  std::vector<std::uint8_t> big = {0xFF, 0xD8, 0xFF, 0xE1, 0xEA, 0x62};  // length 60002
  big.resize(big.size() + 60000, 0x00);
  big.insert(big.end(), jpeg.begin() + 2, jpeg.end());
  auto b = JpegFileSize(Write(dir, "big.jpg", big));
  ASSERT_TRUE(b.ok()) << b.status().message();
  EXPECT_EQ(b->width, 768);
  EXPECT_EQ(JpegSize(big)->height, 576);
}

TEST(JpegSize, ErrorsNameTheFileAndWhatIsWrong) {
  framescope::testing::TempDir dir;
  std::vector<std::uint8_t> png;
  ASSERT_TRUE(cv::imencode(".png", cv::Mat(4, 4, CV_8UC3), png));
  const std::string png_path = Write(dir, "x.png", png);
  auto p = JpegFileSize(png_path);
  ASSERT_FALSE(p.ok());
  EXPECT_EQ(p.status().message(), png_path + ": not a JPEG (no SOI marker)");
  auto jpeg = Jpeg(32, 32);
  jpeg.resize(4);  // SOI and half a marker
  const std::string cut = Write(dir, "cut.jpg", jpeg);
  auto c = JpegFileSize(cut);
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.status().message().find("no frame header"), std::string::npos)
      << c.status().message();
  EXPECT_FALSE(JpegSize(jpeg).ok());
  auto missing = JpegFileSize(dir.path() + "/none.jpg");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), framescope::Code::kNotFound);
}

}  // namespace
