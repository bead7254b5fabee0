#include "framescope/ipc/spsc_ring.h"

#include <gtest/gtest.h>

#include <cstdint>

namespace framescope::ipc {
namespace {

TEST(SpscRing, HoldsCapacityMinusOneAndReportsFull) {
  SpscRing<std::uint32_t> ring(8);
  EXPECT_EQ(ring.capacity(), 7u);
  EXPECT_TRUE(ring.EmptyApprox());
  for (std::uint32_t i = 0; i < 7; ++i) EXPECT_TRUE(ring.TryPush(i)) << i;
  EXPECT_FALSE(ring.TryPush(99));  // full: the slack slot tells full from empty
  for (std::uint32_t i = 0; i < 7; ++i) {
    auto v = ring.TryPop();
    ASSERT_TRUE(v.has_value());
    EXPECT_EQ(*v, i);
  }
  EXPECT_FALSE(ring.TryPop().has_value());
  EXPECT_TRUE(ring.EmptyApprox());
}

TEST(SpscRing, KeepsOrderAcrossManyWrapArounds) {
  SpscRing<std::uint64_t> ring(4);
  std::uint64_t next_in = 0, next_out = 0;
  for (int round = 0; round < 1000; ++round) {
    int burst = round % 4;  // 0..3 items, up to the capacity
    for (int k = 0; k < burst; ++k) ASSERT_TRUE(ring.TryPush(next_in++));
    while (auto v = ring.TryPop()) ASSERT_EQ(*v, next_out++);
  }
  EXPECT_EQ(next_in, next_out);
}

TEST(SpscRing, ValidatesCapacity) {
  EXPECT_TRUE(SpscRing<int>::ValidCapacity(2));
  EXPECT_TRUE(SpscRing<int>::ValidCapacity(1024));
  EXPECT_FALSE(SpscRing<int>::ValidCapacity(0));
  EXPECT_FALSE(SpscRing<int>::ValidCapacity(1));
  EXPECT_FALSE(SpscRing<int>::ValidCapacity(12));
}

}  // namespace
}  // namespace framescope::ipc
