#include "framescope/base/durable_file.h"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <filesystem>
#include <string>

#include "framescope/base/read_file.h"

namespace framescope {
namespace {

std::string Dir(const std::string& name) {
  const std::string dir = ::testing::TempDir() + "/durable_file_test_" + name;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

mode_t ModeOf(const std::string& path) {
  struct stat st {};
  EXPECT_EQ(::stat(path.c_str(), &st), 0) << path;
  return st.st_mode & 07777;
}

// Both writers replace the file whole and leave no temporary file; a
// world-readable file is 0644 whatever the umask, a private one 0640 as
// the umask allows.
TEST(DurableFile, WritesReplaceTheFileWithTheAccessAskedFor) {
  const std::string dir = Dir("replace");
  const mode_t old_umask = ::umask(077);
  for (bool durable : {true, false}) {
    const std::string path = dir + (durable ? "/durable" : "/atomic");
    for (const std::string text : {"first version, longer", "second"}) {
      const Status s = durable ? WriteFileDurably(path, text, FileAccess::kWorldReadable)
                               : WriteFileAtomically(path, text, FileAccess::kWorldReadable);
      ASSERT_TRUE(s.ok()) << s.message();
      auto back = ReadFile(path);
      ASSERT_TRUE(back.ok()) << back.status().message();
      EXPECT_EQ(*back, text);
      EXPECT_EQ(ModeOf(path), 0644u) << path;
    }
    ASSERT_TRUE(WriteFileDurably(path + "-private", std::string_view("x")).ok());
    EXPECT_EQ(ModeOf(path + "-private"), 0600u);  // 0640 under umask 077
  }
  ::umask(027);  // the unit's
  ASSERT_TRUE(WriteFileDurably(dir + "/unit", std::string_view("x")).ok());
  EXPECT_EQ(ModeOf(dir + "/unit"), 0640u);
  ::umask(old_umask);
  std::size_t files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    EXPECT_EQ(e.path().filename().string().find(kTempPrefix), std::string::npos) << e.path();
    ++files;
  }
  EXPECT_EQ(files, 5u);
}

TEST(DurableFile, AWriteIntoAMissingDirectoryNamesIt) {
  const std::string dir = Dir("missing") + "/not-there";
  const Status s = WriteFileAtomically(dir + "/f.prom", "x");
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.message(), "cannot open directory '" + dir + "': No such file or directory");
}

}  // namespace
}  // namespace framescope
