#include "framescope/ipc/notifier.h"

#include <poll.h>
#include <sys/eventfd.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>

namespace framescope::ipc {

Result<Notifier> Notifier::Create() {
  int fd = ::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
  if (fd < 0) return ErrnoStatus("eventfd", errno);
  return Notifier(UniqueFd(fd));
}

Notifier::Notifier(Notifier&& o) noexcept
    : fd_(std::move(o.fd_)), sleeping_(o.sleeping_.load(std::memory_order_relaxed)) {}

void Notifier::Notify() {
  // acq_rel read-modify-write, paired with the waiter's exchange in Wait.
  // A plain load here could pass the caller's release store of the ring
  // index (store-load reordering, which x86's store buffer really does) and
  // the wake-up would be lost. Two RMWs on sleeping_ are ordered: if ours
  // comes first, the waiter's exchange reads from it and so sees the item
  // pushed before it; if the waiter's comes first, we read 1 and wake it.
  if (sleeping_.fetch_add(0, std::memory_order_acq_rel) == 0) return;
  const std::uint64_t one = 1;
  // EAGAIN means the counter is already non-zero: the waiter will wake anyway.
  [[maybe_unused]] ssize_t n = ::write(fd_.get(), &one, sizeof one);
}

bool Notifier::Wait(std::chrono::milliseconds timeout, const std::function<bool()>& ready) {
  // acq_rel: pairs with the RMW in Notify (see there); also keeps ready()'s
  // loads of the ring indices after this announcement.
  sleeping_.exchange(1, std::memory_order_acq_rel);
  bool result = ready();
  if (!result) {
    pollfd p{fd_.get(), POLLIN, 0};
    int rc;
    do {
      rc = ::poll(&p, 1, static_cast<int>(timeout.count()));
    } while (rc < 0 && errno == EINTR);
    std::uint64_t drained;
    [[maybe_unused]] ssize_t n = ::read(fd_.get(), &drained, sizeof drained);
    result = ready();
  }
  // relaxed: a late Notify after this only costs one spurious eventfd write,
  // which the next Wait drains.
  sleeping_.store(0, std::memory_order_relaxed);
  return result;
}

}  // namespace framescope::ipc
