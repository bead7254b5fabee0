// Idle windows (learning.idle): when the vehicle may spend its CPU on
// retraining. Every enabled condition must hold, without a break, for
// min_duration_s:
//   parked     no camera frame for no_frames_s, or (on_source_end) a file
//              source that has ended and idles (camera.at_end = "idle")
//   load       the 1-minute load average (sysinfo(2)) below max_load
//   mains      (require_mains) on mains power: a power supply of type
//              "Mains" or "USB" online. A box that reports no supply at all
//              (most edge boxes on vehicle DC) counts as mains; one that
//              reports only batteries does not
//   window     (window set) the local time inside "HH:MM-HH:MM"
//   labels     no selected frame waits for its labels while the oracle is
//              reachable: they belong to the phase about to be trained (an
//              oracle that is down does not hold retraining back)
// The readings are taken by the caller (hal/machine_probes.h) and passed
// in, so the rule is tested on its own.
// Thread-safety: one thread (the learning thread).
#pragma once

#include <chrono>
#include <optional>
#include <string>

#include "framescope/config/config.h"

namespace framescope::learning {

struct IdleSample {
  std::chrono::steady_clock::time_point now;
  std::chrono::steady_clock::duration since_last_frame{};  // since the daemon started if none
  bool source_ended = false;
  std::optional<double> load1;         // nullopt: unreadable (counts as too busy)
  std::optional<bool> on_mains;        // nullopt: no power supply reported (counts as mains)
  int local_minute = 0;                // minutes since local midnight
  std::uint64_t labels_in_flight = 0;  // frames pending upload while the uplink is healthy
};

class IdleMonitor {
 public:
  explicit IdleMonitor(const config::IdleConfig& config);
  // Takes one sample; true when every condition has held for min_duration_s.
  bool Update(const IdleSample& sample);
  // Why the last sample was not idle ("frames arriving", "load 2.30 >= 1.50",
  // "on battery", "outside 22:00-06:00", "12 frames still being labelled",
  // "idle for 12 s of 30 s"), or "idle".
  const std::string& reason() const { return reason_; }

 private:
  config::IdleConfig config_;
  int window_from_ = 0, window_to_ = 0;
  bool have_window_ = false;
  std::optional<std::chrono::steady_clock::time_point> since_;  // conditions hold since
  std::string reason_ = "not sampled yet";
};
}  // namespace framescope::learning
