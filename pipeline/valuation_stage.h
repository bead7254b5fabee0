// The valuation stage (pipeline.h): each frame through the backbone, the
// on-vehicle head when due, the temporal scorer and the selector; a
// selected frame's JPEG to the spool stage, a held one's kept until its
// block decides. Private to pipeline/.
//
// Thread-safety: Run is the valuation thread's loop, and every member under
// "valuation thread only" is that thread's. The calls under "any thread"
// reach it through atomics or selection_mu_, and it applies them between
// two frames.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <vector>

#include "framescope/learning/detection_cadence.h"
#include "framescope/pipeline/detector_model.h"
#include "framescope/valuation/backbone.h"
#include "framescope/valuation/selector.h"
#include "framescope/valuation/temporal_scorer.h"
#include "stage_links.h"

namespace framescope::pipeline::internal {

class ValuationStage {
 public:
  // `save_reference`: the FL-MMD reference is rolling and nothing is saved
  // yet, so the first `reservoir` unit features are collected and handed to
  // the spool stage once (for `framescopectl profile build`).
  ValuationStage(StageLinks& links, valuation::Backbone backbone, valuation::TemporalScorer scorer,
                 std::unique_ptr<valuation::Selector> selector, bool save_reference);
  ~ValuationStage();
  // Until the capture stage is done or a stop; then finalises the pending
  // scores and the selector's held frames, and sets links.valuation_done.
  void Run();

  // Any thread. See Pipeline's calls of the same names.
  Status SwapSelection(const config::SelectionConfig& selection);
  config::SelectionConfig selection() const;
  void SetPaused(bool paused) { operator_paused_.store(paused, std::memory_order_relaxed); }
  bool paused() const { return operator_paused_.load(std::memory_order_relaxed); }
  void SelectNext() { select_next_.store(true, std::memory_order_relaxed); }
  void SetDetector(std::shared_ptr<const DetectorModel> model) {
    // release: the model was fully built before; pairs with the valuation
    // thread's acquire load in ValueFrame.
    detector_.store(std::move(model), std::memory_order_release);
  }
  // Before Start.
  void AttachUplinkExtra(const std::atomic<std::uint64_t>* uplink_extra_bytes) {
    uplink_extra_ = uplink_extra_bytes;
  }
  // Constant after construction: the width the selector's features have.
  std::size_t kernel_dim() const { return kernel_dim_; }
  std::size_t max_held() const { return held_capacity_ - 1; }

 private:
  struct Held {  // a frame the selector may still select, with its JPEG
    std::uint64_t seq = 0;
    std::uint32_t buffer = 0;
    store::FrameRecord record;
    std::int64_t captured_ns = 0;
    bool used = false;
  };

  Status ValueFrame(ipc::SlotIndex slot);
  // Runs the head (when due) on the frame in `slot`; records what it saw.
  // With valuation.kernel = "head-gradient" it runs on every frame and
  // writes the frame's kernel feature into feature64_ (zeros without a
  // usable head).
  void Detect(ipc::SlotIndex slot, const DetectorModel* model);
  // A rolling reference: adds this frame's unit feature to first_rows_.
  void CollectFirstRows();
  // Copies the scorer's kernel statistics into links_.statistics for the
  // spool stage to save (nothing for features = "raw").
  void PublishStatistics();
  // A score became final: its frame is the oldest pending slot.
  Status Deliver(const valuation::FrameScore& score);
  // A decision on the frame just offered (`score`, in `slot`).
  Status DecideOffered(const valuation::Decision& d, const valuation::FrameScore& score,
                       ipc::SlotIndex slot);
  // A decision on a frame the selector held.
  Status DecideHeld(const valuation::Decision& d);
  // The old selector decides every frame it holds (a swap, the end).
  Status FlushSelector();
  Result<std::uint32_t> TakeBuffer();
  Status Encode(const hal::Frame& frame, std::vector<std::uint8_t>& out);
  Status SendToSpool(std::uint32_t buffer, const store::FrameRecord& record,
                     std::int64_t captured_ns);
  store::FrameRecord RecordOf(const valuation::FrameScore& s, const hal::Frame& frame) const;
  bool SelectionPaused() const;

  StageLinks& links_;

  // Constant after construction.
  const bool head_gradient_;  // valuation.kernel = "head-gradient"
  const std::size_t kernel_dim_;
  const std::size_t held_capacity_;  // held_.size()

  // Any thread, each access's order justified where it is made.
  // next_selector_: owned by whoever holds it; the valuation thread takes
  // it with an acquire exchange that pairs with SwapSelection's release
  // exchange, so it sees the selector fully built.
  std::atomic<valuation::Selector*> next_selector_{nullptr};
  std::atomic<std::shared_ptr<const DetectorModel>> detector_;
  std::atomic<bool> operator_paused_{false};  // relaxed: a flag read per frame, orders nothing
  std::atomic<bool> select_next_{false};      // relaxed: as above
  mutable std::mutex selection_mu_;
  config::SelectionConfig selection_;  // guarded by selection_mu_: what is in effect
  // Read by the valuation thread; written only by the uplink thread, which
  // outlives the pipeline's threads (AttachUplink).
  const std::atomic<std::uint64_t>* uplink_extra_ = nullptr;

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
  Clock::time_point last_frame_mono_{};
  bool have_last_frame_ = false;
  std::uint64_t last_segment_ = 0;
  std::uint64_t jpeg_bytes_estimate_ = 0;
  std::uint64_t uplink_extra_seen_ = 0;
  // A rolling FL-MMD reference saves nothing of its own: the first
  // `reservoir` unit features are collected here (reserved up front) and
  // handed to the spool stage once, for `framescopectl profile build`.
  std::vector<double> first_rows_;
  bool reference_saved_ = false;            // first_rows_ handed over, or nothing to save
  valuation::KernelStatistics statistics_;  // PublishStatistics' copy, reused
  std::uint64_t valued_since_statistics_ = 0;
  // Which frames the head runs on, and per pool slot what it saw there
  // (the event and density policies' input).
  learning::DetectionCadence cadence_;
  std::vector<learning::FrameObjects> slot_detections_;
  std::int64_t unusable_detector_version_ = -1;  // warned of once
  learning::HeadScratch detect_scratch_;         // the head's buffers, reused
};

}  // namespace framescope::pipeline::internal
