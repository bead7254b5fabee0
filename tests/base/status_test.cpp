#include "framescope/base/status.h"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cerrno>

#include "framescope/base/unique_fd.h"

namespace framescope {
namespace {

TEST(Status, OkByDefaultAndContextOnlyOnErrors) {
  Status ok;
  EXPECT_TRUE(ok.ok());
  EXPECT_TRUE(ok.WithContext("ignored").ok());
  Status e = InvalidArgument("window = 1: must be odd").WithContext("framescope.toml:12");
  EXPECT_FALSE(e.ok());
  EXPECT_EQ(e.code(), Code::kInvalidArgument);
  EXPECT_EQ(e.message(), "framescope.toml:12: window = 1: must be odd");
}

TEST(Status, ErrnoNamesTheCauseAndMapsTheCode) {
  Status s = ErrnoStatus("cannot open '/nope'", ENOENT);
  EXPECT_EQ(s.code(), Code::kNotFound);
  EXPECT_EQ(s.message(), "cannot open '/nope': No such file or directory");
  EXPECT_EQ(ErrnoStatus("x", EIO).code(), Code::kIo);
}

TEST(Result, HoldsValueOrError) {
  Result<int> v = 7;
  ASSERT_TRUE(v.ok());
  EXPECT_EQ(*v, 7);
  Result<int> e = NotFound("gone");
  EXPECT_FALSE(e.ok());
  EXPECT_EQ(e.status().message(), "gone");
}

TEST(UniqueFd, ClosesOnceAndMovesOwnership) {
  int raw = ::open("/dev/null", O_RDONLY | O_CLOEXEC);
  ASSERT_GE(raw, 0);
  {
    UniqueFd a(raw);
    UniqueFd b(std::move(a));
    EXPECT_FALSE(a.valid());
    EXPECT_EQ(b.get(), raw);
    b.Reset();
    b.Reset();  // idempotent
    EXPECT_FALSE(b.valid());
  }
  errno = 0;
  EXPECT_EQ(::fcntl(raw, F_GETFD), -1);  // really closed
  EXPECT_EQ(errno, EBADF);
}

}  // namespace
}  // namespace framescope
