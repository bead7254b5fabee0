#include "pacer.h"

#include <thread>

namespace framescope::hal {

void Pacer::WaitFor(std::chrono::nanoseconds stream_time) {
  if (!native_) return;
  auto now = std::chrono::steady_clock::now();
  if (!started_) {
    start_ = now - stream_time;
    started_ = true;
    return;
  }
  auto due = start_ + stream_time;
  // A consumer that fell far behind does not make us burst to catch up: the
  // camera would not have waited either.
  if (now - due > std::chrono::seconds(1))
    start_ = now - stream_time;
  else
    std::this_thread::sleep_until(due);
}

}  // namespace framescope::hal
