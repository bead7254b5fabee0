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
//                    returns; the scorer's kernel statistics, handed over
//                    every 256 frames, saved for the next start
//                    (kernel_statistics.h)
//
// One class a stage, each with the state its thread owns, in a file of its
// own: capture_stage, valuation_stage, spool_stage; what they share (the
// rings, the pool, the flags, the counters) is stage_links.h. Pipeline
// creates, starts and stops them, and forwards the calls other threads make
// to the stage that applies them (leveldb's db_impl.cc, which delegates to
// version_set and builder, is the model).
//
// Every queue and buffer is sized at Create from the config and never grows.
// Thread-safety: Create, Start, RequestStop, Finished, Join and counters()
// are for the owning (main) thread; the live changes below are for any.
#pragma once

#include <atomic>
#include <chrono>
#include <functional>
#include <memory>
#include <string>
#include <thread>

#include "framescope/base/status.h"
#include "framescope/config/config.h"
#include "framescope/pipeline/counters.h"
#include "framescope/pipeline/detector_model.h"
#include "framescope/store/store.h"

namespace framescope::pipeline {

namespace internal {
class StageLinks;
class CaptureStage;
class ValuationStage;
class SpoolStage;
}  // namespace internal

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
  bool Finished() const;
  void Join();
  // The first fatal error any thread met (ok if none).
  Status error() const;
  const Counters& counters() const;
  // What the camera granted at start ("YUYV 640x360 at 30.00 fps ..."); empty for files.
  const std::string& camera_description() const;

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
  void SetStorePolicy(const config::StoreConfig& store, bool learning_runs);
  // Operator pause: frames are still scored, none is selected.
  void SetPaused(bool paused);
  bool paused() const;
  // The next frame scored (not degenerate) is selected whatever the policy.
  void SelectNext();
  config::SelectionConfig selection() const;  // the policy and budgets in effect
  // The on-vehicle detector the valuation thread runs on every
  // learning.detect_every-th scored frame (nullptr: none). It takes the new
  // model before its next frame; capture never stops.
  void SetDetector(std::shared_ptr<const DetectorModel> model);
  const store::ReconcileReport& reconcile_report() const;
  std::size_t pool_slots() const;

 private:
  Pipeline();

  // Constant after Create. The stages hold references to links_, so it is
  // declared first and destroyed last.
  std::unique_ptr<internal::StageLinks> links_;
  std::unique_ptr<internal::CaptureStage> capture_;
  std::unique_ptr<internal::ValuationStage> valuation_;
  std::unique_ptr<internal::SpoolStage> spool_;
  // The owning (main) thread.
  std::thread capture_thread_, valuation_thread_, spool_thread_;
};

}  // namespace framescope::pipeline
