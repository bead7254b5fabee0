#include "pacer.h"

#include <cmath>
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

void Pacer::Deliver(Frame& frame, std::uint64_t index, double fps) {
  frame.stream_time = std::chrono::nanoseconds(
      static_cast<std::int64_t>(std::llround(1e9 * static_cast<double>(index) / fps)));
  WaitFor(frame.stream_time);
  frame.captured_mono = std::chrono::steady_clock::now();
  frame.captured_wall = std::chrono::system_clock::now();
}

}  // namespace framescope::hal
