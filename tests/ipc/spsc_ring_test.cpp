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

namespace framescope::ipc {
namespace {

TEST(SpscRing, SmallRingsHandSlotsBackOneByOne) {
  SpscRing<std::uint32_t> ring(8);
  EXPECT_EQ(ring.publish_batch(), 1u);
  for (std::uint32_t i = 0; i < 7; ++i) ASSERT_TRUE(ring.TryPush(i));
  ASSERT_TRUE(ring.TryPop().has_value());
  EXPECT_TRUE(ring.TryPush(7)) << "a frame ring must see a freed slot at once";
}

TEST(SpscRing, LargeRingsHandSlotsBackInBatchesAndAllWhenEmpty) {
  SpscRing<std::uint32_t> ring(1024);
  const std::size_t batch = ring.publish_batch();
  EXPECT_EQ(batch, 16u);  // a cache line of 4-byte slots
  for (std::uint32_t i = 0; i < 1023; ++i) ASSERT_TRUE(ring.TryPush(i));
  for (std::size_t k = 0; k + 1 < batch; ++k) ASSERT_TRUE(ring.TryPop().has_value());
  EXPECT_FALSE(ring.TryPush(0)) << "fewer than a batch consumed: not yet handed back";
  ASSERT_TRUE(ring.TryPop().has_value());
  for (std::size_t k = 0; k < batch; ++k)
    EXPECT_TRUE(ring.TryPush(static_cast<std::uint32_t>(k))) << k;
  EXPECT_FALSE(ring.TryPush(0));
  // Drain completely: the empty report hands everything back, so the
  // producer sees the whole capacity again.
  std::size_t drained = 0;
  while (ring.TryPop()) ++drained;
  EXPECT_EQ(drained, 1023u);
  EXPECT_TRUE(ring.EmptyApprox());
  for (std::uint32_t i = 0; i < 1023; ++i) ASSERT_TRUE(ring.TryPush(i)) << i;
}

}  // namespace
}  // namespace framescope::ipc
