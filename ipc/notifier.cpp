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
  // seq_cst: with the waiter's seq_cst store of sleeping_ and its re-check of
  // the ring, this forms a Dekker pair: either the waiter sees our item, or we
  // see sleeping_ == true and write the eventfd. Both missing is impossible.
  if (!sleeping_.load(std::memory_order_seq_cst)) return;
  const std::uint64_t one = 1;
  // EAGAIN means the counter is already non-zero: the waiter will wake anyway.
  [[maybe_unused]] ssize_t n = ::write(fd_.get(), &one, sizeof one);
}

bool Notifier::Wait(std::chrono::milliseconds timeout, const std::function<bool()>& ready) {
  // seq_cst: pairs with the seq_cst load in Notify (see there).
  sleeping_.store(true, std::memory_order_seq_cst);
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
  sleeping_.store(false, std::memory_order_relaxed);
  return result;
}

}  // namespace framescope::ipc
