// The capture stage (pipeline.h): frames from the source into free pool
// slots, their indices to the valuation stage; the camera's losses and
// reopenings to the journal. Private to pipeline/.
//
// Thread-safety: Run is the capture thread's loop; everything below is that
// thread's alone but description(), constant after construction.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>

#include "framescope/hal/source.h"
#include "stage_links.h"

namespace framescope::pipeline::internal {

class CaptureStage {
 public:
  CaptureStage(StageLinks& links, std::unique_ptr<hal::Source> source);
  // Until a stop, the end of a file or a fatal error (links.Fail); then
  // sets links.capture_done.
  void Run();
  // What the camera granted at start ("YUYV 640x360 at 30.00 fps ..").
  const std::string& description() const { return description_; }

 private:
  void NoteCameraChanges(const hal::SourceCounters& counters);

  StageLinks& links_;
  const std::string description_;
  std::unique_ptr<hal::Source> source_;
  hal::Frame scratch_;  // frames nobody will score
  // What the journal was last told about the camera.
  std::uint64_t camera_lost_seen_ = 0;
  std::uint64_t camera_reopened_seen_ = 0;
  Clock::time_point camera_lost_at_{};
};

}  // namespace framescope::pipeline::internal
