// Private: holds a source to real time ("native" pace) or lets it run ("max").
#pragma once

#include <chrono>
#include <cstdint>

#include "framescope/hal/frame.h"

namespace framescope::hal {

class Pacer {
 public:
  explicit Pacer(bool native) : native_(native) {}
  // Re-anchors real time at the next frame (after a loop or reopen), so
  // the time a reopen took is not made up by a burst.
  void Restart() { started_ = false; }
  // Sleeps until `stream_time` after the start of the timeline, in real time.
  void WaitFor(std::chrono::nanoseconds stream_time);
  // Gives `frame` its place in the timeline (frame `index` of the loop at
  // `fps`), holds it to real time, then stamps its capture clocks.
  void Deliver(Frame& frame, std::uint64_t index, double fps);

 private:
  bool native_;
  bool started_ = false;
  std::chrono::steady_clock::time_point start_;
};

}  // namespace framescope::hal
