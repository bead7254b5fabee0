// The spool stage (pipeline.h): each selected frame made durable in the
// store before it counts, retention's evictions, the FL-MMD reference saved
// once, and selection paused while the spool or the disk is full. Private
// to pipeline/.
//
// Thread-safety: Run is the spool thread's loop, and the store, retention
// and the pause state are that thread's; SetStorePolicy may come from any
// thread (retention takes its own lock); the rest is for the owner before
// Start.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>

#include "framescope/pipeline/retention.h"
#include "framescope/store/store.h"
#include "stage_links.h"

namespace framescope::pipeline::internal {

class SpoolStage {
 public:
  // `reference_dim`: the width of the FL-MMD reference rows it saves (the
  // backbone's pooled feature).
  SpoolStage(StageLinks& links, std::unique_ptr<store::Store> store, std::size_t reference_dim);
  // Until the valuation stage is done and the queue empty; then sets
  // links.spool_done.
  void Run();

  void SetStorePolicy(const config::StoreConfig& store, bool learning_runs) {
    retention_.SetStorePolicy(store, learning_runs);
  }
  // Before Start.
  void SetOnStored(std::function<void()> on_stored) { on_stored_ = std::move(on_stored); }
  const store::ReconcileReport& reconcile_report() const { return store_->reconcile_report(); }

 private:
  // Selection stopped for lack of room: once per episode.
  void Pause(const Status& why, bool disk);
  // Whether a paused selection may go on: the store has room for a frame of
  // `next_bytes`, reconciled, with its reserve held.
  bool ResumeAllowed(std::uint64_t next_bytes);
  void TryResume();
  void SaveReference();
  // The kernel statistics the valuation stage handed over last, if new.
  // A failure is told once and left for the next hand-over to mend.
  void SaveStatistics();
  void Keep(const SpoolItem& item);  // AddSelected, and what follows from its answer
  void CountDurable(const SpoolItem& item);

  StageLinks& links_;
  const std::size_t reference_dim_;
  std::function<void()> on_stored_;  // set before Start

  // Spool thread only (the store's reconcile report is read by the owner
  // before Start).
  std::unique_ptr<store::Store> store_;
  Retention retention_;  // but for SetStorePolicy, which takes its own lock
  Clock::time_point paused_since_{};
  std::uint64_t lost_in_episode_ = 0;
  std::uint64_t refused_bytes_ = 0;  // the frame that found the spool full
  bool reference_unsaved_ = false;   // reference rows handed over, not yet saved
  int reference_failures_ = 0;
  Clock::time_point next_reference_try_{};
  store::SavedStatistics statistics_;  // the copy being saved, reused
  int statistics_failures_ = 0;        // in a row
};

}  // namespace framescope::pipeline::internal
