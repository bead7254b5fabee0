// What the pipeline counts. Each counter is written by one thread and read
// by any (relaxed atomics: a counter is a statistic, it orders nothing).
#pragma once

#include <atomic>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>

namespace framescope::daemon {

struct Counters {
  std::atomic<std::uint64_t> frames_captured{0};         // capture thread
  std::atomic<std::uint64_t> frames_skipped_overrun{0};  // capture: no free slot, valuation behind
  std::atomic<std::uint64_t> frames_skipped_score_every{0};
  std::atomic<std::uint64_t> frames_corrupt{0};
  std::atomic<std::uint64_t> frames_dropped_by_driver{0};  // capture: gaps in V4L2 sequence numbers
  std::atomic<std::uint64_t> camera_lost{0};               // capture: the device went away
  std::atomic<bool> camera_available{true};
  std::atomic<std::uint64_t> frames_scored{0};            // valuation thread
  std::atomic<std::uint64_t> frames_unvalued_at_stop{0};  // valuation: queued when stopped
  std::atomic<std::uint64_t> frames_degenerate{0};
  std::atomic<std::uint64_t> frames_selected{0};       // spool thread: durable
  std::atomic<std::uint64_t> frames_lost_to_pause{0};  // selected while paused: not stored
  std::atomic<std::uint64_t> spool_bytes{0};
  std::atomic<std::uint64_t> selection_paused_ms{0};
  std::atomic<bool> selection_paused{false};
  std::atomic<std::uint64_t> capture_to_score_ns_sum{0};  // valuation thread
  std::atomic<std::uint64_t> capture_to_score_ns_max{0};
  std::atomic<std::uint64_t> score_to_durable_ns_sum{0};  // spool thread
  std::atomic<std::uint64_t> score_to_durable_ns_max{0};
  std::atomic<std::uint64_t> capture_to_durable_ns_sum{0};  // spool thread
  std::atomic<std::uint64_t> capture_to_durable_ns_max{0};
  std::atomic<bool> source_ended{false};  // capture: a file source at its end (at_end = "idle")
  std::atomic<std::uint64_t> frames_detected{0};         // valuation: frames the head ran on
  std::atomic<std::uint64_t> objects_detected{0};        // valuation: boxes it found in them
  std::atomic<std::uint64_t> detector_model_version{0};  // valuation: the version it ran last

  // One line per counter, "name value", for logs.
  std::string Format() const;
  // The same counters as a JSON object (framescopectl stats --json).
  nlohmann::json ToJson() const;
};

}  // namespace framescope::daemon
