#include "counters.h"

#include <cinttypes>
#include <cstdio>

namespace framescope::daemon {

std::string Counters::Format() const {
  auto get = [](const std::atomic<std::uint64_t>& a) { return a.load(std::memory_order_relaxed); };
  const std::uint64_t scored = get(frames_scored), selected = get(frames_selected);
  char buf[2048];
  std::snprintf(
      buf, sizeof buf,
      "frames_captured %" PRIu64 "\nframes_skipped_overrun %" PRIu64
      "\nframes_skipped_score_every %" PRIu64 "\nframes_corrupt %" PRIu64
      "\nframes_dropped_by_driver %" PRIu64 "\ncamera_lost %" PRIu64 "\nframes_scored %" PRIu64
      "\nframes_unvalued_at_stop %" PRIu64 "\nframes_degenerate %" PRIu64
      "\nframes_selected %" PRIu64 "\nframes_lost_to_pause %" PRIu64 "\nspool_bytes %" PRIu64
      "\nselection_paused_ms %" PRIu64
      "\ncapture_to_score_ms_mean %.1f\ncapture_to_score_ms_max %.1f"
      "\nscore_to_durable_ms_mean %.1f\nscore_to_durable_ms_max %.1f"
      "\ncapture_to_durable_ms_mean %.1f\ncapture_to_durable_ms_max %.1f\n",
      get(frames_captured), get(frames_skipped_overrun), get(frames_skipped_score_every),
      get(frames_corrupt), get(frames_dropped_by_driver), get(camera_lost), scored,
      get(frames_unvalued_at_stop), get(frames_degenerate), selected, get(frames_lost_to_pause),
      get(spool_bytes), get(selection_paused_ms),
      scored
          ? 1e-6 * static_cast<double>(get(capture_to_score_ns_sum)) / static_cast<double>(scored)
          : 0.0,
      1e-6 * static_cast<double>(get(capture_to_score_ns_max)),
      selected
          ? 1e-6 * static_cast<double>(get(score_to_durable_ns_sum)) / static_cast<double>(selected)
          : 0.0,
      1e-6 * static_cast<double>(get(score_to_durable_ns_max)),
      selected ? 1e-6 * static_cast<double>(get(capture_to_durable_ns_sum)) /
                     static_cast<double>(selected)
               : 0.0,
      1e-6 * static_cast<double>(get(capture_to_durable_ns_max)));
  return buf;
}

nlohmann::json Counters::ToJson() const {
  auto get = [](const std::atomic<std::uint64_t>& a) { return a.load(std::memory_order_relaxed); };
  const std::uint64_t scored = get(frames_scored), selected = get(frames_selected);
  return {
      {"frames_captured", get(frames_captured)},
      {"frames_skipped_overrun", get(frames_skipped_overrun)},
      {"frames_skipped_score_every", get(frames_skipped_score_every)},
      {"frames_corrupt", get(frames_corrupt)},
      {"frames_dropped_by_driver", get(frames_dropped_by_driver)},
      {"camera_lost", get(camera_lost)},
      {"camera_available", camera_available.load(std::memory_order_relaxed)},
      {"frames_scored", scored},
      {"frames_unvalued_at_stop", get(frames_unvalued_at_stop)},
      {"frames_degenerate", get(frames_degenerate)},
      {"frames_selected", selected},
      {"frames_lost_to_pause", get(frames_lost_to_pause)},
      {"spool_bytes", get(spool_bytes)},
      {"selection_paused_ms", get(selection_paused_ms)},
      {"capture_to_score_ms_mean",
       scored
           ? 1e-6 * static_cast<double>(get(capture_to_score_ns_sum)) / static_cast<double>(scored)
           : 0.0},
      {"capture_to_score_ms_max", 1e-6 * static_cast<double>(get(capture_to_score_ns_max))},
      {"score_to_durable_ms_mean", selected
                                       ? 1e-6 * static_cast<double>(get(score_to_durable_ns_sum)) /
                                             static_cast<double>(selected)
                                       : 0.0},
      {"score_to_durable_ms_max", 1e-6 * static_cast<double>(get(score_to_durable_ns_max))},
      {"capture_to_durable_ms_mean",
       selected ? 1e-6 * static_cast<double>(get(capture_to_durable_ns_sum)) /
                      static_cast<double>(selected)
                : 0.0},
      {"capture_to_durable_ms_max", 1e-6 * static_cast<double>(get(capture_to_durable_ns_max))},
  };
}

}  // namespace framescope::daemon
