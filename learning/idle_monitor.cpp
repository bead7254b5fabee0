#include "framescope/learning/idle_monitor.h"

#include "framescope/base/human_format.h"

namespace framescope::learning {

IdleMonitor::IdleMonitor(const config::IdleConfig& config) : config_(config) {
  have_window_ =
      !config_.window.empty() && config::ParseTimeWindow(config_.window, window_from_, window_to_);
}

bool IdleMonitor::Update(const IdleSample& s) {
  std::string why;
  const bool parked = s.since_last_frame >= std::chrono::seconds(config_.no_frames_s) ||
                      (config_.on_source_end && s.source_ended);
  if (!parked) {
    why = "frames arriving";
  } else if (!s.load1) {
    why = "load average unreadable";
  } else if (*s.load1 >= config_.max_load) {
    why = "load " + FormatFixed(*s.load1, 2) + " >= " + FormatFixed(config_.max_load, 2);
  } else if (config_.require_mains && s.on_mains && !*s.on_mains) {
    why = "on battery";
  } else if (have_window_ && !config::InTimeWindow(s.local_minute, window_from_, window_to_)) {
    why = "outside " + config_.window;
  } else if (s.labels_in_flight > 0) {
    why = std::to_string(s.labels_in_flight) + " frames still being labelled";
  }
  if (!why.empty()) {
    since_.reset();
    reason_ = why;
    return false;
  }
  if (!since_) since_ = s.now;
  const auto held = std::chrono::duration_cast<std::chrono::seconds>(s.now - *since_);
  if (held < std::chrono::seconds(config_.min_duration_s)) {
    reason_ = "idle for " + std::to_string(held.count()) + " s of " +
              std::to_string(config_.min_duration_s) + " s";
    return false;
  }
  reason_ = "idle";
  return true;
}

}  // namespace framescope::learning
