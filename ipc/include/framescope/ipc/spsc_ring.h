// A bounded, lock-free, single-producer single-consumer ring.
//
// Usage rule: exactly one thread calls TryPush (the producer) and exactly one
// thread calls TryPop (the consumer) at any one time.
// The ring carries small trivially copyable values: FrameScope puts slot
// indices of a preallocated FramePool in it, never frames.
//
// Capacity is fixed at construction (a power of two, set from config at
// start-up); one slot is kept empty so full and empty differ without a
// shared counter. Nothing allocates after construction.
//
// Layout: the two hot indices live on separate cache lines, and each side
// keeps a private cached copy of the other side's index, so in steady state a
// push or pop touches the peer's line only when its cache says full/empty.
// The consumer hands consumed slots back in batches (a cache line of slots,
// at most an eighth of the ring) and always before it reports empty; items
// themselves are published to the consumer one by one, at once.
#pragma once

#include <atomic>
#include <cassert>
#include <cstddef>
#include <cstring>
#include <memory>
#include <new>
#include <optional>
#include <type_traits>

namespace framescope::ipc {

// 64 on x86-64 and most ARM cores. std::hardware_destructive_interference_size
// would be the portable name, but GCC warns that its value may change between
// compiler versions, which would change the ABI of this header.
inline constexpr std::size_t kCacheLineBytes = 64;

template <class T>
class SpscRing {
  static_assert(std::is_trivially_copyable_v<T>, "the ring copies raw values");

 public:
  // REQUIRES: capacity is a power of two >= 2. Usable capacity is capacity - 1.
  explicit SpscRing(std::size_t capacity)
      : mask_(capacity - 1),
        publish_batch_(BatchFor(capacity)),
        storage_(new Line[LinesFor(capacity)]),
        slots_(reinterpret_cast<T*>(storage_.get() + 1)) {
    assert(capacity >= 2 && (capacity & (capacity - 1)) == 0);
  }
  SpscRing(const SpscRing&) = delete;
  SpscRing& operator=(const SpscRing&) = delete;

  static bool ValidCapacity(std::size_t capacity) {
    return capacity >= 2 && (capacity & (capacity - 1)) == 0;
  }

  std::size_t capacity() const { return mask_; }
  std::size_t publish_batch() const { return publish_batch_; }

  // Producer only. False when full; the value is not stored. "Full" may come
  // up to publish_batch() - 1 slots early while the consumer still has items
  // to take (it hands slots back in batches); never while it is idle.
  [[nodiscard]] bool TryPush(T value) {
    // relaxed: only the producer writes write_, so it reads its own last value.
    const std::size_t w = write_.load(std::memory_order_relaxed);
    const std::size_t next = (w + 1) & mask_;
    if (next == read_cache_) {
      // acquire: pairs with the consumer's release store in TryPop, so the
      // consumer is done reading the slot we are about to overwrite.
      read_cache_ = read_.load(std::memory_order_acquire);
      if (next == read_cache_) return false;
    }
    std::memcpy(slots_ + w, &value, sizeof(T));
    // release: publishes slots_[w] to the consumer's acquire load of write_.
    write_.store(next, std::memory_order_release);
    return true;
  }

  // Consumer only. Empty optional when there is nothing to take.
  [[nodiscard]] std::optional<T> TryPop() {
    const std::size_t r = read_local_;
    if (r == write_cache_) {
      // acquire: pairs with the producer's release store in TryPush, making
      // the slot's contents visible before we read it.
      write_cache_ = write_.load(std::memory_order_acquire);
      if (r == write_cache_) {
        // Empty: hand every consumed slot back before the caller waits, so
        // the producer never sees "full" while we are idle.
        Publish(r);
        return std::nullopt;
      }
    }
    T value;
    std::memcpy(&value, slots_ + r, sizeof(T));
    const std::size_t next = (r + 1) & mask_;
    read_local_ = next;
    // Consumed slots are handed back in batches of a cache line of slots:
    // a store of read_ per item would pull its line away from a producer
    // that polls it on a full ring, item by item.
    if (((next - read_published_) & mask_) >= publish_batch_) Publish(next);
    return value;
  }

  // Either side; a snapshot that may be stale by the time it returns (and
  // may say "not empty" for a ring the consumer has just emptied: callers
  // re-check with TryPop, which then hands the slots back).
  bool EmptyApprox() const {
    // acquire on both: a consistent-enough snapshot for a wait predicate;
    // the caller re-checks with TryPop before relying on it.
    return read_.load(std::memory_order_acquire) == write_.load(std::memory_order_acquire);
  }

 private:
  // Producer's line: its index and its cache of the consumer's index.
  alignas(kCacheLineBytes) std::atomic<std::size_t> write_{0};
  std::size_t read_cache_ = 0;
  // Consumer's line.
  alignas(kCacheLineBytes) std::atomic<std::size_t> read_{0};  // as published
  std::size_t read_local_ = 0;      // consumer-private: the next slot to read
  std::size_t read_published_ = 0;  // consumer-private: the last value stored in read_
  std::size_t write_cache_ = 0;
  // The slots, with one empty cache line before and after them so that no
  // other allocation shares a line with the first or last slots.
  struct alignas(kCacheLineBytes) Line {
    unsigned char bytes[kCacheLineBytes];
  };
  // A cache line of slots, but at most an eighth of the ring, so a small
  // ring (a frame pool's) hands slots back one by one.
  static std::size_t BatchFor(std::size_t capacity) {
    std::size_t per_line = kCacheLineBytes / sizeof(T) > 0 ? kCacheLineBytes / sizeof(T) : 1;
    std::size_t eighth = capacity / 8 > 0 ? capacity / 8 : 1;
    return per_line < eighth ? per_line : eighth;
  }
  void Publish(std::size_t r) {
    if (r == read_published_) return;
    // release: pairs with the producer's acquire load of read_ in TryPush;
    // the slots before r may be reused only after our reads of them.
    read_.store(r, std::memory_order_release);
    read_published_ = r;
  }
  static std::size_t LinesFor(std::size_t capacity) {
    return (capacity * sizeof(T) + kCacheLineBytes - 1) / kCacheLineBytes + 2;
  }
  // Shared, read-only after construction.
  alignas(kCacheLineBytes) const std::size_t mask_;
  const std::size_t publish_batch_;
  const std::unique_ptr<Line[]> storage_;
  T* const slots_;
};

static_assert(alignof(SpscRing<int>) == kCacheLineBytes);
static_assert(sizeof(SpscRing<int>) >= 3 * kCacheLineBytes, "indices share a cache line");

}  // namespace framescope::ipc
