// The capture-to-spool pipeline of docs/architecture.md:
//
//   capture thread   Source::Read into a free FramePool slot (none free:
//                    the frame is read into a scratch frame and counted as
//                    frames_skipped_overrun; the camera is never blocked.
//                    A file at pace = "max" is no camera: it waits for a slot)
//   -> SpscRing of slot indices ->
//   valuation thread backbone feature, TemporalScorer, Selector; a frame
//                    the selector holds (block-topk) keeps its JPEG, not its
//                    slot; a selected frame's JPEG goes on
//   -> SpscRing of spool items ->
//   spool thread     Store::AddSelected (durable before it counts);
//                    Retention evicts labelled frames past the high-water
//                    mark; disk or quota full pauses selection until space
//                    returns
//
// One file a thread: capture_thread.cpp, valuation_thread.cpp,
// spool_thread.cpp; pipeline.cpp creates, starts and stops them. The members
// below are grouped by the thread that owns them.
//
// Every queue and buffer is sized at Create from the config and never grows.
// Thread-safety: Create, Start, RequestStop, Finished, Join and counters()
// are for the owning (main) thread; the three threads share only the rings,
// the notifiers and atomics.
#pragma once

#include <array>
#include <atomic>
#include <chrono>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "counters.h"
#include "detector_model.h"
#include "framescope/base/status.h"
#include "framescope/config/config.h"
#include "framescope/hal/source.h"
#include "framescope/ipc/frame_pool.h"
#include "framescope/ipc/notifier.h"
#include "framescope/ipc/spsc_ring.h"
#include "framescope/learning/detection_cadence.h"
#include "framescope/store/store.h"
#include "framescope/valuation/backbone.h"
#include "framescope/valuation/selector.h"
#include "framescope/valuation/temporal_scorer.h"
#include "retention.h"

namespace framescope::daemon {

class Pipeline {
 public:
  // Opens the camera, the backbone and the store (start-up errors are
  // returned here, before any thread runs).
  static Result<std::unique_ptr<Pipeline>> Create(const config::Config& config,
                                                  const std::string& models_dir);
  ~Pipeline();

  // Optional, before Start. `on_stored` runs on the spool thread after each
  // frame became durable (it wakes the uplink). `uplink_extra_bytes` counts,
  // monotonically, the bytes the uplink sent beyond the JPEGs the selector
  // already charged (headers, JSON, retries); the valuation thread charges
  // its growth to the selector's uplink_bytes_per_hour budget, so the budget
  // holds on the bytes actually sent. It must outlive the pipeline's threads.
  void AttachUplink(std::function<void()> on_stored,
                    const std::atomic<std::uint64_t>* uplink_extra_bytes);
  void Start();
  // Stops the camera; valuation and spool drain what is in flight, finalise
  // pending scores (segment end) and the selector's held frames, then end.
  void RequestStop();
  bool Finished() const { return spool_done_.load(std::memory_order_acquire); }
  void Join();
  // The first fatal error any thread met (ok if none).
  Status error() const;
  const Counters& counters() const { return counters_; }
  // What the camera granted at start ("YUYV 640x360 at 30.00 fps ..."); empty for files.
  const std::string& camera_description() const { return camera_description_; }

  // Watchdog: the name of a thread that is still running but has not
  // finished a loop iteration within `deadline` (every loop iteration waits
  // at most 100 ms for work, so a live thread beats at least every
  // 100 ms plus one frame's work); empty when all are alive or done.
  std::string StuckThread(std::chrono::milliseconds deadline) const;
  // Test-only fault switch: the named thread ("capture", "valuation",
  // "spool") stops beating forever once it has run `after`. framescoped sets
  // it from $FRAMESCOPE_TEST_HANG; nothing else does.
  void SetTestHang(const std::string& thread, std::chrono::milliseconds after);

  // Live changes, from any thread; the valuation thread applies them
  // between two frames.
  // A reload's new selection policy and budgets. The old selector first
  // decides the frames it holds. Fails (and changes nothing) when the new
  // policy may hold more frames than the buffers sized at start allow.
  Status SwapSelection(const config::SelectionConfig& selection);
  // A reload's store.quota_bytes and store.retain_*, and whether a learner
  // runs (retention.h); the spool thread applies them before its next frame.
  void SetStorePolicy(const config::StoreConfig& store, bool learning_runs) {
    retention_.SetStorePolicy(store, learning_runs);
  }
  // Operator pause: frames are still scored, none is selected.
  void SetPaused(bool paused) { operator_paused_.store(paused, std::memory_order_relaxed); }
  bool paused() const { return operator_paused_.load(std::memory_order_relaxed); }
  // The next frame scored (not degenerate) is selected whatever the policy.
  void SelectNext() { select_next_.store(true, std::memory_order_relaxed); }
  config::SelectionConfig selection() const;  // the policy and budgets in effect
  // The on-vehicle detector the valuation thread runs on every
  // learning.detect_every-th scored frame (nullptr: none). It takes the new
  // model before its next frame; capture never stops.
  void SetDetector(std::shared_ptr<const DetectorModel> model) {
    // release: the model was fully built before; pairs with the valuation
    // thread's acquire load.
    detector_.store(std::move(model), std::memory_order_release);
  }
  const store::ReconcileReport& reconcile_report() const { return store_->reconcile_report(); }
  std::size_t pool_slots() const { return pool_.size(); }

 private:
  struct SpoolItem {
    std::uint32_t buffer = 0;
    std::uint32_t bytes = 0;
    store::FrameRecord record;
    std::int64_t scored_ns = 0;    // steady clock when the decision was made
    std::int64_t captured_ns = 0;  // steady clock when the camera captured it
  };
  struct Held {  // a frame the selector may still select, with its JPEG
    std::uint64_t seq = 0;
    std::uint32_t buffer = 0;
    store::FrameRecord record;
    std::int64_t captured_ns = 0;
    bool used = false;
  };

  Pipeline(const config::Config& config, std::unique_ptr<hal::Source> source,
           valuation::Backbone backbone, valuation::TemporalScorer scorer,
           std::unique_ptr<valuation::Selector> selector, std::unique_ptr<store::Store> store,
           ipc::Notifier to_valuation_notify, ipc::Notifier to_spool_notify,
           ipc::Notifier slot_freed_notify);

  enum ThreadId { kCapture = 0, kValuation = 1, kSpool = 2, kThreads = 3 };
  // A loop iteration finished (relaxed: a liveness timestamp orders nothing).
  void Beat(ThreadId t);
  void CaptureLoop();
  void ValuationLoop();
  void SpoolLoop();
  void Fail(Status s);

  // Valuation-thread helpers.
  Status ValueFrame(ipc::SlotIndex slot);
  // Runs the head (when due) on the frame in `slot`; records what it saw.
  // With valuation.kernel = "head-gradient" it runs on every frame and
  // writes the frame's kernel feature into feature64_ (zeros without a
  // usable head).
  void Detect(ipc::SlotIndex slot, const DetectorModel* model);
  // A rolling reference: adds this frame's unit feature to first_rows_.
  void CollectFirstRows();
  Status Deliver(const valuation::FrameScore& score);
  Status Decide(const valuation::Decision& d, const valuation::FrameScore* score,
                ipc::SlotIndex slot);
  Result<std::uint32_t> TakeBuffer();
  Status Encode(const hal::Frame& frame, std::vector<std::uint8_t>& out);
  void NoteCameraChanges(const hal::SourceCounters& counters);
  Status SendToSpool(std::uint32_t buffer, const store::FrameRecord& record,
                     std::int64_t captured_ns);
  store::FrameRecord RecordOf(const valuation::FrameScore& s, const hal::Frame& frame) const;
  bool ResumeAllowed(std::uint64_t next_bytes);

  // Members by who may touch them (leveldb's db_impl.h is the model). The
  // order is also the construction order: pool_ and spool_returns_ are
  // sized from Create's arguments, not from the members declared after them.

  // Constant after construction (Create, and SetTestHang before Start);
  // every thread reads them.
  const config::Config config_;
  std::string camera_description_;
  bool head_gradient_ = false;     // valuation.kernel = "head-gradient"
  std::size_t held_capacity_ = 0;  // held_.size()
  int hang_thread_ = -1;
  std::int64_t hang_after_ns_ = 0;

  // Between the threads: the pool of frame slots and the JPEG buffers, each
  // owned by one thread at a time, handed over through the rings (their
  // memory orders are in ipc/spsc_ring.h and ipc/frame_pool.h).
  ipc::FramePool<hal::Frame> pool_;
  std::vector<std::vector<std::uint8_t>> jpegs_;  // fixed count, reused
  ipc::SpscRing<ipc::SlotIndex> to_valuation_;    // capture -> valuation
  ipc::Notifier to_valuation_notify_;
  ipc::SpscRing<SpoolItem> to_spool_;  // valuation -> spool
  ipc::Notifier to_spool_notify_;
  ipc::SpscRing<std::uint32_t> spool_returns_;  // spool -> valuation: buffers it is done with
  ipc::Notifier slot_freed_notify_;  // pace = "max": capture waits for a slot instead of skipping

  // Atomics, each read and written by several threads; the order of each
  // access is justified where it is made.
  std::array<std::atomic<std::int64_t>, kThreads> beat_ns_{};  // steady clock
  // next_selector_: owned by whoever holds it; the valuation thread takes
  // it with an acquire exchange that pairs with SwapSelection's release
  // exchange, so it sees the selector fully built.
  std::atomic<valuation::Selector*> next_selector_{nullptr};
  std::atomic<std::shared_ptr<const DetectorModel>> detector_;
  std::atomic<bool> reference_ready_{false};
  std::atomic<bool> operator_paused_{false};  // relaxed: a flag read per frame, orders nothing
  std::atomic<bool> select_next_{false};      // relaxed: as above
  std::atomic<bool> stop_requested_{false};
  std::atomic<bool> capture_done_{false};
  std::atomic<bool> valuation_done_{false};
  std::atomic<bool> spool_done_{false};
  Counters counters_;  // atomics: each written by one thread, read by any
  // Read by the valuation thread; written only by the uplink thread, which
  // outlives the pipeline's threads (AttachUplink).
  const std::atomic<std::uint64_t>* uplink_extra_ = nullptr;

  // Guarded by their mutexes.
  mutable std::mutex selection_mu_;
  config::SelectionConfig selection_;  // guarded by selection_mu_: what is in effect
  mutable std::mutex error_mu_;
  Status error_;  // guarded by error_mu_

  // Capture thread only.
  std::unique_ptr<hal::Source> source_;
  hal::Frame scratch_;  // frames nobody will score
  // What the journal was last told about the camera.
  std::uint64_t camera_lost_seen_ = 0;
  std::uint64_t camera_reopened_seen_ = 0;
  std::chrono::steady_clock::time_point camera_lost_at_{};

  // Valuation thread only, all of fixed capacity.
  valuation::Backbone backbone_;
  valuation::TemporalScorer scorer_;
  std::unique_ptr<valuation::Selector> selector_;
  std::vector<std::uint32_t> free_jpegs_;
  std::vector<ipc::SlotIndex> pending_slots_;  // FIFO of frames awaiting a final score
  std::size_t pending_head_ = 0, pending_count_ = 0;
  std::vector<Held> held_;
  std::vector<valuation::FrameScore> scores_;
  std::vector<valuation::Decision> decisions_;
  std::vector<float> feature_;     // the backbone's pooled feature
  std::vector<double> feature64_;  // the kernel's: feature_, or the head's gradient
  std::uint64_t segment_bump_ = 0;
  std::chrono::steady_clock::time_point last_frame_mono_{};
  bool have_last_frame_ = false;
  std::uint64_t last_segment_ = 0;
  std::uint64_t jpeg_bytes_estimate_ = 0;
  std::uint64_t uplink_extra_seen_ = 0;
  // A rolling FL-MMD reference saves nothing of its own: the first
  // `reservoir` unit features are collected here (reserved up front) and
  // saved once, for `framescopectl profile build`.
  std::vector<double> first_rows_;
  bool reference_saved_ = false;        // first_rows_ handed over, or nothing to save
  std::vector<double> reference_rows_;  // handed to the spool thread once (reference_ready_)
  // Which frames the head runs on, and per pool slot what it saw there
  // (the event and density policies' input).
  learning::DetectionCadence cadence_;
  std::vector<learning::FrameObjects> slot_detections_;
  std::int64_t unusable_detector_version_ = -1;  // warned of once
  learning::HeadScratch detect_scratch_;         // the head's buffers, reused

  // Spool thread only (store_'s reconcile report is read by the owner
  // before Start).
  std::unique_ptr<store::Store> store_;
  Retention retention_;              // but for SetStorePolicy, which takes its own lock
  std::function<void()> on_stored_;  // set before Start

  // The owning (main) thread.
  std::thread capture_, valuation_, spool_;
};

}  // namespace framescope::daemon
