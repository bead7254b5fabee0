#include "framescope/pipeline/counters.h"

#include <chrono>
#include <cstdio>

namespace framescope::pipeline {

double Counters::OldestPendingAgeS() const {
  const std::int64_t at = oldest_pending_at_ms.load(std::memory_order_relaxed);
  if (at == 0) return 0;
  const std::int64_t now = std::chrono::duration_cast<std::chrono::milliseconds>(
                               std::chrono::system_clock::now().time_since_epoch())
                               .count();
  return now > at ? 1e-3 * static_cast<double>(now - at) : 0.0;
}

std::string Counters::Format() const {
  std::string out;
  char buf[160];
  const nlohmann::json all = ToJson();
  for (auto it = all.begin(); it != all.end(); ++it) {
    const std::string& name = it.key();
    const nlohmann::json& v = it.value();
    if (v.is_boolean()) continue;  // states, not counters
    if (v.is_number_float())
      std::snprintf(buf, sizeof buf, "%s %.1f\n", name.c_str(), v.get<double>());
    else
      std::snprintf(buf, sizeof buf, "%s %s\n", name.c_str(), v.dump().c_str());
    out += buf;
  }
  return out;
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
      {"selection_paused", selection_paused.load(std::memory_order_relaxed)},
      {"disk_full", disk_full.load(std::memory_order_relaxed)},
      {"reserve_held", reserve_held.load(std::memory_order_relaxed)},
      {"frames_evicted", get(frames_evicted)},
      {"frames_evicted_open_phase", get(frames_evicted_open_phase)},
      {"evicted_bytes", get(evicted_bytes)},
      {"frames_retained", get(frames_retained)},
      {"retained_bytes", get(retained_bytes)},
      {"frames_pending", get(frames_pending)},
      {"oldest_pending_age_s", OldestPendingAgeS()},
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
      {"source_ended", source_ended.load(std::memory_order_relaxed)},
      {"frames_detected", get(frames_detected)},
      {"objects_detected", get(objects_detected)},
      {"detector_model_version", get(detector_model_version)},
  };
}

}  // namespace framescope::pipeline
