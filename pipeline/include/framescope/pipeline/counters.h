// What the pipeline counts. Each counter is written by one thread and read
// by any (relaxed atomics: a counter is a statistic, it orders nothing).
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>

#include "framescope/base/prometheus.h"

namespace framescope::pipeline {

using prometheus::LatencyHistogram;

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
  std::atomic<bool> disk_full{false};     // spool thread: the pause is the disk's, not the quota's
  std::atomic<bool> reserve_held{false};  // spool thread: store.reserve_bytes held back
  // Spool thread, release; the uplink's acquire (Service) pairs with it: the
  // reconcile's requeues are committed before the uplink claims anything.
  std::atomic<bool> store_reconciled{false};
  // Spool thread: retention (retention.h) and the store's own counts,
  // refreshed about every second whether or not the uplink runs.
  std::atomic<std::uint64_t> frames_evicted{0};
  // Of frames_evicted: labelled frames no retrain had covered yet (the
  // quota holds fewer than a retrain wants; the learner reads it).
  std::atomic<std::uint64_t> frames_evicted_open_phase{0};
  std::atomic<std::uint64_t> evicted_bytes{0};
  std::atomic<std::uint64_t> frames_retained{0};
  std::atomic<std::uint64_t> retained_bytes{0};
  std::atomic<std::uint64_t> frames_pending{0};           // pending or uploading: not yet labelled
  std::atomic<std::int64_t> oldest_pending_at_ms{0};      // captured_at; 0: none
  std::atomic<std::uint64_t> capture_to_score_ns_sum{0};  // valuation thread
  std::atomic<std::uint64_t> capture_to_score_ns_max{0};
  std::atomic<std::uint64_t> score_to_durable_ns_sum{0};  // spool thread
  std::atomic<std::uint64_t> score_to_durable_ns_max{0};
  std::atomic<std::uint64_t> capture_to_durable_ns_sum{0};  // spool thread
  std::atomic<std::uint64_t> capture_to_durable_ns_max{0};
  // The same three latencies as histograms, for the metrics textfile (a
  // lifetime maximum says nothing about now once one stall has set it).
  LatencyHistogram capture_to_score;      // valuation thread
  LatencyHistogram score_to_durable;      // spool thread
  LatencyHistogram capture_to_durable;    // spool thread
  std::atomic<bool> source_ended{false};  // capture: a file source at its end (at_end = "idle")
  std::atomic<std::uint64_t> frames_detected{0};         // valuation: frames the head ran on
  std::atomic<std::uint64_t> objects_detected{0};        // valuation: boxes it found in them
  std::atomic<std::uint64_t> detector_model_version{0};  // valuation: the version it ran last

  // Seconds since the oldest frame still waiting for labels was captured
  // (wall clock); 0 when none waits.
  double OldestPendingAgeS() const;
  // One line per counter, "name value", for logs.
  std::string Format() const;
  // The same counters as a JSON object (framescopectl stats --json).
  nlohmann::json ToJson() const;
};

}  // namespace framescope::pipeline
