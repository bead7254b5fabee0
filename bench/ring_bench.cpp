// BM_SpscRing against BM_BoostSpscQueue: same element type, same capacity,
// same two threads (a producer thread and the benchmark thread consuming),
// so their items-per-second ratio means something. Both sides spin on a
// full or empty ring, as a latency-bound pipeline would. The machine is
// shared: run with repetitions and --benchmark_enable_random_interleaving,
// and compare medians.
#include <benchmark/benchmark.h>

#include <atomic>
#include <boost/lockfree/spsc_queue.hpp>
#include <cstdint>
#include <thread>

#include "framescope/ipc/spsc_ring.h"

namespace {

constexpr std::size_t kCapacity = 1024;
constexpr std::int64_t kBatch = 1 << 16;  // items per benchmark iteration

// The producer streams without pause until told to stop; the timed loop
// consumes kBatch items per iteration. The stop flag sits on a line of its
// own so the producer's polling does not touch the consumer's stack.
struct alignas(64) StopFlag {
  std::atomic<bool> stop{false};
};

template <class Push, class Pop>
void Transfer(benchmark::State& state, Push push, Pop pop) {
  StopFlag flag;
  // `push` is copied into the producer's own closure: read through a
  // reference it would live on the consumer's stack, next to what the
  // consumer writes, and every push would pay for that false sharing.
  std::thread producer([&flag, push]() mutable {
    std::uint32_t v = 0;
    // relaxed: only ends the loop; the join below orders everything else.
    // Checked only when the ring is full, as a real producer would.
    while (true) {
      if (push(v))
        ++v;
      else if (flag.stop.load(std::memory_order_relaxed))
        break;
    }
  });
  std::uint32_t expect = 0;
  for (auto _ : state) {
    for (std::int64_t got = 0; got < kBatch;) {
      std::uint32_t x;
      if (pop(x)) {
        if (x != expect) state.SkipWithError("out of order");
        ++expect;
        ++got;
      }
    }
  }
  flag.stop.store(true, std::memory_order_relaxed);
  producer.join();
  state.SetItemsProcessed(state.iterations() * kBatch);
}

void BM_SpscRing(benchmark::State& state) {
  framescope::ipc::SpscRing<std::uint32_t> ring(kCapacity);
  Transfer(
      state, [&](std::uint32_t v) { return ring.TryPush(v); },
      [&](std::uint32_t& out) {
        auto v = ring.TryPop();
        if (!v) return false;
        out = *v;
        return true;
      });
}

void BM_BoostSpscQueue(benchmark::State& state) {
  // capacity - 1 usable slots, as SpscRing(kCapacity) has.
  boost::lockfree::spsc_queue<std::uint32_t> queue(kCapacity - 1);
  Transfer(
      state, [&](std::uint32_t v) { return queue.push(v); },
      [&](std::uint32_t& out) { return queue.pop(out); });
}

}  // namespace

BENCHMARK(BM_SpscRing)->UseRealTime()->MinTime(0.5);
BENCHMARK(BM_BoostSpscQueue)->UseRealTime()->MinTime(0.5);
