// One camera frame in a pool slot. The pixel buffer is allocated once, when
// the pool is built, at the source's frame size; sources decode into it.
#pragma once

#include <chrono>
#include <cstdint>
#include <opencv2/core/mat.hpp>
#include <vector>

namespace framescope::hal {

struct Frame {
  std::uint64_t seq = 0;      // per source, counts every frame delivered (never reused)
  std::uint64_t segment = 0;  // a new segment after a loop, reopen or gap
  std::chrono::steady_clock::time_point captured_mono;
  std::chrono::system_clock::time_point captured_wall;
  // Position in the source's own timeline (capture time since the first
  // frame, or frame index / fps): budgets "per hour" count stream time, so
  // pace = "max" replays them faithfully. It never goes back within a
  // source's life: a loop of a file continues the timeline, as a camera
  // would, and starts a new segment only.
  std::chrono::nanoseconds stream_time{0};
  cv::Mat bgr;  // 8-bit, 3 channels
  // The frame as the camera encoded it (MJPEG), stored byte-for-byte if the
  // frame is selected; empty when the source delivers raw pixels.
  std::vector<std::uint8_t> jpeg;
};

}  // namespace framescope::hal
