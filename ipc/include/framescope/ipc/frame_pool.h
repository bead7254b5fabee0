// A fixed set of preallocated slots and the free list that hands them out.
//
// Ownership moves with the slot index: whoever holds an index owns that slot
// until it gives the index back. The free list is a SpscRing, so exactly one
// thread Acquires (the capture thread) and exactly one thread Releases at any
// one time (the thread at the end of the slot's path). Nothing allocates after
// construction.
#pragma once

#include <cstdint>
#include <optional>
#include <vector>

#include "framescope/ipc/spsc_ring.h"

namespace framescope::ipc {

using SlotIndex = std::uint32_t;

// Smallest power of two > n: a ring that holds n items needs one spare slot.
inline std::size_t RingCapacityFor(std::size_t n) {
  std::size_t c = 2;
  while (c < n + 1) c <<= 1;
  return c;
}

template <class Slot>
class FramePool {
 public:
  // Creates `slots` slots, each built by make_slot() once, here.
  template <class MakeSlot>
  FramePool(std::size_t slots, MakeSlot make_slot) : free_(RingCapacityFor(slots)) {
    slots_.reserve(slots);
    for (std::size_t i = 0; i < slots; ++i) {
      slots_.push_back(make_slot());
      [[maybe_unused]] bool ok = free_.TryPush(static_cast<SlotIndex>(i));
    }
  }

  std::size_t size() const { return slots_.size(); }

  // Acquiring thread only. Empty when every slot is in use.
  std::optional<SlotIndex> Acquire() { return free_.TryPop(); }
  // Either thread; may be stale (a wait predicate: re-check with Acquire).
  bool AvailableApprox() const { return !free_.EmptyApprox(); }

  // Releasing thread only. REQUIRES: index came from Acquire and is owned by the caller.
  void Release(SlotIndex index) {
    [[maybe_unused]] bool ok = free_.TryPush(index);
    // Cannot be full: there are only size() indices and the ring holds size().
  }

  // REQUIRES: the caller owns `index`.
  Slot& operator[](SlotIndex index) { return slots_[index]; }

 private:
  std::vector<Slot> slots_;
  SpscRing<SlotIndex> free_;
};

}  // namespace framescope::ipc
