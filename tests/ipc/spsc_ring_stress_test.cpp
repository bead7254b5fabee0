// Multi-threaded stress of the ring and its notifier, meant for
// ThreadSanitizer: a producer and a consumer move millions of sequence
// numbers through small rings; the consumer sleeps on the notifier whenever
// the ring is empty. No loss, no duplication, order kept, no lost wake-up.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <thread>
#include <vector>

#include "framescope/ipc/frame_pool.h"
#include "framescope/ipc/notifier.h"
#include "framescope/ipc/spsc_ring.h"

namespace framescope::ipc {
namespace {

// Under TSan everything runs ~10x slower; the counts still cross every
// wrap-around and full/empty transition many thousand times.
constexpr std::uint64_t kItems = 2'000'000;

TEST(SpscRingStress, NoLossNoDuplicationOrderKept) {
  for (std::size_t capacity : {2u, 16u, 1024u}) {
    SpscRing<std::uint64_t> ring(capacity);
    std::thread producer([&] {
      for (std::uint64_t i = 0; i < kItems;) {
        if (ring.TryPush(i))
          ++i;
        else
          std::this_thread::yield();
      }
    });
    std::uint64_t expect = 0;
    while (expect < kItems) {
      if (auto v = ring.TryPop()) {
        ASSERT_EQ(*v, expect) << "capacity " << capacity;
        ++expect;
      } else {
        std::this_thread::yield();
      }
    }
    producer.join();
    EXPECT_FALSE(ring.TryPop().has_value());
  }
}

TEST(SpscRingStress, SleepingConsumerNeverMissesAWakeUp) {
  SpscRing<std::uint64_t> ring(8);
  auto notifier = Notifier::Create();
  ASSERT_TRUE(notifier.ok()) << notifier.status().message();
  constexpr std::uint64_t kCount = 200'000;
  std::thread producer([&] {
    for (std::uint64_t i = 0; i < kCount;) {
      if (ring.TryPush(i)) {
        notifier->Notify();
        ++i;
        // Bursts and pauses, so the consumer really goes to sleep.
        if (i % 64 == 0) std::this_thread::sleep_for(std::chrono::microseconds(50));
      }
    }
  });
  std::uint64_t expect = 0;
  int sleeps = 0, lost = 0;
  while (expect < kCount) {
    if (auto v = ring.TryPop()) {
      ASSERT_EQ(*v, expect);
      ++expect;
      continue;
    }
    // The producer never pauses for more than a few milliseconds, so a wait
    // that runs into its timeout slept through a Notify: a lost wake-up.
    // (Early returns without an item are allowed: spurious wake-ups.)
    auto start = std::chrono::steady_clock::now();
    notifier->Wait(std::chrono::milliseconds(1000), [&] { return !ring.EmptyApprox(); });
    lost += std::chrono::steady_clock::now() - start >= std::chrono::milliseconds(900);
    ++sleeps;
  }
  producer.join();
  EXPECT_EQ(lost, 0);
  EXPECT_GT(sleeps, 100) << "the consumer must really have slept";
}

TEST(SpscRingStress, PoolSlotsCirculateBetweenTwoThreads) {
  // The daemon's shape: capture acquires slots and passes indices on a ring;
  // valuation writes to the slot's memory and releases it back.
  FramePool<std::vector<std::uint64_t>> pool(4, [] { return std::vector<std::uint64_t>(8, 0); });
  SpscRing<SlotIndex> to_valuation(8);
  constexpr std::uint64_t kFrames = 300'000;
  std::thread capture([&] {
    for (std::uint64_t seq = 0; seq < kFrames;) {
      auto slot = pool.Acquire();
      if (!slot) {
        std::this_thread::yield();
        continue;
      }
      for (auto& v : pool[*slot]) v = seq;  // the "frame"
      while (!to_valuation.TryPush(*slot)) std::this_thread::yield();
      ++seq;
    }
  });
  std::uint64_t expect = 0;
  while (expect < kFrames) {
    auto slot = to_valuation.TryPop();
    if (!slot) {
      std::this_thread::yield();
      continue;
    }
    for (auto v : pool[*slot]) ASSERT_EQ(v, expect);
    pool.Release(*slot);
    ++expect;
  }
  capture.join();
}

}  // namespace
}  // namespace framescope::ipc
