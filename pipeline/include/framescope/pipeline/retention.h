// Retention: which labelled frames the spool keeps and which it evicts, so
// that selection never stops for good (docs/store-schema.md, "Lifecycle").
//
// Kept (frames.keep), for the learning loop, per closed phase (a phase a
// retrain has covered, model_registry.h "Phases"):
//   validation  the phase's evenly spaced learning.validation_share, marked
//               once when the phase closes, so every later retrain is judged
//               on the same frames although the rest of the phase goes;
//   replay      the top-valued frames PickReplay can still draw from the
//               phase: 2 (c + 1) where c is the phase's replay count at the
//               next retrain with a full new phase (a count that only falls
//               as phases are added).
// Kept frames may hold at most store.retain_learning_share of the quota;
// past it, the oldest phases' replay frames are released first, then their
// validation frames (logged: the budget is too small for every phase).
//
// Evicted: labelled frames that are not kept, oldest phase first and lowest
// value first within it, once the spool passes store.retain_high_water of
// the quota, down to store.retain_low_water; and any such frame older than
// store.retain_max_age_hours. Never: pending, uploading or failed frames.
// While learning is on, the open phase's frames (the next retrain's new
// frames) go only as a last resort: when the spool is still above the
// high-water mark without them (the quota holds fewer frames than a retrain
// wants; logged), lowest value first, and never those a running retrain
// reads.
//
// Thread-safety: RunRetention and Retention::Tick run on the thread that
// owns the Store (the spool thread); SetStorePolicy on any.
#pragma once

#include <chrono>
#include <cstdint>
#include <limits>
#include <mutex>
#include <optional>
#include <string>

#include "framescope/base/status.h"
#include "framescope/config/config.h"
#include "framescope/pipeline/counters.h"
#include "framescope/store/store.h"

namespace framescope::pipeline {

struct RetentionPolicy {
  config::StoreConfig store;
  config::LearningConfig learning;
};

struct RetentionOutcome {
  std::uint64_t evicted_frames = 0, evicted_bytes = 0;
  std::uint64_t evicted_for_age = 0;     // of evicted_frames
  std::uint64_t evicted_open_phase = 0;  // of evicted_frames: the last resort
  std::uint64_t phases_marked = 0;
  std::uint64_t phases_released = 0;  // kept frames released for the budget
  // Set when the spool is still above the low-water mark after the pass:
  // what holds the space ("pending frames: the uplink is behind or down", ...).
  std::string short_of_low_water;
};

// What a running retrain may be reading: its manifest lists kept frames and
// the open phase's frames labelled by uploads up to `reads_up_to_upload`.
struct RetrainInProgress {
  bool running = false;
  std::int64_t reads_up_to_upload = std::numeric_limits<std::int64_t>::max();  // unknown: all
};

// One pass: marks newly closed phases, updates the replay marks, applies the
// budget, evicts. While a retrain runs no mark is released and the open
// phase's frames it reads are not evicted (eviction of the rest goes on).
Result<RetentionOutcome> RunRetention(store::Store& store, const RetentionPolicy& policy,
                                      std::int64_t now_ms, const RetrainInProgress& retrain);

// Bytes above which a pass evicts, and down to which it does.
std::int64_t HighWaterBytes(const config::StoreConfig& store);
std::int64_t LowWaterBytes(const config::StoreConfig& store);

// Runs the passes for the spool thread: whenever the spool is above the
// high-water mark (at most every kShortRetry while nothing more can go),
// when the quota was just reached, and every kAgeInterval for the age limit.
// It refreshes the store's counts in Counters about every second and logs
// each pass that evicted, and once per episode what holds the space.
class Retention {
 public:
  static constexpr std::chrono::seconds kAgeInterval{60};
  static constexpr std::chrono::seconds kShortRetry{5};

  // `store_dir`: a retrain is in progress while the learner's training
  // manifest exists there (models/training/manifest.jsonl); its job.json
  // says up to which upload it reads.
  Retention(RetentionPolicy policy, const std::string& store_dir);
  // Any thread, applied at the next Tick: a reload's store.* keys, and
  // whether a learner runs (without one, nothing is kept for learning and
  // the open phase may go too).
  void SetStorePolicy(const config::StoreConfig& store, bool learning_runs);
  // Spool thread. `quota_reached`: AddSelected just said the quota is full.
  void Tick(store::Store& store, Counters& counters, bool quota_reached);
  // Spool thread: what held the space after the last pass ("" if nothing).
  const std::string& shortfall() const { return shortfall_; }
  // Spool thread: the store's counts (pending, oldest pending, retained)
  // into `counters` now. Tick does it at most once a second; the spool
  // thread's last act is one more, so the textfile written at exit counts
  // the frames stored in that last second too.
  void RefreshCounts(store::Store& store, Counters& counters);

 private:
  using Clock = std::chrono::steady_clock;
  void Pass(store::Store& store, Counters& counters);

  // Any thread, under mu_.
  std::mutex mu_;
  std::optional<config::StoreConfig> next_store_;
  bool next_learning_ = true;
  // Spool thread only.
  RetentionPolicy policy_;
  std::string training_dir_;
  Clock::time_point last_pass_{}, last_counts_{};
  bool ran_once_ = false;
  std::string shortfall_;
  bool shortfall_logged_ = false;
  bool open_phase_warned_ = false;  // once per run
};

}  // namespace framescope::pipeline
