#include "framescope/base/read_file.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

namespace framescope {
namespace {

std::string TempPath(const std::string& name) {
  return ::testing::TempDir() + "/read_file_test_" + name;
}

void Write(const std::string& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
}

TEST(ReadFile, ReadsTheWholeFile) {
  const std::string path = TempPath("whole");
  std::string text(100000, 'x');
  text[0] = 'a';
  text.back() = 'z';
  Write(path, text);
  auto got = ReadFile(path, "test file");
  ASSERT_TRUE(got.ok()) << got.status().message();
  EXPECT_EQ(*got, text);
}

TEST(ReadFile, AnEmptyFileIsEmpty) {
  const std::string path = TempPath("empty");
  Write(path, "");
  auto got = ReadFile(path);
  ASSERT_TRUE(got.ok()) << got.status().message();
  EXPECT_EQ(*got, "");
}

TEST(ReadFile, AMissingFileIsNotFoundAndNamed) {
  auto got = ReadFile("/nonexistent/config.toml", "config file");
  ASSERT_FALSE(got.ok());
  EXPECT_EQ(got.status().code(), Code::kNotFound);
  EXPECT_EQ(got.status().message(),
            "cannot read config file '/nonexistent/config.toml': No such file or directory");
  EXPECT_EQ(ReadFile("/nonexistent/x").status().message(),
            "cannot read '/nonexistent/x': No such file or directory");
}

TEST(ReadFile, ADirectoryIsAnError) {
  auto got = ReadFile(::testing::TempDir(), "tokens file");
  ASSERT_FALSE(got.ok());
  EXPECT_NE(got.status().message().find("Is a directory"), std::string::npos)
      << got.status().message();
}

TEST(ReadFile, AFileOverTheLimitIsTooLarge) {
  const std::string path = TempPath("large");
  Write(path, std::string(1001, 'x'));
  auto got = ReadFile(path, "tokens file", 1000);
  ASSERT_FALSE(got.ok());
  EXPECT_EQ(got.status().code(), Code::kTooLarge);
  EXPECT_EQ(got.status().message(),
            "tokens file '" + path + "' is 1001 bytes, over the limit of 1000");
  EXPECT_TRUE(ReadFile(path, "tokens file", 1001).ok());
}

// /proc files report size 0 and are read to their end anyway; a stream
// with no end stops at the limit.
TEST(ReadFile, FilesWithoutAKnownSizeReadWholeOrStopAtTheLimit) {
  // smaps runs to tens of KiB (about 1 KiB per mapping), past the first
  // 4 KiB read, though stat says 0.
  auto smaps = ReadFile("/proc/self/smaps");
  ASSERT_TRUE(smaps.ok()) << smaps.status().message();
  EXPECT_GT(smaps->size(), 4096u);
  EXPECT_EQ(smaps->back(), '\n');
  EXPECT_NE(smaps->find("Rss:"), std::string::npos);
  auto endless = ReadFile("/dev/zero", "device", 1 << 20);
  ASSERT_FALSE(endless.ok());
  EXPECT_EQ(endless.status().code(), Code::kTooLarge);
}

TEST(ReadFileInto, ReusesTheBuffer) {
  const std::string small = TempPath("small"), big = TempPath("big");
  Write(small, "abc");
  Write(big, std::string(50000, 'y'));
  std::vector<std::uint8_t> out;
  ASSERT_TRUE(ReadFileInto(big, out).ok());
  EXPECT_EQ(out.size(), 50000u);
  const std::size_t capacity = out.capacity();
  ASSERT_TRUE(ReadFileInto(small, out).ok());
  EXPECT_EQ(std::string(out.begin(), out.end()), "abc");
  EXPECT_EQ(out.capacity(), capacity);
}

}  // namespace
}  // namespace framescope
