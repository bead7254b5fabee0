#include "alloc_counter.h"

#include <atomic>
#include <cstdlib>
#include <new>

namespace {
// The one process-wide counter the replacement operator new needs.
std::atomic<std::uint64_t> g_allocations{0};
}  // namespace

namespace framescope::bench {
std::uint64_t AllocationsSoFar() {
  return g_allocations.load(std::memory_order_relaxed);
}
}  // namespace framescope::bench

// The replacements pair malloc with free themselves; GCC cannot see that.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void* operator new(std::size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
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
