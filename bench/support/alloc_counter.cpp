#include "alloc_counter.h"

#include <atomic>
#include <cstdlib>
#include <new>

namespace {
// The process-wide counter and high-water mark the replacement operator new
// keeps. Relaxed: each is a statistic read after the work it counts, on the
// thread that did it or after a join, never used to publish other data.
std::atomic<std::uint64_t> g_allocations{0};
std::atomic<std::size_t> g_largest_bytes{0};

void Count(std::size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  std::size_t seen = g_largest_bytes.load(std::memory_order_relaxed);
  while (n > seen && !g_largest_bytes.compare_exchange_weak(seen, n, std::memory_order_relaxed)) {
  }
}
}  // namespace

namespace framescope::bench {
std::uint64_t AllocationsSoFar() {
  return g_allocations.load(std::memory_order_relaxed);
}
std::size_t ResetLargestAllocationBytes() {
  return g_largest_bytes.exchange(0, std::memory_order_relaxed);
}
}  // namespace framescope::bench

// The replacements pair malloc with free themselves; GCC cannot see that.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void* operator new(std::size_t n) {
  Count(n);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) {
  Count(n);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept {
  std::free(p);
}
void operator delete(void* p, std::size_t) noexcept {
  std::free(p);
}
void operator delete[](void* p) noexcept {
  std::free(p);
}
void operator delete[](void* p, std::size_t) noexcept {
  std::free(p);
}
#pragma GCC diagnostic pop
