// Sleep/wake for the consumer of a ring, without spinning and without lost
// wake-ups, on an eventfd (so a poll loop can also wait on it).
//
// Protocol (the consumer never sleeps while an item is waiting):
//   consumer: if (ring.TryPop()) ...; else notifier.Wait(timeout, [&]{ return !ring.EmptyApprox();
//   }); producer: if (ring.TryPush(x)) notifier.Notify();
// Notify is cheap when nobody waits: one atomic read-modify-write, no syscall.
//
// Thread-safety: any number of threads may Notify; one thread Waits.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>

#include "framescope/base/status.h"
#include "framescope/base/unique_fd.h"

namespace framescope::ipc {

class Notifier {
 public:
  static Result<Notifier> Create();
  Notifier(Notifier&&) noexcept;
  Notifier& operator=(Notifier&&) = delete;

  // Wakes the waiter if it is (about to be) asleep.
  void Notify();

  // Returns when ready() is true, Notify was called, or the timeout passed;
  // it may also return early (a Notify meant for an earlier wait), so
  // callers loop.
  // ready() is checked after announcing the wait, so a Notify that raced with
  // the caller's own emptiness check is never lost. Returns ready()'s last value.
  bool Wait(std::chrono::milliseconds timeout, const std::function<bool()>& ready);

  int fd() const { return fd_.get(); }

 private:
  explicit Notifier(UniqueFd fd) : fd_(std::move(fd)) {}
  UniqueFd fd_;
  std::atomic<std::uint32_t> sleeping_{0};  // 1 while a Wait is in progress
};

}  // namespace framescope::ipc
