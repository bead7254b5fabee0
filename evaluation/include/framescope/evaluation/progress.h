// Progress of a long run on stderr (frames, frames per second, time left),
// only when stderr is a terminal, at most twice a second.
#pragma once

#include <chrono>
#include <cstdint>

namespace framescope::evaluation {

class Progress {
 public:
  Progress();
  ~Progress();
  // `fraction` of the work done, in [0, 1], or negative when unknown.
  void Update(std::uint64_t frames, double fraction);

 private:
  bool enabled_;
  bool printed_ = false;
  std::chrono::steady_clock::time_point start_, last_;
};

}  // namespace framescope::evaluation
