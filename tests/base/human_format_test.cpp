#include "framescope/base/human_format.h"

#include <gtest/gtest.h>

#include <cmath>

namespace framescope {
namespace {

TEST(FormatBytes, PicksTheLargestUnitBelow1024) {
  EXPECT_EQ(FormatBytes(0), "0 B");
  EXPECT_EQ(FormatBytes(1023), "1023 B");
  EXPECT_EQ(FormatBytes(1024), "1.0 KiB");
  EXPECT_EQ(FormatBytes(1536), "1.5 KiB");
  EXPECT_EQ(FormatBytes(12.3 * (1 << 20)), "12.3 MiB");
  EXPECT_EQ(FormatBytes(2.0 * (1 << 30)), "2.0 GiB");
  EXPECT_EQ(FormatBytes(3.0 * 1024 * 1024 * 1024 * 1024 * 1024), "3072.0 TiB");  // no PiB
}

TEST(FormatBytes, NegativeAndNanAreZero) {
  EXPECT_EQ(FormatBytes(-5), "0 B");
  EXPECT_EQ(FormatBytes(std::nan("")), "0 B");
}

TEST(FormatDuration, SecondsMinutesHours) {
  EXPECT_EQ(FormatDuration(0), "0 s");
  EXPECT_EQ(FormatDuration(35.4), "35 s");
  EXPECT_EQ(FormatDuration(119), "119 s");
  EXPECT_EQ(FormatDuration(240), "4 min");
  EXPECT_EQ(FormatDuration(7199), "120 min");
  EXPECT_EQ(FormatDuration(9000), "2.5 h");
  EXPECT_EQ(FormatDuration(-1), "0 s");
  EXPECT_EQ(FormatDuration(std::nan("")), "0 s");
}

TEST(FormatFixed, DigitsAfterThePoint) {
  EXPECT_EQ(FormatFixed(0.62, 3), "0.620");
  EXPECT_EQ(FormatFixed(1.5, 2), "1.50");
  EXPECT_EQ(FormatFixed(-2.0, 0), "-2");
  EXPECT_EQ(FormatFixed(1e300, 1).size(), 303u);  // no truncation
}

}  // namespace
}  // namespace framescope
