#include "framescope/base/hex.h"

#include <gtest/gtest.h>

#include <array>

namespace framescope {
namespace {

TEST(LowerHex, TwoLowerCaseDigitsAByteInOrder) {
  const std::array<std::uint8_t, 5> bytes = {0x00, 0x0f, 0xa5, 0xf0, 0xff};
  EXPECT_EQ(LowerHex(bytes), "000fa5f0ff");
  EXPECT_EQ(LowerHex({}), "");
}

}  // namespace
}  // namespace framescope
