#include "framescope/ipc/frame_pool.h"

#include <gtest/gtest.h>

#include <set>
#include <vector>

namespace framescope::ipc {
namespace {

TEST(FramePool, HandsOutEachSlotOnceUntilReleased) {
  int built = 0;
  FramePool<std::vector<int>> pool(5, [&] {
    ++built;
    return std::vector<int>(16);
  });
  EXPECT_EQ(built, 5);
  std::set<SlotIndex> taken;
  for (int i = 0; i < 5; ++i) {
    auto s = pool.Acquire();
    ASSERT_TRUE(s.has_value());
    EXPECT_TRUE(taken.insert(*s).second) << "slot handed out twice";
    EXPECT_EQ(pool[*s].size(), 16u);
  }
  EXPECT_FALSE(pool.Acquire().has_value());  // all in use
  pool.Release(*taken.begin());
  auto again = pool.Acquire();
  ASSERT_TRUE(again.has_value());
  EXPECT_EQ(*again, *taken.begin());
}

TEST(FramePool, RingCapacityLeavesTheSpareSlot) {
  EXPECT_EQ(RingCapacityFor(1), 2u);
  EXPECT_EQ(RingCapacityFor(3), 4u);
  EXPECT_EQ(RingCapacityFor(4), 8u);
  EXPECT_EQ(RingCapacityFor(8), 16u);
}

}  // namespace
}  // namespace framescope::ipc
