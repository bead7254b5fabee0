// BM_SpscRing against BM_BoostSpscQueue: same element type, same capacity,
// same two threads (a producer thread and the benchmark thread consuming),
// so their items-per-second ratio means something.
#include <benchmark/benchmark.h>

#include <atomic>
#include <boost/lockfree/spsc_queue.hpp>
#include <cstdint>
#include <thread>

#include "framescope/ipc/spsc_ring.h"

namespace {

constexpr std::size_t kCapacity = 1024;
constexpr std::int64_t kBatch = 1 << 16;  // items per benchmark iteration

template <class Push, class Pop>
void Transfer(benchmark::State& state, Push push, Pop pop) {
  std::atomic<bool> stop{false};
  std::atomic<std::int64_t> wanted{0};
  std::thread producer([&] {
    std::uint32_t v = 0;
    std::int64_t sent = 0;
    while (!stop.load(std::memory_order_relaxed)) {
      if (sent < wanted.load(std::memory_order_acquire)) {
        if (push(v)) {
          ++v;
          ++sent;
        }
      }
    }
  });
  std::uint32_t expect = 0;
  for (auto _ : state) {
    wanted.fetch_add(kBatch, std::memory_order_release);
    for (std::int64_t got = 0; got < kBatch;) {
      std::uint32_t x;
      if (pop(x)) {
        if (x != expect) state.SkipWithError("out of order");
        ++expect;
        ++got;
      }
    }
  }
  stop = true;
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
